"""Run the whole benchmark suite: cost of the fix, parallel cost, coupling cost,
MPPICFoam's damping for comparison, accuracy per knob, coupling interval,
resolved DEM vs BGK, the FCC bed in MPPICFoam and in the coupled path, and the coupled runs' wall time
per simulated second (coupled_speed, against an older build given by --before).

    python validation/benchmarks/run_all.py --write-results --before CHECKOUT CACHE  # the committed results (~1.5 h)
    python validation/benchmarks/run_all.py                  # the same runs into output/ next to this script
    python validation/benchmarks/run_all.py --quick          # small versions into a temporary folder (a few minutes)

The full mode writes each benchmark's results where the benchmark writes them
by default, output/ next to this script (ignored by git), or into --out; only
with --write-results does it pass --write-results on, so that the benchmarks
rewrite the committed JSON and PNG files next to this script (with the
commands recorded in each) and the blocks of validation/speed-accuracy.md
rendered from them. The quick mode writes into --out (default: a new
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

from bgkcfd.benchmarks._outputs import COMMITTED, OUTPUT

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
    "cell_exchange_cost": ([], []),
    "packing_gradient": ([], ["--fork", "1.0", "--span", "0.5"]),
    "dense_feed": ([], ["--end", "0.096"]),
    "mppic_side_by_side": (["--repeats", "2"], ["--quick"]),
    # the committed results also compare an older build (--before CHECKOUT CACHE, see speed-accuracy.md)
    "coupled_speed": (["--kernels", "divided", "boxOverlap"], ["--quick", "--kernels", "divided", "boxOverlap"]),
}


def output_option(name: str, out_dir: Path) -> list[str]:
    """--out into a folder: a JSON file (mppic_damping) or a prefix (the others)."""
    target = out_dir / name
    return ["--out", str(target) + ".json" if name == "mppic_damping" else str(target)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small versions, results into --out")
    p.add_argument("--write-results", action="store_true",
                   help="full mode only: pass --write-results to each benchmark, which then rewrites the committed "
                        "results next to this script and the blocks of validation/speed-accuracy.md made from "
                        "them (default: each benchmark's output/ folder, ignored by git)")
    p.add_argument("--out", type=Path, metavar="FOLDER",
                   help="folder for the results (default with --quick: a new temporary folder; without: each "
                        "benchmark's default, output/ next to this script)")
    p.add_argument("--only", nargs="+", choices=sorted(SUITE), help="run only these benchmarks")
    p.add_argument("--before", nargs=2, metavar=("CHECKOUT", "CACHE"),
                   help="full mode: the older build coupled_speed compares (its committed results need one)")
    a = p.parse_args(argv)
    if a.write_results and (a.quick or a.out):
        p.error(f"--write-results with {'--quick' if a.quick else f'--out {a.out}'}: expected one of them "
                "(--write-results writes the committed results of the full runs)")
    if a.write_results and not a.before and (not a.only or "coupled_speed" in a.only):
        p.error("--write-results without --before CHECKOUT CACHE: coupled_speed's committed results compare an "
                "older build; give one, or leave coupled_speed out with --only")
    out_dir = a.out or (Path(tempfile.mkdtemp(prefix="bgk-benchmarks-")) if a.quick else None)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    for name, (full, quick) in SUITE.items():
        if a.only and name not in a.only:
            continue
        args = quick if a.quick else full + (["--write-results"] if a.write_results else [])
        if name == "coupled_speed" and a.before and not a.quick:
            args = args + ["--before", *a.before]
        if out_dir is not None:
            args = args + output_option(name, out_dir)
        cmd = [sys.executable, str(HERE / f"{name}.py"), *args]
        print(f"[run_all] {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.monotonic()
        code = subprocess.call(cmd)
        print(f"[run_all] {name}: exit {code} after {time.monotonic() - t0:.0f} s", flush=True)
        if code != 0:
            return code
    print(f"[run_all] results in {out_dir or (COMMITTED if a.write_results else OUTPUT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
