"""Run the whole benchmark suite: cost of the fix, parallel cost, coupling cost,
MPPICFoam's damping for comparison, accuracy per knob, coupling interval, and
resolved DEM vs BGK.

    python validation/benchmarks/run_all.py            # the committed results (about 1 h on 2 cores)
    python validation/benchmarks/run_all.py --quick    # small versions into a temporary folder (a few minutes)

The full mode rewrites the JSON and PNG files next to this script with the
commands recorded in each; the quick mode writes into --out (default: a new
temporary folder) and leaves the committed results alone. Each benchmark runs
in its own process; the suite stops at the first one that fails.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# name: (arguments of the committed results, arguments of the quick version)
SUITE: dict[str, tuple[list[str], list[str]]] = {
    "fix_cost": (["--parcels", "10000", "100000", "1000000", "--steps", "200", "--repeat", "3"],
                 ["--parcels", "10000", "100000", "--steps", "50", "--repeat", "1"]),
    "parallel_cost": (["--parcels", "1000000", "--steps", "100"],
                      ["--parcels", "100000", "--steps", "20"]),
    "coupling_cost": (["--parcels", "20000", "--windows", "60"],
                      ["--parcels", "20000", "--windows", "10"]),
    "mppic_damping": (["--attribute"], ["--parcels", "10000", "--steps", "75", "--repeats", "1"]),
    "accuracy_knobs": ([], ["--quick"]),
    "coupling_interval": ([], ["--quick"]),
    "resolved_dem": ([], ["--quick"]),
}


def output_option(name: str, out_dir: Path) -> list[str]:
    """--out for a quick run: a JSON file (mppic_damping) or a prefix (the others)."""
    target = out_dir / name
    return ["--out", str(target) + ".json" if name == "mppic_damping" else str(target)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small versions, results into --out")
    p.add_argument("--out", type=Path, help="folder for the quick results (default: a new temporary folder)")
    p.add_argument("--only", nargs="+", choices=sorted(SUITE), help="run only these benchmarks")
    a = p.parse_args(argv)
    out_dir = a.out or Path(tempfile.mkdtemp(prefix="bgk-benchmarks-"))
    if a.quick:
        out_dir.mkdir(parents=True, exist_ok=True)
    for name, (full, quick) in SUITE.items():
        if a.only and name not in a.only:
            continue
        args = quick + output_option(name, out_dir) if a.quick else full
        cmd = [sys.executable, str(HERE / f"{name}.py"), *args]
        print(f"[run_all] {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.monotonic()
        code = subprocess.call(cmd)
        print(f"[run_all] {name}: exit {code} after {time.monotonic() - t0:.0f} s", flush=True)
        if code != 0:
            return code
    if a.quick:
        print(f"[run_all] quick results in {out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
