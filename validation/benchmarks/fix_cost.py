"""Cost of fix bgk/collision per parcel-step next to the integrator, same atoms, same run.

    python validation/benchmarks/fix_cost.py [--parcels 100000] [--steps 200] [--repeat 2]

One LIGGGHTS process builds N parcels (no contacts: pair_style none), then
alternates runs with only `fix nve/sphere` and runs with nve/sphere plus
fix bgk/collision in three set-ups (dry isothermal, one species isothermal,
two species thermal). The fix's cost is the difference of loop times. Writes
fix_cost.json and fix_cost.png next to this script.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

import numpy as np

from bgkcfd import provenance, run_liggghts

HERE = Path(__file__).resolve().parent
SETUPS = {
    "dry": "species 0",
    "one species": "species 1 water 1000",
    "two species + thermal": "species 2 water 1000 ethanol 800 thermal cp 4180 2440",
}


def parcel_lattice(n: int, *, extra: str = "", steps: int = 200) -> str:
    """LIGGGHTS commands: about n parcels on a jittered lattice (0.5 mm, pair none),
    N_p = 5, solid cores of 100 um radius, random velocities, nve/sphere.
    `extra` goes before create_box (e.g. a processors command)."""
    side = round(n ** (1 / 3))
    spacing = 0.0005
    box = side * spacing
    return f"""
atom_style granular
atom_modify map array sort 1000 {spacing * 2}
boundary p p p
newton off
communicate single vel yes
units si
{extra}
region box block 0 {box} 0 {box} 0 {box} units box
create_box 1 box
lattice sc {spacing}
create_atoms 1 box
displace_atoms all random {spacing / 2} {spacing / 2} {spacing / 2} 15485863
neighbor {spacing} bin
neigh_modify delay 0
pair_style none
set group all diameter 0.0002 density 2500
fix pc all property/atom parcelCount scalar yes no no 5
fix ms all property/atom solidMass scalar yes no no 1.0471975511965976e-08
fix tf all property/atom filmTemp scalar yes no no 300
run 0
variable vx atom 2*random(0,1,49979687)-1
variable vy atom 2*random(0,1,49979687)-1
variable vz atom 2*random(0,1,49979687)-1
set group all vx v_vx vy v_vy vz v_vz
fix integr all nve/sphere
timestep 1e-6
thermo {steps}
"""


def deck(n: int, steps: int, repeat: int, cells_per_side: int) -> str:
    lines = parcel_lattice(n, steps=steps)
    grid = f"grid {cells_per_side} {cells_per_side} {cells_per_side} solid_density 2500"
    for r in range(repeat):
        lines += f'print "BENCH baseline {r}"\nrun {steps}\n'
        for name, args in SETUPS.items():
            film = ""
            if name == "two species + thermal":
                film = "fix mf all property/atom filmMass vector yes no no 1e-9 2e-10\n"
            elif name == "one species":
                film = "fix mf all property/atom filmMass scalar yes no no 1e-9\n"
            lines += film + f"fix bgk all bgk/collision {grid} {args}\n"
            lines += f'print "BENCH {name} {r}"\nrun {steps}\nunfix bgk\n'
            if film:
                lines += "unfix mf\n"
    return lines


def parse(output: str) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {}
    label = None
    for line in output.splitlines():
        m = re.match(r"BENCH (.+) \d+$", line)
        if m:
            label = m.group(1)
        m = re.match(r"Loop time of ([0-9.eE+-]+) on", line)
        if m and label:
            times.setdefault(label, []).append(float(m.group(1)))
            label = None
    return times


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, nargs="+", default=[100000])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--parcels-per-cell", type=float, default=20.0)
    p.add_argument("--out", default=str(HERE / "fix_cost"))
    a = p.parse_args()
    result = {**provenance("python validation/benchmarks/fix_cost.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(a).items() if k != "out")), "ranks": 1, "runs": []}
    for n in a.parcels:
        cells = max(1, round((n / a.parcels_per_cell) ** (1 / 3)))
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "in.bench"
            path.write_text(deck(n, a.steps, a.repeat, cells))
            out = run_liggghts(path, timeout=7200).output
        natoms = int(re.search(r"with (\d+) atoms", out.split("BENCH")[-1]).group(1))
        t = parse(out)
        base = np.array(t["baseline"])
        run = {"parcels": natoms, "cells": cells**3, "steps": a.steps,
               "integrator_ns": float(base.min() / (natoms * a.steps) * 1e9), "fix_ns": {}, "ratio": {}}
        for name in SETUPS:
            extra = (np.array(t[name]) - base) / (natoms * a.steps) * 1e9
            run["fix_ns"][name] = float(extra.min())
            run["ratio"][name] = float(extra.min() / run["integrator_ns"])
        result["runs"].append(run)
        print(json.dumps(run, indent=1))
    Path(a.out + ".json").write_text(json.dumps(result, indent=1))
    plot(result, Path(a.out + ".png"))


def plot(result: dict, path: Path) -> None:
    """ns per parcel-step against parcels, fix set-ups next to the integrator."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result["runs"]
    n = [r["parcels"] for r in runs]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(n, [r["integrator_ns"] for r in runs], "k-o", label="whole step: nve/sphere, no contacts")
    for name in SETUPS:
        ax.plot(n, [r["fix_ns"][name] for r in runs], "-s", label=f"fix bgk/collision, {name}")
    ax.set_xscale("log")
    ax.set(xlabel="parcels", ylabel="ns per parcel-step", ylim=(0, None),
           title=f"1 rank, {result['machine']['cpu']}"[:70])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
