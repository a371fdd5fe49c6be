"""Cost of OpenFOAM MPPICFoam's ``dampingModel relaxation`` per parcel-step.

    python validation/benchmarks/mppic_damping.py [--parcels 40000] [--steps 150] [--repeats 3]
                                                   [--attribute] [--timeout 180] [--keep]
                                                   [--write-results | --out FILE]

A closed, orthogonal blockMesh box (template: mppic-damping-case/ next to this
script) holding a fixed set of parcels, put in at the first step by
``manualInjection`` at seeded random positions; walls rebound every parcel, so
the parcel count is the same at every step. MPPICFoam (Debian's OpenFOAM
v1912) runs the same case with ``dampingModel none`` and with ``dampingModel
relaxation`` (the injectionChannel tutorial's coefficients), everything else
equal (packing and isotropy off), alternately: none, relaxation, none,
relaxation, ... in one invocation. ``--attribute`` adds, per repeat, a run with
only ``isotropyModel stochastic`` and one with only ``packingModel implicit``.

Measured from OpenFOAM's own timing, over the steps after a warm-up window:

* step: the increase of ``ExecutionTime`` (process CPU time) per time step,
  write steps left out, divided by the parcel count: the whole MPPICFoam step
  (cloud and an 8000-cell PIMPLE step);
* cloud: the increase of the profiling total of ``cloud::solve`` (controlDict
  ``profiling``, written to ``<time>/uniform/profiling`` at every write) per
  step, per parcel. OpenFOAM's profiling clock is wall time, so this one
  grows when other processes share the core (each run records its CPU share);
  ExecutionTime is CPU time, in 10 ms ticks, averaged over the steps;
* damping: relaxation - none of each adjacent pair, from both; mean, smallest
  and largest over the pairs.

Writes mppic_damping.json (with the command, commit, machine and load average
before and after the runs) into output/ next to this script (ignored by git),
the committed one next to it with --write-results, or the --out file, and
prints the ns per parcel-step of damping and of the whole step. Exits
non-zero with a message when a run fails or diverges, or when the parcel
count is not steady. --write-results also renders the numbers of
mppic_damping.md (its mppic-* blocks) from the JSON (`render`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import CoupledRunError, provenance, run_openfoam
from bgkcfd._report import _table, results_line, write_blocks
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, given_arguments, results_of

HERE = Path(__file__).resolve().parent
TEMPLATE = HERE / "mppic-damping-case"
REPORT = HERE / "mppic_damping.md"

#: MPPIC sub-models of each variant (the cloud properties' packing, damping, isotropy)
VARIANTS: dict[str, dict[str, str]] = {
    "none": {"PACKING": "none", "DAMPING": "none", "ISOTROPY": "none"},
    "relaxation": {"PACKING": "none", "DAMPING": "relaxation", "ISOTROPY": "none"},
    "isotropy": {"PACKING": "none", "DAMPING": "none", "ISOTROPY": "stochastic"},
    "packing": {"PACKING": "implicit", "DAMPING": "none", "ISOTROPY": "none"},
}

SIDE = 0.04          # box side [m]
CELLS = 20           # cells per side
DT = 1e-4            # time step [s]
DIAMETER = 300e-6    # particle diameter [m]
RHO = 2526.0         # particle density [kg/m^3]
ALPHA_P = 0.05       # mean solid volume fraction
SEED = 15485863


class BenchmarkError(RuntimeError):
    """A run failed, diverged, or did not hold a steady parcel count."""


def fill(text: str, values: dict[str, str]) -> str:
    """Replace ``@KEY@`` tokens and check that none is left.

    Parameters
    ----------
    text
        Template text.
    values
        Token names (without at-signs) and their replacements.

    Returns
    -------
    str
        The filled text.
    """
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise BenchmarkError(f"template tokens not filled: {sorted(set(left))}")
    return text


def positions_file(parcels: int, seed: int) -> str:
    """An OpenFOAM ``vectorField`` of uniform random parcel positions in the box.

    Parameters
    ----------
    parcels
        Number of positions.
    seed
        Seed of the generator (fixed: every variant gets the same parcels).

    Returns
    -------
    str
        The text of ``constant/kinematicCloudPositions``.
    """
    margin = DIAMETER
    x = np.random.default_rng(seed).uniform(margin, SIDE - margin, size=(parcels, 3))
    rows = "\n".join(f"({a:.7e} {b:.7e} {c:.7e})" for a, b, c in x)
    return ("FoamFile { version 2.0; format ascii; class vectorField; object kinematicCloudPositions; }\n"
            f"// written by mppic_damping.py, seed {seed}\n{parcels}\n(\n{rows}\n)\n")


def write_case(dst: Path, *, variant: str, parcels: int, steps: int, window: int) -> None:
    """Copy the template to ``dst`` and fill it for one variant.

    Parameters
    ----------
    dst
        New case folder.
    variant
        Key of :data:`VARIANTS`.
    parcels
        Number of parcels.
    steps
        Number of time steps of the run (a multiple of ``window``).
    window
        Steps between writes (profiling snapshots).
    """
    particle_volume = math.pi / 6 * DIAMETER**3
    n_particle = ALPHA_P * SIDE**3 / (parcels * particle_volume)
    values = {"SIDE": repr(SIDE), "CELLS": str(CELLS), "DT": repr(DT), "ENDTIME": f"{steps * DT:.10g}",
              "WINDOW": str(window), "AVERAGING": "basic", "RHO": repr(RHO), "DIAMETER": repr(DIAMETER),
              "NPARTICLE": f"{n_particle:.6g}", **VARIANTS[variant]}
    shutil.copytree(TEMPLATE, dst)
    for path in dst.rglob("*"):
        if path.is_file():
            path.write_text(fill(path.read_text(), values))
    (dst / "constant" / "kinematicCloudPositions").write_text(positions_file(parcels, SEED))


def parse_log(log: Path) -> dict[str, np.ndarray]:
    """Per-step time, CPU time, wall time and parcel count of an MPPICFoam log.

    Parameters
    ----------
    log
        The solver's log.

    Returns
    -------
    dict
        ``time``, ``cpu`` (ExecutionTime), ``clock`` (ClockTime) and ``parcels``
        (current number of parcels after the cloud evolved), one entry per step.
    """
    text = log.read_text(errors="replace")
    if re.search(r"\bnan\b|\binf\b|FOAM FATAL|FOAM aborting", text, flags=re.I):
        raise BenchmarkError(f"{log}: the run diverged (nan/inf or fatal error)")
    blocks = re.split(r"^Time = ", text, flags=re.M)[1:]
    rows: list[tuple[float, float, float, int]] = []
    for block in blocks:
        t = float(block.split()[0])
        n = re.findall(r"Current number of parcels\s*=\s*(\d+)", block)
        ex = re.search(r"ExecutionTime = ([0-9.eE+-]+) s\s+ClockTime = ([0-9.eE+-]+) s", block)
        if not n or not ex:
            raise BenchmarkError(f"{log}: step at t = {t} has no parcel count or ExecutionTime")
        rows.append((t, float(ex.group(1)), float(ex.group(2)), int(n[-1])))
    if not rows or "End" not in text.splitlines()[-3:]:
        raise BenchmarkError(f"{log}: the run did not reach End")
    a = np.array(rows)
    return {"time": a[:, 0], "cpu": a[:, 1], "clock": a[:, 2], "parcels": a[:, 3].astype(int)}


def cloud_solve_total(case: Path, time_name: str) -> float:
    """Profiling total [s] of ``cloud::solve`` up to a write time.

    Parameters
    ----------
    case
        Case folder.
    time_name
        Name of the write-time folder.

    Returns
    -------
    float
        ``totalTime`` of the ``cloud::solve`` entry of ``<time>/uniform/profiling``.
    """
    path = case / time_name / "uniform" / "profiling"
    if not path.exists():
        raise BenchmarkError(f"no profiling output {path}")
    text = path.read_text()
    m = re.search(r'description\s+"cloud::solve";[^}]*?totalTime\s+([0-9.eE+-]+);', text)
    if not m:
        raise BenchmarkError(f"{path}: no cloud::solve entry")
    return float(m.group(1))


def measure(case: Path, *, parcels: int, window: int, timeout: float) -> dict[str, Any]:
    """Run MPPICFoam on a prepared case and reduce its timing.

    The first window (injection, first allocations) is a warm-up and left out.

    Parameters
    ----------
    case
        Case folder written by :func:`write_case`.
    parcels
        Expected parcel count.
    window
        Steps between writes.
    timeout
        Wall-time limit of the solver run [s].

    Returns
    -------
    dict
        Per-parcel-step costs [ns] of the whole step (CPU and wall) and of
        ``cloud::solve`` (wall), the measured steps, the run's wall time and
        its CPU share (CPU time / wall time of the solver process: below 1
        when other processes took the core).
    """
    run_openfoam("blockMesh", case, timeout=60)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    log = run_openfoam("MPPICFoam", case, timeout=timeout)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    s = parse_log(log)
    if not np.all(s["parcels"] == parcels):
        bad = np.flatnonzero(s["parcels"] != parcels)
        raise BenchmarkError(f"{log}: parcel count not steady: {parcels} injected, "
                             f"{s['parcels'][bad[0]]} at step {bad[0] + 1} ({bad.size} steps differ)")
    steps = s["time"].size
    if steps % window or steps < 2 * window:
        raise BenchmarkError(f"{log}: {steps} steps, expected a multiple of {window} and at least two windows")
    step_no = np.arange(1, steps + 1)
    d_cpu, d_clock = np.diff(s["cpu"]), np.diff(s["clock"])
    # increments of step k (k = 2..steps); leave out the warm-up window and write steps
    keep = (step_no[1:] > window) & (step_no[1:] % window != 0)
    write_times = [f"{s['time'][k - 1]:.10g}" for k in range(window, steps + 1, window)]
    totals = np.array([cloud_solve_total(case, name) for name in write_times])
    cloud = np.diff(totals) / window  # per step, windows after the warm-up
    per = 1e9 / parcels
    return {
        "steps_measured": int(keep.sum()), "windows_measured": int(cloud.size), "run_wall_s": wall,
        "run_cpu_share": cpu / wall,
        "step_cpu_ns": float(np.mean(d_cpu[keep]) * per),
        "step_clock_ns": float(np.mean(d_clock[keep]) * per),
        "step_cpu_ns_median": float(np.median(d_cpu[keep]) * per),
        "cloud_ns": float(np.mean(cloud) * per),
        "cloud_ns_windows": [float(c * per) for c in cloud],
    }




def spread(values: list[float]) -> dict[str, float]:
    """Mean, smallest and largest of a list of measurements."""
    return {"mean": float(np.mean(values)), "min": float(np.min(values)), "max": float(np.max(values))}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, default=40000)
    p.add_argument("--steps", type=int, default=150, help="time steps per run, warm-up window included")
    p.add_argument("--window", type=int, default=25, help="steps between profiling snapshots (writes)")
    p.add_argument("--repeats", type=int, default=3, help="pairs none/relaxation, run alternately")
    p.add_argument("--attribute", action="store_true", help="also isotropy-only and packing-only runs")
    p.add_argument("--timeout", type=float, default=180, help="wall-time limit of one solver run [s]")
    p.add_argument("--keep", action="store_true", help="keep the run folders (printed)")
    add_output_options(p, "mppic_damping.json", out="the JSON file", metavar="FILE",
                       renders="the mppic-* blocks of validation/benchmarks/mppic_damping.md")
    a = p.parse_args()
    target = results_of(a, "mppic_damping.json")
    if a.steps % a.window or a.steps < 2 * a.window:
        p.error("--steps must be a multiple of --window and at least two windows")
    order = ["none", "relaxation"] + (["isotropy", "packing"] if a.attribute else [])
    command = target.command("mppic_damping", given_arguments(sys.argv[1:]))
    info = provenance(command)  # commit, tree, machine and the load average before the runs
    tmp = Path(tempfile.mkdtemp(prefix="mppic-damping-"))
    runs: list[dict[str, Any]] = []
    try:
        for r in range(a.repeats):
            for variant in order:
                case = tmp / f"{r}-{variant}"
                write_case(case, variant=variant, parcels=a.parcels, steps=a.steps, window=a.window)
                m = measure(case, parcels=a.parcels, window=a.window, timeout=a.timeout)
                runs.append({"repeat": r, "variant": variant, **m, "loadavg_1min_after": os.getloadavg()[0]})
                print(f"repeat {r} {variant:10s}: step {m['step_cpu_ns']:7.1f} ns/parcel (cpu), "
                      f"{m['step_clock_ns']:7.1f} (wall); cloud::solve {m['cloud_ns']:7.1f} ns/parcel "
                      f"[{m['run_wall_s']:.0f} s, cpu share {m['run_cpu_share']:.2f}]", flush=True)
                if not a.keep:
                    shutil.rmtree(case)
    except (BenchmarkError, CoupledRunError) as e:
        print(f"mppic_damping: FAILED: {e}", file=sys.stderr)
        print(f"run folders kept in {tmp}", file=sys.stderr)
        return 1

    def of(variant: str, key: str) -> list[float]:
        return [x[key] for x in runs if x["variant"] == variant]

    extra: dict[str, Any] = {}
    for variant in order[1:]:
        extra[variant] = {
            key: spread([b - n for b, n in zip(of(variant, key), of("none", key))])
            for key in ("step_cpu_ns", "step_clock_ns", "cloud_ns")}
    result = {
        **info, "load_average_after": provenance(command)["load_average"],
        "openfoam": "Debian OpenFOAM v1912, /usr/bin/MPPICFoam, 1 rank",
        "case": {"box_side_m": SIDE, "cells": CELLS**3, "dt_s": DT, "parcels": a.parcels,
                 "particle_diameter_m": DIAMETER, "particle_density": RHO, "mean_solid_fraction": ALPHA_P,
                 "averaging": "basic", "steps_per_run": a.steps, "warmup_steps": a.window,
                 "window": a.window, "seed": SEED, "template": "validation/benchmarks/mppic-damping-case"},
        "order": [f"{x['repeat']}-{x['variant']}" for x in runs],
        "runs": runs,
        "whole_step_ns_per_parcel": {v: spread(of(v, "step_cpu_ns")) for v in order},
        "cloud_solve_ns_per_parcel": {v: spread(of(v, "cloud_ns")) for v in order},
        "added_ns_per_parcel_step": extra,
    }
    json_file = target.file("")
    json_file.write_text(json.dumps(result, indent=2) + "\n")
    d = extra["relaxation"]
    print(f"damping (relaxation - none), {a.repeats} pairs: "
          f"{d['step_cpu_ns']['mean']:.0f} ns/parcel-step from ExecutionTime "
          f"(range {d['step_cpu_ns']['min']:.0f}..{d['step_cpu_ns']['max']:.0f}), "
          f"{d['cloud_ns']['mean']:.0f} from cloud::solve "
          f"(range {d['cloud_ns']['min']:.0f}..{d['cloud_ns']['max']:.0f})")
    w = result["whole_step_ns_per_parcel"]
    print(f"whole MPPICFoam step per parcel: none {w['none']['mean']:.0f} ns, "
          f"relaxation {w['relaxation']['mean']:.0f} ns")
    for variant in order[2:]:
        print(f"{variant} alone adds {extra[variant]['step_cpu_ns']['mean']:.0f} ns/parcel-step "
              f"(cloud::solve {extra[variant]['cloud_ns']['mean']:.0f})")
    print(f"wrote {json_file}" + (f"; run folders in {tmp}" if a.keep else ""))
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    if target.committed:
        render()
    return 0


# ------------------------------------------------------------------ the report

TICK = 0.01  # resolution of OpenFOAM's ExecutionTime [s]


def _span(values: list[float], fmt: str = "{:.0f}", sep: str = "–") -> str:
    """Smallest and largest of ``values`` in ``fmt`` (one value if both print alike)."""
    low, high = fmt.format(min(values)), fmt.format(max(values))
    return low if low == high else f"{low}{sep}{high}"


def _what(variant: str) -> str:
    """The sub-model a variant switches on, e.g. ``isotropy stochastic``."""
    return " ".join(f"{key.lower()} {value}" for key, value in VARIANTS[variant].items() if value != "none")


def block_tick(results: dict[str, Any]) -> str:
    """``mppic-tick``: the counted steps and what one ExecutionTime tick is worth per parcel-step."""
    steps = [r["steps_measured"] for r in results["runs"]]
    parcels = results["case"]["parcels"]
    return (f"Each run counts {_span(steps)} steps of {parcels:,} parcels, so one {TICK * 1e3:g} ms tick is worth "
            f"{TICK * 1e9 / (min(steps) * parcels):.1f} ns per parcel-step in the mean.")


def block_run(results: dict[str, Any]) -> str:
    """``mppic-run``: provenance, the solver runs' wall time, the load and the CPU share during the runs."""
    runs = results["runs"]
    after = results.get("load_average_after")
    parts = [f"{len(runs)} solver runs of {sum(r['run_wall_s'] for r in runs):.0f} s wall together (the whole "
             "command's wall time is not recorded)",
             f"1-min load average after each run {_span([r['loadavg_1min_after'] for r in runs], '{:.2f}')}, the "
             f"solver's CPU share {_span([r['run_cpu_share'] for r in runs], '{:.2f}')}"]
    if after:
        parts.append("load average after the runs " + ", ".join(f"{x:.2f}" for x in after))
    return results_line(results, *parts)


def block_table(results: dict[str, Any]) -> str:
    """``mppic-table``: what each sub-model adds and the whole step, per parcel-step (mean and range)."""
    added, whole = results["added_ns_per_parcel_step"], results["whole_step_ns_per_parcel"]
    pairs = sum(1 for name in results["order"] if name.endswith("-relaxation"))

    def row(label: str, s: dict[str, float], bold: bool = False) -> list[str]:
        mean = f"{s['mean']:.0f}"
        return [f"**{label}**" if bold else label, f"**{mean}**" if bold else mean, _span([s["min"], s["max"]],
                                                                                            sep=" … ")]

    rows = [row("relaxation damping adds (ExecutionTime, CPU)", added["relaxation"]["step_cpu_ns"], bold=True),
            row("relaxation damping adds (cloud::solve, wall)", added["relaxation"]["cloud_ns"]),
            row("whole MPPICFoam step, damping none (CPU)", whole["none"]),
            row("whole MPPICFoam step, damping relaxation (CPU)", whole["relaxation"])]
    rows += [row(f"{_what(v)} alone adds (CPU)", added[v]["step_cpu_ns"]) for v in added if v != "relaxation"]
    return "\n".join(_table([f"ns per parcel-step ({pairs} pairs)", "mean", "range"], rows))


def block_summary(results: dict[str, Any]) -> str:
    """``mppic-summary``: the damping's cost in µs and as a share of the whole step without it."""
    damping = results["added_ns_per_parcel_step"]["relaxation"]["step_cpu_ns"]
    none = results["whole_step_ns_per_parcel"]["none"]
    return (f"So relaxation damping costs **{_span([damping['min'] / 1e3, damping['max'] / 1e3], '{:.2f}')} µs per "
            f"parcel-step** here (mean {damping['mean'] / 1e3:.2f} µs), {100 * damping['mean'] / none['mean']:.0f} % "
            f"of a whole MPPICFoam step without damping ({_span([none['min'] / 1e3, none['max'] / 1e3], '{:.2f}')} "
            f"µs per parcel, {results['case']['cells']}-cell PIMPLE step included).")


def block_load(results: dict[str, Any]) -> str:
    """``mppic-load``: whether the wall-clock cloud::solve numbers can be trusted next to the CPU ones."""
    share = [r["run_cpu_share"] for r in results["runs"]]
    cloud_none = results["cloud_solve_ns_per_parcel"]["none"]["mean"]
    step_none = results["whole_step_ns_per_parcel"]["none"]["mean"]
    added = results["added_ns_per_parcel_step"]["relaxation"]
    text = (f"* The solver got a CPU share of {_span(share, '{:.2f}')} of its wall time. The CPU-time numbers are "
            "the headline ones: ")
    if cloud_none < step_none:
        text += (f"here the wall-clock cloud::solve numbers agree with them (damping adds "
                 f"{added['cloud_ns']['mean']:.0f} ns by cloud::solve against {added['step_cpu_ns']['mean']:.0f} ns "
                 f"by ExecutionTime), and cloud::solve without damping ({cloud_none:.0f} ns) stays below the whole "
                 f"step's CPU time ({step_none:.0f} ns), as it should.")
    else:
        text += (f"the wall-clock cloud::solve numbers are inflated by the low CPU share: cloud::solve without "
                 f"damping ({cloud_none:.0f} ns) even exceeds the whole step's CPU time ({step_none:.0f} ns).")
    return text + (" On a shared machine the wall-clock numbers grow with the load, and CPU time can rise under "
                   "contention too (shared caches).")


def render(report: Path = REPORT, results: Path | None = None) -> None:
    """The numbers of ``report`` from the results (default: the committed ``mppic_damping.json``): every
    ``mppic-*`` block (provenance, the table, the summary and the caveat on the load).

    Parameters
    ----------
    report
        The Markdown report holding the blocks.
    results
        The results file to render.
    """
    r = json.loads((results or COMMITTED / "mppic_damping.json").read_text())
    write_blocks(report, {"mppic-tick": block_tick(r), "mppic-run": block_run(r), "mppic-table": block_table(r),
                          "mppic-summary": block_summary(r), "mppic-load": block_load(r)}, "mppic-")


if __name__ == "__main__":
    sys.exit(main())
