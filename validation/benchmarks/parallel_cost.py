"""fix bgk/collision on 1 and 2 MPI ranks: parallel efficiency and cell-exchange traffic.

    python validation/benchmarks/parallel_cost.py [--parcels 1000000] [--steps 100] [--rounds 3]
        [--repeat 3] [--write-results | --out PREFIX]

For each rank count and two grids (about 20 and 2 parcels per cell), one
LIGGGHTS run alternates runs with only nve/sphere (the integrator) and runs
with the fix (one species, isothermal; created before and removed after each
of its ``--rounds`` runs); each fix run's cost is its time less the mean of
the integrator runs just before and after it, so that a drift of the
machine's speed changes both alike. The LIGGGHTS processes of the four
set-ups are started ``--repeat`` times in turn (1 and 2 ranks interleaved),
and each quantity is reported as the median over all rounds with its
interquartile range: on a 2-core virtual machine the two ranks share memory
bandwidth and the host's scheduling, and single runs of 2 ranks spread by a
fifth. Reported: ns per parcel-step of the integrator and of the fix, the
parallel efficiency T1 / (2 T2) of both from the medians, the share of the
fix's time spent in the cell exchange (global value NS+11), and the doubles
and cells the exchange moved per collision step (NS+9, NS+10), next to the
number of cells. Writes parallel_cost.json into output/ next to this script
(ignored by git), the committed one next to it with --write-results (which
also renders the table of validation/speed-accuracy.md's block
``parallel-cost``), or at the --out prefix.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import provenance, read_thermo, replace_block, run_liggghts
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, given_arguments, results_of
from bgkcfd.benchmarks.fix_cost import parcel_lattice, spread  # the shared parcel scene and statistics

REPORT = Path(__file__).resolve().parent.parent / "speed-accuracy.md"
RANKS = (1, 2)


def deck(n: int, steps: int, grid: int, rounds: int) -> str:
    """The scene, then integrator runs and fix runs in turn: I F I F ... I (``rounds`` fix runs)."""
    fix_run = f"""
fix bgk all bgk/collision grid {grid} {grid} {grid} solid_density 2500 species 1 water 1000
thermo_style custom step f_bgk[10] f_bgk[11] f_bgk[12]
thermo_modify format float %.10g
print "BENCH fix"
run {steps}
unfix bgk
thermo_style custom step atoms
print "BENCH baseline"
run {steps}
"""
    return parcel_lattice(n, extra="processors * 1 1", steps=steps) + f"""
fix mf all property/atom filmMass scalar yes no no 1e-9
print "BENCH baseline"
run {steps}
""" + fix_run * rounds


def measure(n: int, steps: int, grid: int, rounds: int, ranks: int) -> list[dict[str, Any]]:
    """One LIGGGHTS process: per fix run, integrator and fix ns per parcel-step and the exchange's figures."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "in.bench"
        path.write_text(deck(n, steps, grid, rounds))
        out = run_liggghts(path, nprocs=ranks, timeout=3600).output
        thermo = [run for run in read_thermo(Path(tmp) / "log.liggghts") if "bgk[12]" in run]
    # the scene's own warm-up run first
    loops = [float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+) on", out)][-(2 * rounds + 1):]
    natoms = int(re.findall(r"with (\d+) atoms", out)[-1])
    if len(loops) != 2 * rounds + 1 or len(thermo) != rounds:
        raise RuntimeError(f"parallel_cost: {len(loops)} runs and {len(thermo)} fix runs in the log of a deck of "
                           f"{2 * rounds + 1} runs with {rounds} fix runs")
    per_step = 1e9 / (natoms * steps)
    rows = []
    for k in range(rounds):
        before, fix_run, after = loops[2 * k], loops[2 * k + 1], loops[2 * k + 2]
        base = 0.5 * (before + after)
        fix_s = fix_run - base
        th = thermo[k]
        rows.append({"parcels": natoms, "integrator_ns": base * per_step, "fix_ns": fix_s * per_step,
                     # a fix run within the timing noise of the integrator's has no share to give
                     "exchange_share_of_fix": float(th["bgk[12]"][-1]) / fix_s if fix_s > 0 else None,
                     "exchange_doubles_per_step": float(th["bgk[10]"][-1]),
                     "exchange_cells_per_step": float(th["bgk[11]"][-1])})
    return rows


def summarise(grid: int, ranks: int, rows: list[dict[str, Any]], steps: int) -> dict[str, Any]:
    return {"ranks": ranks, "grid": grid, "cells": grid**3, "parcels": int(rows[0]["parcels"]), "steps": steps,
            "rounds": len(rows),
            **{key: spread(np.array([r[key] for r in rows])) for key in ("integrator_ns", "fix_ns")},
            "exchange_share_of_fix": spread(np.array(shares)) if (shares := [r["exchange_share_of_fix"] for r in rows
                                                                   if r["exchange_share_of_fix"] is not None]) else None,
            "exchange_doubles_per_step": rows[-1]["exchange_doubles_per_step"],
            "exchange_cells_per_step": rows[-1]["exchange_cells_per_step"]}


def _share(run: dict[str, Any]) -> str:
    share = run["exchange_share_of_fix"]
    return "–" if share is None else f"{100 * share['median']:.1f} %"


def render(report: Path = REPORT, results: Path | None = None) -> None:
    """The committed results as the table of the block ``parallel-cost`` of ``report``."""
    r = json.loads((results or COMMITTED / "parallel_cost.json").read_text())
    rows = ["| cells | parcels/cell | integrator, 1 → 2 ranks [ns/parcel-step] | fix, 1 → 2 ranks [ns/parcel-step] "
            "(2 ranks: IQR) | parallel efficiency: fix (integrator) | share of the fix in the cell exchange | "
            "exchanged cells / doubles per step |", "|---|---|---|---|---|---|---|"]
    for two in (x for x in r["runs"] if x["ranks"] == 2):
        one = next(x for x in r["runs"] if x["ranks"] == 1 and x["grid"] == two["grid"])
        rows.append(
            f"| {two['grid']}³ = {two['cells']:,} | {two['parcels'] / two['cells']:.0f} | "
            f"{one['integrator_ns']['median']:.1f} → {two['integrator_ns']['median']:.1f} | "
            f"{one['fix_ns']['median']:.1f} → {two['fix_ns']['median']:.1f} ({two['fix_ns']['q25']:.1f}–"
            f"{two['fix_ns']['q75']:.1f}) | {two['fix_parallel_efficiency']:.2f} "
            f"({two['integrator_parallel_efficiency']:.2f}) | {_share(two)} | "
            f"{two['exchange_cells_per_step']:.0f} / {two['exchange_doubles_per_step'] / 1000:.0f} k |")
    m = r["machine"]
    rows += ["", f"Commit `{r['commit'][:10]}`{' (tree modified)' if r.get('dirty') else ''}; `{r['command']}`; "
             f"{m['node']}, {m['cpu']}, {m.get('cores', '?')} cores; medians over {r['runs'][0]['rounds']} rounds "
             f"per set-up; load average before {', '.join(map(str, r['load_average']))}, after "
             f"{', '.join(map(str, r['load_average_after']))}."]
    replace_block(report, "parallel-cost", "\n".join(rows))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--parcels", type=int, default=1000000)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--rounds", type=int, default=3, help="fix runs per LIGGGHTS process")
    p.add_argument("--repeat", type=int, default=3, help="LIGGGHTS processes per set-up, started in turn")
    add_output_options(p, "parallel_cost", out="prefix of the JSON file")
    argv = sys.argv[1:] if argv is None else argv
    a = p.parse_args(argv)
    for name in ("parcels", "steps", "rounds", "repeat"):
        if getattr(a, name) < 1:
            p.error(f"--{name} {getattr(a, name)}: expected a whole number >= 1")
    target = results_of(a, "parallel_cost")
    command = target.command("parallel_cost", given_arguments(argv))
    result: dict[str, Any] = {**provenance(command), "runs": []}
    grids = (round((a.parcels / 20) ** (1 / 3)), round((a.parcels / 2) ** (1 / 3)))
    rows: dict[tuple[int, int], list[dict[str, Any]]] = {(g, n): [] for g in grids for n in RANKS}
    for rep in range(a.repeat):
        for grid in grids:
            for ranks in RANKS:
                rows[grid, ranks] += measure(a.parcels, a.steps, grid, a.rounds, ranks)
                last = rows[grid, ranks][-1]
                print(f"[{rep + 1}/{a.repeat}] {grid}^3 cells, {ranks} rank(s): integrator "
                      f"{last['integrator_ns']:.1f}, fix {last['fix_ns']:.1f} ns per parcel-step", flush=True)
    for (grid, ranks), found in rows.items():
        result["runs"].append(summarise(grid, ranks, found, a.steps))
    for run in result["runs"]:
        if run["ranks"] == 2:
            one = next(x for x in result["runs"] if x["ranks"] == 1 and x["grid"] == run["grid"])
            run["fix_parallel_efficiency"] = one["fix_ns"]["median"] / (2 * run["fix_ns"]["median"])
            run["integrator_parallel_efficiency"] = (one["integrator_ns"]["median"]
                                                     / (2 * run["integrator_ns"]["median"]))
    result["load_average_after"] = provenance(command)["load_average"]
    target.file(".json").write_text(json.dumps(result, indent=1) + "\n")
    if target.committed:
        render()
    print(json.dumps([{k: v for k, v in r.items() if k != "exchange_share_of_fix"} for r in result["runs"]],
                     indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
