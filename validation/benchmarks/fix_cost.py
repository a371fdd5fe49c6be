"""Cost of fix bgk/collision per parcel-step next to the integrator, same atoms, same run.

    python validation/benchmarks/fix_cost.py [--parcels 100000] [--steps 200] [--repeat 7]
        [--write-results | --out PREFIX]

One LIGGGHTS process builds N parcels (no contacts: pair_style none) and then
runs, after one warm-up run, `--repeat` rounds of: a run with only `fix
nve/sphere` (the integrator), then for each set-up a run with nve/sphere plus
fix bgk/collision followed by another integrator run. The set-ups: dry
isothermal, the same writing the per-atom array every collision step
(`peratom yes`; the default `auto` writes it only at the run's end here, as
nothing reads it), one species isothermal, two species thermal; their order
rotates from round to round. Each fix run is compared with the mean of the
integrator runs just before and after it, so that a machine whose load drifts
changes both alike: the fix's cost is the difference of the run times, its
ratio that difference over the integrator's run time. Run times are the
LIGGGHTS process's time on a CPU during the run (its main thread's
/proc/PID/schedstat, read by `shell` before and after each run), which time
slices given to other processes do not inflate as they do the wall-clock loop
time (it includes the run's setup, a few ms); both are recorded, and the
loop time is used where schedstat is missing. Reported per set-up: the median over the rounds, the interquartile
range and the extremes. Writes fix_cost.json (with the command, commit,
machine and load average) and fix_cost.png into output/ next to this script
(ignored by git), the committed ones next to it with --write-results, or at
the --out prefix.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

import numpy as np

from bgkcfd import provenance, replace_block, run_liggghts
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, results_of

REPORT = Path(__file__).resolve().parent.parent / "speed-accuracy.md"

# set-up: (fix bgk/collision arguments after the grid, the filmMass property it needs)
SETUPS: dict[str, tuple[str, str]] = {
    "dry": ("species 0", ""),
    "dry, peratom yes": ("species 0 peratom yes", ""),
    "one species": ("species 1 water 1000", "fix mf all property/atom filmMass scalar yes no no 1e-9"),
    "two species + thermal": ("species 2 water 1000 ethanol 800 thermal cp 4180 2440",
                              "fix mf all property/atom filmMass vector yes no no 1e-9 2e-10"),
}
BASELINE = "integrator"
# prints the LIGGGHTS process's time on a CPU [ns]: sh's parent is LIGGGHTS, $ in quotes is left to sh
ON_CPU = 'shell "read t rest < /proc/$PPID/schedstat; echo BENCH-CPU $t"\n'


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


def schedule(repeat: int) -> list[str]:
    """Labels of the timed runs in order: rounds of integrator, set-up, integrator, set-up, ...,
    ending with an integrator run; the set-ups' order rotates by one each round."""
    names = list(SETUPS)
    runs = [BASELINE]
    for r in range(repeat):
        for name in names[r % len(names):] + names[: r % len(names)]:
            runs += [name, BASELINE]
    return runs


def deck(n: int, steps: int, repeat: int, cells_per_side: int) -> str:
    """The benchmark input: the parcel lattice, a warm-up run, then the runs of `schedule`,
    each between two readings of the process's CPU time."""
    def timed(label: str) -> str:
        return f'print "BENCH {label}"\n{ON_CPU}run {steps}\n{ON_CPU}'

    lines = parcel_lattice(n, steps=steps) + timed("warm-up")
    grid = f"grid {cells_per_side} {cells_per_side} {cells_per_side} solid_density 2500"
    for label in schedule(repeat):
        if label == BASELINE:
            lines += timed(label)
            continue
        args, film = SETUPS[label]
        lines += (film + "\n" if film else "") + f"fix bgk all bgk/collision {grid} {args}\n"
        lines += timed(label) + "unfix bgk\n" + ("unfix mf\n" if film else "")
    return lines


def parse(output: str) -> list[tuple[str, float, float | None]]:
    """(label, loop time [s], time on a CPU [s], None without schedstat) of every timed run, in
    the order they ran (the warm-up left out)."""
    runs: list[tuple[str, float, float | None]] = []
    label, loop, cpu = None, None, []
    for line in output.splitlines():
        if m := re.match(r"BENCH-CPU ?(\d*)$", line):
            cpu.append(int(m.group(1)) if m.group(1) else None)
        elif m := re.match(r"BENCH (.+)$", line):
            label, loop, cpu = m.group(1).strip(), None, []
        elif m := re.match(r"Loop time of ([0-9.eE+-]+) on", line):
            loop = float(m.group(1))
        if label and loop is not None and len(cpu) == 2:
            if label != "warm-up":
                on_cpu = None if None in cpu else (cpu[1] - cpu[0]) * 1e-9
                runs.append((label, loop, on_cpu))
            label = None
    return runs


def spread(values: np.ndarray) -> dict[str, float]:
    """Median, quartiles and extremes of `values`."""
    q25, median, q75 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q25": float(q25), "q75": float(q75), "min": float(values.min()),
            "max": float(values.max())}


def paired(labels: list[str], times: np.ndarray, per_step: float) -> dict:
    """Per set-up, the fix's cost [ns per parcel-step] and its ratio to the integrator, each fix
    run against the mean of the integrator runs next to it: spreads and, under "ratios", all."""
    extra: dict[str, list[float]] = {name: [] for name in SETUPS}
    ratios: dict[str, list[float]] = {name: [] for name in SETUPS}
    for k in range(1, len(labels), 2):
        base = 0.5 * (times[k - 1] + times[k + 1])
        extra[labels[k]].append((times[k] - base) * per_step)
        ratios[labels[k]].append((times[k] - base) / base)
    return {"integrator_ns": spread(times[0::2] * per_step),
            "fix_ns": {name: spread(np.array(v)) for name, v in extra.items()},
            "ratio": {name: spread(np.array(v)) for name, v in ratios.items()}, "ratios": ratios}


def analyse(runs: list[tuple[str, float, float | None]], natoms: int, steps: int) -> dict:
    """The costs from the runs' times on a CPU ("timing": "cpu") or, if schedstat gave none, from
    their loop times ("wall"); the loop-time figures also under "wall"; the raw times under "times"."""
    labels = [label for label, _, _ in runs]
    if labels[0] != BASELINE or labels[-1] != BASELINE or any(
            (labels[k] == BASELINE) == (k % 2 == 1) for k in range(len(labels))):
        raise RuntimeError(f"fix_cost: expected integrator runs between all set-up runs, got {labels}")
    per_step = 1e9 / (natoms * steps)
    loop = np.array([t for _, t, _ in runs])
    cpu = None if any(c is None for _, _, c in runs) else np.array([c for _, _, c in runs])
    result = {"timing": "wall" if cpu is None else "cpu", **paired(labels, loop if cpu is None else cpu, per_step)}
    result["wall"] = paired(labels, loop, per_step)
    result["times"] = {"labels": labels, "loop_s": loop.tolist(), "cpu_s": None if cpu is None else cpu.tolist()}
    return result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, nargs="+", default=[100000])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeat", type=int, default=7, help="rounds of runs (each set-up once per round)")
    p.add_argument("--parcels-per-cell", type=float, default=20.0)
    add_output_options(p, "fix_cost", out="prefix of the JSON and PNG files")
    a = p.parse_args()
    if a.repeat < 1 or a.steps < 1 or min(a.parcels) < 1:
        p.error(f"--repeat, --steps and --parcels must be >= 1, got {a.repeat}, {a.steps}, {a.parcels}")
    target = results_of(a, "fix_cost")
    command = target.command("fix_cost", [
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(a).items() if k not in ("out", "write_results")])
    result = {**provenance(command), "ranks": 1, "setups": {k: v[0] for k, v in SETUPS.items()}, "runs": []}
    for n in a.parcels:
        cells = max(1, round((n / a.parcels_per_cell) ** (1 / 3)))
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "in.bench"
            path.write_text(deck(n, a.steps, a.repeat, cells))
            out = run_liggghts(path, timeout=7200).output
        natoms = int(re.findall(r"steps with (\d+) atoms", out)[-1])  # of the last run's loop
        run = {"parcels": natoms, "cells": cells**3, "steps": a.steps, "repeat": a.repeat,
               **analyse(parse(out), natoms, a.steps)}
        result["runs"].append(run)
        print(summary(run), flush=True)
    result["load_average_after"] = provenance(command)["load_average"]
    target.file(".json").write_text(json.dumps(result, indent=1) + "\n")
    plot(result, target.file(".png"))
    if target.committed:
        render()


def render(report: Path = REPORT, results: Path | None = None) -> None:
    """The committed results as the table of the block ``fix-cost`` of ``report``: per set-up and parcel
    count the median cost per parcel-step, its ratio to the integrator's and the interquartile range."""
    r = json.loads((results or COMMITTED / "fix_cost.json").read_text())
    runs = r["runs"]
    rows = ["| ns per parcel-step (ratio to the integrator: median, IQR) | "
            + " | ".join(f"{run['parcels']:,} parcels" for run in runs) + " |",
            "|---" * (len(runs) + 1) + "|",
            "| whole LIGGGHTS step, `pair_style none` + `nve/sphere` | "
            + " | ".join(f"{run['integrator_ns']['median']:.1f}" for run in runs) + " |"]
    for name, args in r["setups"].items():
        rows.append(f"| fix, {name} (`{args}`) | " + " | ".join(
            f"{run['fix_ns'][name]['median']:.1f} ({run['ratio'][name]['median']:.2f}×, "
            f"{run['ratio'][name]['q25']:.2f}–{run['ratio'][name]['q75']:.2f})" for run in runs) + " |")
    machine = r["machine"]
    rows += ["", f"Commit `{str(r['commit'])[:10]}`{' (tree modified)' if r.get('dirty') else ''}; "
             f"`{r['command']}`; {machine['node']}, {machine['cpu']}, {machine.get('cores', '?')} cores; "
             f"{r['runs'][0]['repeat']} interleaved rounds of {r['runs'][0]['steps']} steps, "
             f"{r['runs'][0]['timing']} time; load average before "
             f"{', '.join(map(str, r['load_average']))}, after {', '.join(map(str, r['load_average_after']))}."]
    replace_block(report, "fix-cost", "\n".join(rows))
    render_damping(report, r)


def render_damping(report: Path, fix: dict, damping_file: Path | None = None) -> None:
    """The block ``fix-vs-damping`` of ``report``: MPPICFoam's relaxation damping per parcel-step
    (mppic_damping.json) beside the fix's one-species cost at the parcel count nearest 1e5 (``fix``, the
    fix_cost results), each with the machine that measured it."""
    damping = json.loads((damping_file or COMMITTED / "mppic_damping.json").read_text())
    added = damping["added_ns_per_parcel_step"]["relaxation"]["step_cpu_ns"]
    whole = damping["whole_step_ns_per_parcel"]["none"]["mean"]
    run = min(fix["runs"], key=lambda x: abs(x["parcels"] - 1e5))
    one = run["fix_ns"]["one species"]["median"]
    pairs = sum(1 for name in damping["order"] if name.endswith("-relaxation"))
    same = damping["machine"]["cpu"] == fix["machine"]["cpu"]
    text = (f"Damping adds **{added['mean']:.0f} ns per parcel-step** ({added['min']:.0f}–{added['max']:.0f} over "
            f"{pairs} pairs of runs, CPU time; {damping['machine']['cpu']}, `{damping['command']}`). The whole "
            f"MPPICFoam step without damping costs {whole / 1000:.2f} µs. `fix bgk/collision` with one species "
            f"costs {one:.1f} ns per parcel-step at {run['parcels']:,} parcels (the table above; "
            f"{fix['machine']['cpu']}): **{added['mean'] / one:.0f}× less** than the damping alone"
            + ("" if same else " (measured on two machines of the same kind of VM)")
            + ", and it also exchanges liquid and heat.")
    replace_block(report, "fix-vs-damping", text)


def summary(run: dict) -> str:
    """One line per set-up: median ratio with its interquartile range and extremes."""
    i = run["integrator_ns"]
    lines = [f"{run['parcels']} parcels, {run['cells']} cells, {run['repeat']} rounds of {run['steps']} steps, "
             f"{run['timing']} time: integrator {i['median']:.2f} ns per parcel-step (IQR {i['q25']:.2f}-{i['q75']:.2f})"]
    for name, r in run["ratio"].items():
        f, w = run["fix_ns"][name], run["wall"]["ratio"][name]
        lines.append(f"  {name:22s} fix {f['median']:6.2f} ns  ratio {r['median']:.3f} "
                     f"(IQR {r['q25']:.3f}-{r['q75']:.3f}, min-max {r['min']:.3f}-{r['max']:.3f}; "
                     f"loop times: {w['median']:.3f}, IQR {w['q25']:.3f}-{w['q75']:.3f})")
    return "\n".join(lines)


def plot(result: dict, path: Path) -> None:
    """Left: ns per parcel-step against parcels (median, bars: interquartile range), fix set-ups
    next to the integrator. Right: each set-up's ratio to the integrator per round and median."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result["runs"]
    n = np.array([r["parcels"] for r in runs], dtype=float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))

    def with_iqr(axis, x, stats, fmt, label):
        med = np.array([s["median"] for s in stats])
        err = np.array([[s["median"] - s["q25"] for s in stats], [s["q75"] - s["median"] for s in stats]])
        axis.errorbar(x, med, yerr=err, fmt=fmt, capsize=3, label=label)

    with_iqr(ax, n, [r["integrator_ns"] for r in runs], "k-o", "whole step: nve/sphere, no contacts")
    for name in SETUPS:
        with_iqr(ax, n, [r["fix_ns"][name] for r in runs], "-s", f"fix bgk/collision, {name}")
    ax.set_xscale("log")
    ax.set(xlabel="parcels", ylabel="ns per parcel-step", ylim=(0, None))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)

    width = 0.8 / max(1, len(runs))
    for j, r in enumerate(runs):
        for k, name in enumerate(SETUPS):
            x = k + (j - (len(runs) - 1) / 2) * width
            values = r["ratios"][name]
            bx.plot(np.full(len(values), x), values, ".", color=f"C{j}", alpha=0.5)
            bx.plot([x - 0.4 * width, x + 0.4 * width], [r["ratio"][name]["median"]] * 2, "-", color=f"C{j}",
                    lw=2, label=f"{r['parcels']} parcels" if k == 0 else None)
    bx.set_xticks(range(len(SETUPS)), list(SETUPS), fontsize=8)
    bx.set(ylabel="fix cost / integrator step", ylim=(0, None))
    bx.set_title(f"each round (dots) and the median (bars), {runs[0]['timing']} time", fontsize=9)
    bx.grid(True, axis="y", alpha=0.3)
    bx.legend(fontsize=7)
    load = ", ".join(f"{x:.1f}" for x in result.get("load_average", []))
    fig.suptitle(f"1 rank, {result['machine']['cpu']}, load average {load}"[:110], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
