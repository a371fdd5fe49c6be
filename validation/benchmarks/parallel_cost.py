"""fix bgk/collision on 1 and 2 MPI ranks: parallel efficiency and cell-exchange traffic.

    python validation/benchmarks/parallel_cost.py [--parcels 1000000] [--steps 100]
        [--write-results | --out PREFIX]

For each rank count and two grids (about 20 and 2 parcels per cell), one
LIGGGHTS run alternates a run with only nve/sphere and a run with the fix
(one species, isothermal); the fix's cost is the difference. Reported: ns per
parcel-step of the fix, its parallel efficiency T1 / (2 T2), the share of the
fix's time spent in the cell exchange (global value NS+11), and the doubles
and cells the exchange moved per collision step (NS+9, NS+10), next to the
number of cells. Writes parallel_cost.json into output/ next to this script
(ignored by git), the committed one next to it with --write-results, or at
the --out prefix.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

from bgkcfd import provenance, read_thermo, run_liggghts
from bgkcfd.benchmarks._outputs import add_output_options, results_of
from bgkcfd.benchmarks.fix_cost import parcel_lattice  # the shared parcel scene


def deck(n: int, steps: int, grid: int) -> str:
    return parcel_lattice(n, extra="processors * 1 1", steps=steps) + f"""
fix mf all property/atom filmMass scalar yes no no 1e-9
print "BENCH baseline"
run {steps}
fix bgk all bgk/collision grid {grid} {grid} {grid} solid_density 2500 species 1 water 1000
thermo_style custom step f_bgk[10] f_bgk[11] f_bgk[12]
thermo_modify format float %.10g
print "BENCH fix"
run {steps}
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, default=1000000)
    p.add_argument("--steps", type=int, default=100)
    add_output_options(p, "parallel_cost", out="prefix of the JSON file")
    a = p.parse_args()
    target = results_of(a, "parallel_cost")
    result = {**provenance(target.command("parallel_cost", ["--parcels", str(a.parcels), "--steps", str(a.steps)])),
              "runs": []}
    for grid in (round((a.parcels / 20) ** (1 / 3)), round((a.parcels / 2) ** (1 / 3))):
        for ranks in (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "in.bench"
                path.write_text(deck(a.parcels, a.steps, grid))
                out = run_liggghts(path, nprocs=ranks, timeout=3600).output
                th = read_thermo(Path(tmp) / "log.liggghts")[-1]
            loops = [float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+) on", out)]
            natoms = int(re.findall(r"with (\d+) atoms", out)[-1])
            base, with_fix = loops[-2], loops[-1]
            fix_s = with_fix - base
            run = {"ranks": ranks, "grid": grid, "cells": grid**3, "parcels": natoms, "steps": a.steps,
                   "integrator_ns": base / (natoms * a.steps) * 1e9,
                   "fix_ns": fix_s / (natoms * a.steps) * 1e9,
                   "exchange_share_of_fix": float(th["bgk[12]"][-1]) / fix_s if fix_s > 0 else None,
                   "exchange_doubles_per_step": float(th["bgk[10]"][-1]),
                   "exchange_cells_per_step": float(th["bgk[11]"][-1])}
            result["runs"].append(run)
            print(json.dumps(run))
    for r in result["runs"]:
        if r["ranks"] == 2:
            one = next(x for x in result["runs"] if x["ranks"] == 1 and x["grid"] == r["grid"])
            r["fix_parallel_efficiency"] = one["fix_ns"] / (2 * r["fix_ns"])
            r["integrator_parallel_efficiency"] = one["integrator_ns"] / (2 * r["integrator_ns"])
    target.file(".json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result["runs"], indent=1))


if __name__ == "__main__":
    main()
