"""Cost of one coupling exchange per parcel next to a DEM step per parcel.

    python validation/benchmarks/coupling_cost.py [--parcels 20000] [--windows 100]
        [--void-fraction centre|divided|boxOverlap] [--write-results | --out PREFIX]

A coupled LIGGGHTS + bgkParcelFoam run (the settling case's templates, with
parcels on a lattice, no contacts, exchange every DEM step) and, in the same
invocation, the same DEM run without coupling. Two measures of one exchange:

* wall: wall time the DEM spends in exchanges (fix cfd/coupling's f_ID[8]:
  serialize, send, the CFD side's receive + locate + volume fraction + drag
  + answer, one PIMPLE step on a 64-cell mesh, receive), per exchange and
  parcel, against the loop time of the uncoupled DEM run per step and parcel.
  It needs an otherwise idle machine.
* cpu: CPU seconds of both codes (all their processes and threads) per
  coupling window, minus those of one DEM step, per parcel, against the CPU
  seconds of one uncoupled DEM step per parcel. Each is the difference of two
  runs of different length (start-up cancels), read from the kernel's
  accounting of the finished child processes, so other load on the machine
  changes it little: the measure to compare across runs on a shared machine.

The ratio is what a coupled run pays per exchange, in DEM steps. Writes
coupling_cost[_divided|_boxOverlap].json (with the command, commit, machine and load
average) into output/ next to this script (ignored by git), or PREFIX.json
with --out; with --write-results it replaces the committed one next to this
script and renders the committed results into the block coupling-cost of
validation/speed-accuracy.md and the cost of an exchange into its summary table.
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

from bgkcfd import provenance, read_thermo, replace_block, run_coupled, run_liggghts
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, results_of
from bgkcfd.benchmarks._speed_accuracy import render_summary
from bgkcfd.cases import settling

HERE = Path(__file__).resolve().parent
CASE = HERE.parents[1] / "cases" / "settling"
REPORT = HERE.parent / "speed-accuracy.md"
# results rendered into REPORT: label, file (the before files: made by this script at earlier commits)
BEFORE = [("before (lock step, centre)", "coupling_cost_before.json"),
          ("before (messages copied, centre)", "coupling_cost_copied.json"),
          ("before (messages copied, divided)", "coupling_cost_copied_divided.json")]
CURRENT = [("centre", "coupling_cost.json"), ("divided", "coupling_cost_divided.json"),
           ("boxOverlap", "coupling_cost_boxOverlap.json")]
RENDERED = BEFORE + CURRENT
SPACING = 2e-4  # lattice spacing of the parcels [m]


def children_cpu(run: Callable[[], Any]) -> tuple[float, Any]:
    """CPU seconds (user + system) of the child processes that ``run`` started and waited for."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = run()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out


def coupled_case(root: Path, parcels: int, windows: int, void_fraction: str) -> tuple[Path, dict[str, Any]]:
    """A settling-case folder with a cubic lattice of about ``parcels`` parcels, ``windows`` exchanges."""
    side = round(parcels ** (1 / 3))
    width = side * SPACING * 2  # parcels fill the middle half of the column
    v = dict(settling.VARIANTS["stokes"], width=width, height=width, cells=(4, 4, 4), interval=1,
             dem_dt=1e-5, cfd_dt=1e-5, end=windows * 1e-5)
    run_dir = root / f"coupled-{windows}"
    settling._write_variant(CASE, run_dir, v, seed=15485863)
    lo, hi = 0.25 * width + SPACING / 2, 0.75 * width
    lattice = (f"lattice sc {SPACING!r}\nregion lat block {lo!r} {hi!r} {lo!r} {hi!r} {lo!r} {hi!r} units box\n"
               "create_atoms 1 region lat units box\n")
    (run_dir / "dem" / "parcels.in").write_text(lattice)
    props = run_dir / "cfd" / "constant" / "couplingProperties"
    text = props.read_text()
    if void_fraction != "centre":
        text, k = re.subn(r"^voidFractionModel\s+\w+;", f"voidFractionModel   {void_fraction};", text, flags=re.M)
        if k != 1:
            raise RuntimeError(f"{props}: no voidFractionModel entry to set")
        props.write_text(text)
    return run_dir, v


def plain_dem(coupled_dir: Path, root: Path, v: dict[str, Any], steps: int) -> tuple[float, float]:
    """The coupled run's DEM input without fix cfd/coupling: (CPU seconds, loop wall seconds)."""
    plain = root / f"plain-{steps}"
    shutil.copytree(coupled_dir / "dem", plain)
    deck = (plain / "in.dem").read_text()
    deck = re.sub(r"^fix cfd .*$", "", deck, flags=re.M).replace("f_cfd[1] f_cfd[4] f_cfd[8]", "")
    deck = re.sub(r"^dump .*$|^dump_modify .*$", "", deck, flags=re.M)
    (plain / "in.dem").write_text(deck)
    variables = {"endpoint": "none", "interval": "1", "timeout": "1", "dt": "1e-5", "steps": str(steps),
                 "d": str(v["d"]), "rho": str(v["rho"]), "height": str(v["width"]), "width": str(v["width"]),
                 "np": "1"}
    cpu, out = children_cpu(lambda: run_liggghts(plain / "in.dem", variables=variables).output)
    return cpu, float(re.findall(r"Loop time of ([0-9.eE+-]+) on", out)[-1])


def cpu_name(r: dict[str, Any]) -> str:
    """The processor of a results file, short: 'Intel Xeon @ 2.00GHz', 'AMD EPYC'."""
    name = str(r.get("machine", {}).get("cpu", "?"))
    return re.sub(r"\s+", " ", re.sub(r"\((R|TM)\)|\bProcessor\b|\b\d+-Core\b", "", name)).strip()


def render(report: Path = REPORT, folder: Path = COMMITTED) -> None:
    """The table of the results in the block ``coupling-cost`` of ``report`` and, with the exchange's cost in
    DEM steps (`exchange_in_dem_steps`), its summary table (`render_summary`).

    Parameters
    ----------
    report
        The Markdown report (speed-accuracy.md).
    folder
        The folder of the results files of `RENDERED` (default: the committed ones).
    """
    rows = ["| build, kernel | exchange, wall [ns/parcel] | DEM step, wall [ns/parcel] | ratio (wall) "
            "| exchange, CPU [ns/parcel] | DEM step, CPU [ns/parcel] | ratio (CPU) | load average before/after "
            "| processor | commit |", "|---|---|---|---|---|---|---|---|---|---|"]
    for label, name in RENDERED:
        f = folder / name
        if not f.exists():
            continue
        r = json.loads(f.read_text())
        load = f"{r.get('load_average', ['?'])[0]} / {r.get('load_average_after', ['?'])[0]}"
        rows.append(f"| {label} | {r['exchange_ns_per_parcel']:.0f} | {r['dem_step_ns_per_parcel']:.1f} "
                    f"| {r['ratio']:.1f} | {r.get('exchange_cpu_ns_per_parcel', float('nan')):.0f} "
                    f"| {r.get('dem_step_cpu_ns_per_parcel', float('nan')):.1f} | {r.get('cpu_ratio', float('nan')):.1f} "
                    f"| {load} | {cpu_name(r)} | {str(r.get('commit', '?'))[:10]} |")
    replace_block(report, "coupling-cost", "\n".join(rows))
    render_summary(report, {"coupling_cost": folder})


def exchange_in_dem_steps(folder: Path = COMMITTED) -> str:
    """What fewer exchanges buy, for the summary table of speed-accuracy.md: one exchange of the current
    builds (`CURRENT`) in contact-free DEM steps, by wall and by CPU time (the ratios of the table above).

    Parameters
    ----------
    folder
        The folder of the results files (default: the committed ones).
    """
    found = [(label, json.loads((folder / name).read_text())) for label, name in CURRENT if (folder / name).exists()]
    if not found:
        return "fewer exchanges (the cost of one is not measured)"

    def span(values: list[float]) -> str:
        low, high = f"{min(values):.0f}", f"{max(values):.0f}"
        return low if low == high else f"{low}–{high}"

    cpu = [r["cpu_ratio"] for _, r in found if "cpu_ratio" in r]
    return (f"fewer exchanges: one costs {span([r['ratio'] for _, r in found])} contact-free DEM steps (wall"
            + (f"; {span(cpu)} by CPU time" if cpu else "") + f"; {' and '.join(label for label, _ in found)} "
            f"kernel{'s' if len(found) > 1 else ''}, §1)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, default=20000)
    p.add_argument("--windows", type=int, default=100, help="exchanges of the longer coupled run (the shorter: half)")
    p.add_argument("--void-fraction", choices=("centre", "divided", "boxOverlap"), default="centre")
    add_output_options(p, "coupling_cost[_divided|_boxOverlap]", out="prefix of the JSON file",
                       renders="the block coupling-cost and the summary of validation/speed-accuracy.md")
    a = p.parse_args()
    if a.parcels < 1 or a.windows < 4:
        sys.exit("coupling_cost.py: --parcels must be >= 1 and --windows >= 4")
    target = results_of(a, "coupling_cost" + ("" if a.void_fraction == "centre" else f"_{a.void_fraction}"))
    command = target.command("coupling_cost", ["--parcels", str(a.parcels), "--windows", str(a.windows),
                                               "--void-fraction", a.void_fraction])
    info = provenance(command)

    tmp = Path(tempfile.mkdtemp(prefix="coupling-cost-"))
    try:
        cpu_runs: dict[int, float] = {}
        for windows in (a.windows // 2, a.windows):
            run_dir, v = coupled_case(tmp, a.parcels, windows, a.void_fraction)
            cpu_runs[windows], _ = children_cpu(lambda: run_coupled(run_dir, progress=None))
        th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
        log = (run_dir / "dem" / "log.liggghts").read_text()
        n = int(re.findall(r"with (\d+) atoms", log)[-1])
        exchanges = int(th["cfd[1]"][-1])
        exchange_s = th["cfd[8]"][-1]

        short, long_ = 200, 2000
        cpu_short, _ = plain_dem(run_dir, tmp, v, short)
        cpu_long, loop = plain_dem(run_dir, tmp, v, long_)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    dem_cpu_step = (cpu_long - cpu_short) / (long_ - short)
    window_cpu = (cpu_runs[a.windows] - cpu_runs[a.windows // 2]) / (a.windows - a.windows // 2)
    result: dict[str, Any] = dict(info)
    result.update({
        "parcels": n, "exchanges": exchanges, "cfd_cells": 64, "ranks": {"dem": 1, "cfd": 1},
        "void_fraction": a.void_fraction,
        "exchange_ns_per_parcel": exchange_s / (exchanges * n) * 1e9,
        "dem_step_ns_per_parcel": loop / (long_ * n) * 1e9,
        "exchange_cpu_ns_per_parcel": (window_cpu - dem_cpu_step) / n * 1e9,
        "dem_step_cpu_ns_per_parcel": dem_cpu_step / n * 1e9,
    })
    result["ratio"] = result["exchange_ns_per_parcel"] / result["dem_step_ns_per_parcel"]
    result["cpu_ratio"] = result["exchange_cpu_ns_per_parcel"] / result["dem_step_cpu_ns_per_parcel"]
    result["load_average_after"] = provenance(command)["load_average"]
    target.file(".json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    if target.committed:
        render()


if __name__ == "__main__":
    main()
