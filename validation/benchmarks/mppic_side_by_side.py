"""The FCC bubbling bed's start-up in OpenFOAM's MPPICFoam and in this project's coupled path, side by side.

    python validation/benchmarks/mppic_side_by_side.py [--sim-time 3.0] [--warm-up 0.2] [--repeats 1]
        [--quick] [--ours ours ours-fast] [--mppic-dt 1e-3] [--packing implicit|explicit] [--timeout S] [--keep]
        [--write-results | --out PREFIX | --render-only]

The scene is cases/fluidized-bed's start-up without the jet: the ``coarse`` variant's cells (10 x 10 x 32
in a 20 x 20 x 65 cm column; ``--quick``: the ``quick`` variant's 5 x 5 x 16), its warm start (20 400
parcels of 70 um FCC, 4800 with --quick, at rest at the same positions, the same particles per parcel),
Wen-Yu drag, air, the inlet ramped in 0.2 s to U0 = 4.2 cm/s, closed to the parcels on every side. Both
sides are written from the case driver (``bgkcfd.cases.fluidized_bed``: ``_write_variant``, ``layout``,
``_parcels``, its constants):

* ours: the driver's start-up folder as it is (LIGGGHTS + ``fix bgk/collision`` + bgkParcelFoam over
  ZeroMQ, one rank each, 1 ms coupling window = CFD step, DEM step 0.25 ms), run by ``bgkcfd.run_coupled``:
  ``ours`` with the case's defaults (the divided volume-fraction kernel, lock step), ``ours-fast`` with the
  two options that buy speed (the boxOverlap kernel, ``lag 1``: the DEM integrates a window ahead of the
  CFD); ``--ours`` chooses which of them run (default both);
* MPPICFoam: Debian's OpenFOAM v1912 solver, one rank, on the column above the distributor (the case's
  cells without its plenum layer, which holds no parcel in ours), from the template
  ``mppic-side-by-side-case/`` next to this script: ``manualInjection`` of the same parcels at t = 0,
  WenYuDrag + gravity, ``packingModel implicit`` (or ``explicit``) with the case's HarrisCrighton
  coefficients, ``dampingModel relaxation``, ``isotropyModel stochastic``, the rest as in the v1912
  tutorials (validation/benchmarks/mppic_side_by_side.md says which and why); time step ``--mppic-dt``.

The runs alternate, MPPICFoam first: MPPICFoam, ours, ours-fast, MPPICFoam, ... (``--repeats`` rounds). Per run:
wall seconds per simulated second from ``--warm-up`` to the end (the CFD log's ClockTime, whole seconds;
mesh generation and start-up excluded), the solver's CPU seconds per simulated second over the same span
(ExecutionTime) and its share of the wall time, the CPU time of all processes of the run over its wall
time, the 1-min load average before and after; the bed's pressure drop from the distributor (the inlet
face's mean p) to the top cell layer over its buoyant weight per area (mean, std over the span), the bed
height (where the layer solid fraction falls below 0.15), and the parcel count. Ours also gets the
case driver's own analysis (its plenum-probe pressure drop, its bed height).

Writes mppic_side_by_side.json and mppic_side_by_side.png into output/ next to this script (ignored by
git), or PREFIX.json / PREFIX.png with --out; --write-results replaces the committed ones next to this
script and renders them into the block mppic-side-by-side of mppic_side_by_side.md (--render-only: that
rendering and the picture alone, from the committed JSON). A code that fails
(its error), a diverged run, an unsteady parcel count, or an option out of range is reported by name
(exit 1, or 2 for an option).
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
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import CoupledRunError, provenance, replace_block, run_coupled, run_openfoam
from bgkcfd.benchmarks._outputs import add_output_options, given_arguments, results_of
from bgkcfd.benchmarks.mppic_damping import BenchmarkError, fill, parse_log
from bgkcfd.cases import fluidized_bed as fb
from bgkcfd._report import DASH
from bgkcfd.cases.gas_fluidized_bed import _stats, read_probes

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CASE = ROOT / "cases" / "fluidized-bed"
TEMPLATE = HERE / "mppic-side-by-side-case"
REPORT = HERE / "mppic_side_by_side.md"
BLOCK = "mppic-side-by-side"

SEED = 15485863                       # the case driver's seed of the warm start (fluidized_bed.run)
#: our set-ups: the case's volume-fraction kernel and fix cfd/coupling's lag
OURS = {"ours": {"kernel": "divided", "lag": 0}, "ours-fast": {"kernel": "boxOverlap", "lag": 1}}
CODES = ("MPPICFoam", *OURS)
NAMES = {"MPPICFoam": "MPPICFoam (OpenFOAM v1912)",
         "ours": "ours (LIGGGHTS + fix bgk/collision + bgkParcelFoam)",
         "ours-fast": "ours with the boxOverlap kernel and lag 1"}
COLOURS = {"MPPICFoam": "tab:orange", "ours": "tab:blue", "ours-fast": "tab:green"}
SOLVER = "MPPICFoam"                  # the command run in the MPPICFoam case (Debian's /usr/bin/MPPICFoam)
#: the variant of cases/fluidized-bed and the default simulated time of the full and the quick benchmark
VARIANT = {False: "coarse", True: "quick"}
SIM_TIME = {False: 3.0, True: 0.4}
THETA_SURFACE = fb.SURFACE_THETA[0]   # the layer solid fraction that defines the bed surface
SERIES_POINTS = 1500                  # at most this many samples of each time series in the JSON
SMOOTHING = 0.05                      # s: running mean of the pressure drop in the picture
#: MPPIC sub-models and the coefficients not taken from the case (the tutorials', v1912)
MPPIC_MODELS = {"averagingMethod": "dual", "dampingModel": "relaxation", "isotropyModel": "stochastic",
                "damping_timeScaleModel": "nonEquilibrium (alphaPacked = the case's, e 0.9)",
                "isotropy_timeScaleModel": "isotropic (alphaPacked = the case's, e 0.9)",
                "implicit": "alphaMin 1e-4, rhoMin 1, applyLimiting true, applyGravity false",
                "explicit": "correctionLimitingMethod absolute, e 0.9",
                "cellValueSourceCorrection": "off", "interpolation": "U.air cellPoint, rho.air and mu.air cell",
                "patchInteraction": "rebound e 1, mu 0 on walls, inlet and outlet",
                "gas": "laminar; PIMPLE 1 outer, 2 correctors; p GAMG 1e-6 (relTol 0.01), U.air smoothSolver 1e-5",
                "alphaMax": 0.9}


class CodeFailed(RuntimeError):
    """One code's run failed, diverged or lost parcels; ``code`` names it."""

    def __init__(self, code: str, message: str):
        super().__init__(f"{NAMES[code]} failed: {message}")
        self.code = code


# ---------------------------------------------------------------------------------------------- cases


def _functions(p_every: int, alpha_every: int, cells: tuple[int, int, int], first_layer: int) -> str:
    """The function objects of an MPPICFoam run: the case driver's probes (p of the top cell layer, alpha.air
    of the cells from ``first_layer`` up) and the inlet face's mean p."""
    nz = cells[2]
    return (fb._probes("probesP", "p", p_every, fb._centres(cells, [nz - 1]))
            + fb._probes("probesAlpha", "alpha.air", alpha_every, fb._centres(cells, list(range(first_layer, nz))))
            + inlet_average(p_every))


def inlet_average(every: int) -> str:
    """A ``surfaceFieldValue`` function object: the area mean of p on the inlet patch every ``every`` steps."""
    return ("    inletP\n    {\n        type surfaceFieldValue;\n        libs (\"libfieldFunctionObjects.so\");\n"
            f"        writeControl timeStep;\n        writeInterval {every};\n        log false;\n"
            "        writeFields false;\n        regionType patch;\n        name inlet;\n"
            "        operation areaAverage;\n        fields (p);\n    }\n")


def steps_per_sample(every_cfd_steps: int, cfd_dt: float, dt: float) -> int:
    """Steps of ``dt`` between samples taken every ``every_cfd_steps`` CFD steps of ``cfd_dt`` in ours."""
    return max(1, round(every_cfd_steps * cfd_dt / dt))


def write_mppic_case(dst: Path, variant: str, *, sim_time: float, dt: float, packing: str) -> dict[str, Any]:
    """The MPPICFoam case of a variant of cases/fluidized-bed: the template filled in, the warm start's
    positions. Returns the layout (``fluidized_bed.layout``) and the mesh's cells."""
    v = fb.VARIANTS[variant]
    cells, lay = v["cells"], fb.layout(v["cells"], v["per_cell"])
    nx, ny, nz = cells
    cfd_dt = fb.interval_of(v) * fb.DEM_DT
    p_every = steps_per_sample(v["p_every"], cfd_dt, dt)
    alpha_every = steps_per_sample(v["alpha_every"], cfd_dt, dt)
    values = {
        "RHO_F": repr(fb.RHO_F), "NU": repr(fb.NU), "G": repr(fb.G), "RHO_P": repr(fb.RHO_P),
        "DIAMETER": repr(fb.D), "NPARTICLE": repr(lay["np"]), "AVERAGING": MPPIC_MODELS["averagingMethod"],
        "PACKING": packing, "DAMPING": MPPIC_MODELS["dampingModel"], "ISOTROPY": MPPIC_MODELS["isotropyModel"],
        "ALPHA_PACKED": repr(fb.PACKING["alphaPacked"]), "P_SOLID": repr(fb.PACKING["pSolid"]),
        "BETA": repr(fb.PACKING["beta"]), "EPS": repr(fb.PACKING["eps"]),
        "NX": str(nx), "NY": str(ny), "NZ": str(nz - 1), "Z0": repr(lay["dz"]), "W": repr(fb.WIDTH),
        "H": repr(fb.HEIGHT), "END": repr(sim_time), "DT": repr(dt),
        "INLET_TABLE": fb._inlet_table([(0.0, 0.0), (fb.RAMP, fb.U_L3)]),
        "FUNCTIONS": _functions(p_every, alpha_every, cells, 1).rstrip("\n"),
    }
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(TEMPLATE, dst)
    for path in dst.rglob("*"):
        if path.is_file():
            path.write_text(fill(path.read_text(), values))
    pos = fb._parcels(cells, v["per_cell"], lay["layers"], SEED)
    rows = "\n".join(f"({x!r} {y!r} {z!r})" for x, y, z in pos.tolist())
    (dst / "constant" / "kinematicCloudPositions").write_text(
        "FoamFile { version 2.0; format ascii; class vectorField; object kinematicCloudPositions; }\n"
        f"// the warm start of cases/fluidized-bed ({variant}), seed {SEED}\n{len(pos)}\n(\n{rows}\n)\n")
    return {**lay, "cells": cells, "mesh_cells": nx * ny * (nz - 1), "p_every": p_every,
            "alpha_every": alpha_every}


def write_ours_case(run_dir: Path, variant: str, *, sim_time: float, warm_up: float,
                    setup: str = "ours") -> tuple[dict[str, Any], dict]:
    """The case driver's start-up folder of a variant, to ``sim_time`` (one checkpoint, at the end), with the
    inlet face's mean p added to its function objects, in one of our set-ups (`OURS`). Returns the variant's
    settings as run and the layout."""
    v = dict(fb.VARIANTS[variant], startup=sim_time, checkpoint=sim_time, average_from=warm_up, **OURS[setup])
    lay = fb._write_variant(CASE, run_dir, v, fb.U_L3, seed=SEED)
    control = run_dir / "cfd" / "system" / "controlDict"
    text = control.read_text().rstrip()
    if not text.endswith("}") or "functions\n{" not in text:
        raise CodeFailed(setup, f"{control}: no functions block to add the inlet's mean p to")
    control.write_text(text[:-1] + inlet_average(v["p_every"]) + "}\n")
    return v, lay


# ------------------------------------------------------------------------------------------- measures


def step_clock(log: Path) -> dict[str, np.ndarray]:
    """Per time step of an OpenFOAM log: the time, ExecutionTime (CPU) and ClockTime (wall) [s]."""
    text = log.read_text(errors="replace")
    rows = []
    for block in re.split(r"^Time = ", text, flags=re.M)[1:]:
        m = re.search(r"ExecutionTime = ([0-9.eE+-]+) s\s+ClockTime = ([0-9.eE+-]+) s", block)
        if m:
            rows.append((float(block.split()[0]), float(m.group(1)), float(m.group(2))))
    if not rows:
        raise BenchmarkError(f"{log}: no time step with ExecutionTime and ClockTime")
    a = np.array(rows)
    return {"time": a[:, 0], "cpu": a[:, 1], "clock": a[:, 2]}


def span_rates(steps: dict[str, np.ndarray], t0: float, t1: float) -> dict[str, float]:
    """Wall and CPU seconds of the solver per simulated second between its steps at t0 and t1."""
    t = steps["time"]
    i0 = int(np.searchsorted(t, t0 - 1e-9))
    i1 = int(np.searchsorted(t, t1 - 1e-9))
    if i1 >= len(t) or i0 >= i1:
        raise BenchmarkError(f"the log's steps ({t[0]:g} to {t[-1]:g} s) do not span {t0:g} to {t1:g} s")
    span = t[i1] - t[i0]
    wall = steps["clock"][i1] - steps["clock"][i0]
    cpu = steps["cpu"][i1] - steps["cpu"][i0]
    return {"span_s": float(span), "span_wall_s": float(wall), "wall_s_per_sim_s": float(wall / span),
            "solver_cpu_s_per_sim_s": float(cpu / span), "solver_cpu_share": float(cpu / wall) if wall > 0 else None}


def _thin(*arrays: np.ndarray) -> list[list[float]]:
    step = max(1, len(arrays[0]) // SERIES_POINTS)
    return [np.asarray(a)[::step].tolist() for a in arrays]


def bed_physics(post: Path, cells: tuple[int, int, int], *, first_layer: int, z_inlet: float, zdist: float,
                t0: float) -> dict[str, Any]:
    """The bed from a run's function objects (``post``: its postProcessing folder): the pressure drop from the
    inlet face (mean p, ``inletP``) to the top cell layer (probes) over the buoyant weight per area, gas
    hydrostatics removed, and the bed height above the distributor (``zdist``) from the layer solid fractions
    of the alpha probes (layers ``first_layer`` up); mean and std after ``t0``, and the series."""
    nx, ny, nz = cells
    dz = fb.HEIGHT / nz
    t_in, p_in = read_probes(post / "inletP" / "0" / "surfaceFieldValue.dat")
    t_p, p = read_probes(post / "probesP" / "0" / "p")
    top = p[:, -nx * ny:].mean(axis=1)
    at_in = {round(t, 9): k for k, t in enumerate(t_in)}
    pairs = [(k, at_in[round(t, 9)]) for k, t in enumerate(t_p) if round(t, 9) in at_in]
    if len(pairs) < 3:
        raise BenchmarkError(f"{post}: the inlet's mean p and the top-layer probes share {len(pairs)} times")
    kp, ki = (np.array(x) for x in zip(*pairs))
    t = t_p[kp]
    z_top = (nz - 0.5) * dz
    dp = (fb.RHO_F * (p_in[ki, 0] - top[kp]) - fb.RHO_F * fb.G * (z_top - z_inlet)) / fb.weight_per_area()
    t_a, a = read_probes(post / "probesAlpha" / "0" / "alpha.air")
    layers = nz - first_layer
    theta = 1.0 - a.reshape(len(t_a), layers, nx * ny).mean(axis=2)
    z = (np.arange(first_layer, nz) + 0.5) * dz
    height = fb.bed_surface(theta, z, THETA_SURFACE) - zdist
    sel, sel_a = t > t0 + 1e-9, t_a > t0 + 1e-9
    if sel.sum() < 6 or sel_a.sum() < 6:
        raise BenchmarkError(f"{post}: fewer than 6 samples after {t0:g} s ({sel.sum()} of p, {sel_a.sum()} of alpha)")
    finite = bool(np.all(np.isfinite(dp)) and np.all(np.isfinite(theta)))
    if not finite:
        raise BenchmarkError(f"{post}: pressure or solid fraction not finite")
    x = dp[sel] - dp[sel].mean()
    half = 0.5 * (t0 + t[-1])
    late, late_a = t > half + 1e-9, t_a > half + 1e-9
    ts, dps = _thin(t, dp)
    return {"dp_over_weight": _stats(dp[sel]), "bed_height": {**_stats(height[sel_a]), "threshold": THETA_SURFACE},
            # close to -1 when the pressure drop alternates from sample to sample
            "dp_lag1_autocorrelation": float(np.corrcoef(x[:-1], x[1:])[0, 1]),
            "late_half": {"from": float(half), "dp_over_weight": _stats(dp[late]) if late.sum() >= 6 else None,
                          "bed_height": _stats(height[late_a]) if late_a.sum() >= 6 else None},
            "max_layer_theta": float(theta[sel_a].max()),
            "series": {"t": ts, "dp_over_weight": dps, "t_alpha": t_a.tolist(), "bed_height": height.tolist()}}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_mppic(case: Path, lay: dict[str, Any], *, t0: float, t1: float, timeout: float) -> dict[str, Any]:
    """blockMesh and MPPICFoam in a case written by `write_mppic_case`; timing and the bed."""
    load = os.getloadavg()[0]
    try:
        run_openfoam("blockMesh", case, timeout=120)
        cpu0, start = _children_cpu(), time.perf_counter()
        log = run_openfoam(SOLVER, case, log=case / "log.MPPICFoam", timeout=timeout)
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu0
        s = parse_log(log)
        if not np.all(s["parcels"] == lay["parcels"]):
            bad = np.flatnonzero(s["parcels"] != lay["parcels"])
            raise BenchmarkError(f"{log}: {lay['parcels']} parcels injected, {s['parcels'][bad[0]]} at "
                                 f"t = {s['time'][bad[0]]:g} s ({bad.size} steps differ)")
        rates = span_rates(s, t0, t1)
        physics = bed_physics(case / "postProcessing", lay["cells"], first_layer=1, z_inlet=lay["dz"],
                              zdist=lay["zdist"], t0=t0)
    except (CoupledRunError, BenchmarkError, OSError, ValueError) as e:
        raise CodeFailed("MPPICFoam", str(e)) from e
    return {**rates, "run_wall_s": wall, "run_cpu_s": cpu, "run_cpu_share": cpu / wall,
            "run_cpu_s_per_sim_s": cpu / t1, "parcels": int(s["parcels"][-1]),
            "steps": int(s["time"].size), "loadavg_1min_before": load, "loadavg_1min_after": os.getloadavg()[0],
            "physics": physics}


def run_ours(run_dir: Path, v: dict[str, Any], lay: dict[str, Any], *, t0: float, t1: float,
             setup: str = "ours") -> dict[str, Any]:
    """The coupled run of a folder written by `write_ours_case`; timing, the bed, the driver's analysis."""
    load = os.getloadavg()[0]
    try:
        cpu0, start = _children_cpu(), time.perf_counter()
        run_coupled(run_dir, progress=None)
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu0
        log = run_dir / "cfd" / "log.bgkParcelFoam"
        if re.search(r"\bnan\b|FOAM FATAL", log.read_text(errors="replace"), flags=re.I):
            raise BenchmarkError(f"{log}: the run diverged (nan or fatal error)")
        steps = step_clock(log)
        rates = span_rates(steps, t0, t1)
        physics = bed_physics(run_dir / "cfd" / "postProcessing", v["cells"], first_layer=0, z_inlet=0.0,
                              zdist=lay["zdist"], t0=t0)
        driver = fb.analyse(run_dir, v, lay)
        if driver["parcels_end"] != lay["parcels"] or not driver["finite"]:
            raise BenchmarkError(f"{run_dir}: {driver['parcels_end']} parcels at the end of {lay['parcels']}, "
                                 f"finite: {driver['finite']}")
    except (CoupledRunError, BenchmarkError, OSError, ValueError, RuntimeError) as e:
        if isinstance(e, CodeFailed):
            raise
        raise CodeFailed(setup, str(e)) from e
    h = driver["bed_height"][f"theta_{THETA_SURFACE}"]
    # the set-up as the run folder states it: the kernel bgkParcelFoam read and the lag the DEM was given
    kernels = re.findall(r"(?m)^voidFractionModel\s+(\w+);",
                         (run_dir / "cfd" / "constant" / "couplingProperties").read_text())
    as_run = {"voidFractionModel": kernels[0] if len(kernels) == 1 else None,
              "lag": tomllib.loads((run_dir / "coupled.toml").read_text())["coupling"].get("lag", 0)}
    return {**rates, "as_run": as_run, "run_wall_s": wall, "run_cpu_s": cpu, "run_cpu_share": cpu / wall,
            "run_cpu_s_per_sim_s": cpu / t1, "parcels": int(driver["parcels_end"]), "steps": int(steps["time"].size),
            "loadavg_1min_before": load, "loadavg_1min_after": os.getloadavg()[0], "physics": physics,
            "driver_analysis": {"dp_bed_over_weight": driver["dp_bed_over_weight"],
                                "dp_bed_over_weight_std": driver["dp_bed"]["std"] / fb.weight_per_area(),
                                "bed_height_mean": h["mean"], "max_cell_theta": driver["max_cell_theta"]["whole_run"],
                                "definition": "cases/fluidized-bed's own: plenum-layer probes to the top layer"}}


# -------------------------------------------------------------------------------------------- results


def spread(values: list[float]) -> dict[str, float]:
    """Mean, smallest and largest of the repeats."""
    return {"mean": float(np.mean(values)), "min": float(np.min(values)), "max": float(np.max(values)),
            "n": len(values)}


def _codes(runs: list[dict[str, Any]]) -> list[str]:
    """The codes (MPPICFoam and our set-ups) of a list of runs, in the order they ran."""
    return list(dict.fromkeys(r["code"] for r in runs))


def codes_of(results: dict[str, Any]) -> list[str]:
    """The codes of a results file, in the order they ran."""
    return _codes(results["runs"])


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per code over its repeats: wall and CPU s/s, CPU shares, the bed's ΔP/W mean and std, bed height; each
    of our set-ups' wall and CPU time over MPPICFoam's (``ratios``; ``ours`` also as the two keys of old)."""
    out: dict[str, Any] = {}
    codes = _codes(runs)
    for code in codes:
        rs = [r for r in runs if r["code"] == code]
        out[code] = {
            "wall_s_per_sim_s": spread([r["wall_s_per_sim_s"] for r in rs]),
            "solver_cpu_s_per_sim_s": spread([r["solver_cpu_s_per_sim_s"] for r in rs]),
            "run_cpu_share": spread([r["run_cpu_share"] for r in rs]),
            "run_cpu_s_per_sim_s": spread([r["run_cpu_s_per_sim_s"] for r in rs]),
            "dp_lag1_autocorrelation": spread([r["physics"]["dp_lag1_autocorrelation"] for r in rs]),
            "dp_over_weight_mean": spread([r["physics"]["dp_over_weight"]["mean"] for r in rs]),
            "dp_over_weight_std": spread([r["physics"]["dp_over_weight"]["std"] for r in rs]),
            "bed_height_mean": spread([r["physics"]["bed_height"]["mean"] for r in rs]),
        }
    base = out["MPPICFoam"]
    out["ratios"] = {code: {"wall": out[code]["wall_s_per_sim_s"]["mean"] / base["wall_s_per_sim_s"]["mean"],
                            "cpu": out[code]["run_cpu_s_per_sim_s"]["mean"] / base["run_cpu_s_per_sim_s"]["mean"]}
                     for code in codes if code != "MPPICFoam"}
    if "ours" in out["ratios"]:
        out["wall_ratio_ours_over_mppicfoam"] = out["ratios"]["ours"]["wall"]
        out["cpu_ratio_ours_over_mppicfoam"] = out["ratios"]["ours"]["cpu"]
    return out



def plot(results: dict[str, Any], path: Path) -> None:
    """ΔP/W and bed height against time for every run, bars of wall (and solver CPU) s per simulated s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = COLOURS
    codes = codes_of(results)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3), gridspec_kw={"width_ratios": (2.2, 1.6, 1)})
    t0 = results["span"][0]
    for r in results["runs"]:
        s, ph = r["physics"]["series"], r["physics"]
        label = (f"{r['code']} #{r['repeat']}: {ph['dp_over_weight']['mean']:.3f} ± "
                 f"{ph['dp_over_weight']['std']:.3f}")
        t, dp = np.array(s["t"]), np.array(s["dp_over_weight"])
        axes[0].plot(t, dp, lw=0.3, color=colours[r["code"]], alpha=0.35)
        n = max(1, int(round(SMOOTHING / np.median(np.diff(t))))) if len(t) > 1 else 1
        if len(t) > n:   # running mean over SMOOTHING seconds
            axes[0].plot(t[n - 1:], np.convolve(dp, np.ones(n) / n, mode="valid"), lw=1.2, color=colours[r["code"]],
                         label=label, alpha=1.0 if r["repeat"] == 0 else 0.6)
        axes[1].plot(s["t_alpha"], np.array(s["bed_height"]) * 100, lw=0.9, color=colours[r["code"]],
                     label=f"{r['code']} #{r['repeat']}: {ph['bed_height']['mean'] * 100:.1f} cm",
                     alpha=1.0 if r["repeat"] == 0 else 0.5)
    for ax in axes[:2]:
        ax.axvline(t0, color="grey", ls="--", lw=0.8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].axhline(1.0, color="k", ls=":", lw=0.8)
    axes[0].set(xlabel="t [s]", ylabel="bed pressure drop / buoyant weight per area", ylim=(0, 2),
                title=f"distributor to top layer: samples (faint), running mean over {SMOOTHING * 1000:.0f} ms;\n"
                      "legend: mean ± std of the samples after the dashed line")
    axes[1].set(xlabel="t [s]", ylabel=f"bed height above the distributor [cm]",
                title=f"bed surface (layer solid fraction {THETA_SURFACE})")
    summary = results["summary"]
    x = np.arange(len(codes))
    wall = [summary[c]["wall_s_per_sim_s"] for c in codes]
    cpu = [summary[c]["run_cpu_s_per_sim_s"]["mean"] for c in codes]
    bars = axes[2].bar(x - 0.2, [w["mean"] for w in wall], 0.4, color=[colours[c] for c in codes],
                       yerr=[[w["mean"] - w["min"] for w in wall], [w["max"] - w["mean"] for w in wall]],
                       label="wall")
    axes[2].bar(x + 0.2, cpu, 0.4, color=[colours[c] for c in codes], alpha=0.4, hatch="//",
                label="CPU of all processes (whole run)")
    for b, w in zip(bars, wall):
        axes[2].annotate(f"{w['mean']:.0f}", (b.get_x() + b.get_width() / 2, w["max"]), xytext=(0, 3),
                         textcoords="offset points", ha="center", va="bottom", fontsize=8)
    for k, c in enumerate(cpu):
        axes[2].annotate(f"{c:.0f}", (x[k] + 0.2, c), xytext=(0, 3), textcoords="offset points", ha="center",
                         va="bottom", fontsize=8)
    axes[2].set_xticks(x, codes)
    axes[2].set_ylim(0, 1.3 * max(max(w["max"] for w in wall), max(cpu)))
    axes[2].set(ylabel="seconds per simulated second",
                title="\n".join(f"{c} / MPPICFoam: wall {r['wall']:.2f}, CPU {r['cpu']:.2f}"
                                 for c, r in summary["ratios"].items()))
    axes[2].legend(fontsize=7)
    axes[2].grid(True, axis="y", alpha=0.3)
    sc = results["scene"]
    fig.suptitle(f"FCC bed start-up, {sc['cells'][0]} x {sc['cells'][1]} x {sc['cells'][2]} cells, "
                 f"{sc['parcels']} parcels, U0 = {sc['u0'] * 100:.1f} cm/s; span {results['span'][0]:g}-"
                 f"{results['span'][1]:g} s; load average before {results['load_average']}, after "
                 f"{results['load_average_after']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(results: dict[str, Any], report: Path = REPORT) -> None:
    """The numbers of ``results`` into the block mppic-side-by-side of ``report``."""
    s = results["summary"]
    codes = codes_of(results)
    ours_codes = [c for c in codes if c != "MPPICFoam"]

    def rng(d: dict[str, float], fmt: str, scale: float = 1.0) -> str:
        """Mean over the repeats, and their range when it shows at this precision."""
        text = format(d["mean"] * scale, fmt)
        lo, hi = format(d["min"] * scale, fmt), format(d["max"] * scale, fmt)
        return text + (f" ({lo} … {hi})" if lo != hi else "")

    def unique(items: list[str]) -> list[str]:
        return list(dict.fromkeys(items))

    def growth(code: str) -> str:
        """Slope of the bed height over the span [cm/s] per run (a least-squares line)."""
        slopes = []
        for r in results["runs"]:
            if r["code"] == code:
                ta, h = np.array(r["physics"]["series"]["t_alpha"]), np.array(r["physics"]["series"]["bed_height"])
                sel = ta > results["span"][0] + 1e-9
                slopes.append(f"{np.polyfit(ta[sel], h[sel], 1)[0] * 100:+.1f}")
        return ", ".join(unique(slopes))

    runs = results["runs"]
    rows = [f"| {results['span'][0]:g}–{results['span'][1]:g} s, {s['MPPICFoam']['wall_s_per_sim_s']['n']} run(s) "
            "each | " + " | ".join(codes) + " |", "|---|" + "---|" * len(codes)]

    def row(label: str, key: str, fmt: str, scale: float = 1.0, bold: bool = False) -> str:
        cells = [rng(s[c][key], fmt, scale) for c in codes]
        return f"| {label} | " + " | ".join(f"**{x}**" if bold else x for x in cells) + " |"

    def late(code: str, key: str, fmt: str, scale: float = 1.0) -> str:
        values = [r["physics"]["late_half"][key] for r in results["runs"] if r["code"] == code]
        if any(x is None for x in values):
            return DASH
        return ", ".join(unique([f"{format(x['mean'] * scale, fmt)} ± {format(x['std'] * scale, fmt)}"
                                 for x in values]))

    half = results["runs"][0]["physics"]["late_half"]["from"]
    rows += [
        row("**wall s per simulated s**", "wall_s_per_sim_s", ".0f", bold=True),
        row("CPU s per simulated s, all processes of the run (whole run)", "run_cpu_s_per_sim_s", ".0f"),
        row("CPU s per simulated s, the CFD process (span)", "solver_cpu_s_per_sim_s", ".0f"),
        row("CPU of all processes / wall (whole run)", "run_cpu_share", ".2f"),
        row("ΔP/W, time mean", "dp_over_weight_mean", ".3f", bold=True),
        row("ΔP/W, std of the samples", "dp_over_weight_std", ".3f"),
        row("ΔP/W, lag-1 autocorrelation of the samples", "dp_lag1_autocorrelation", "+.2f"),
        row("bed height above the distributor [cm], time mean", "bed_height_mean", ".1f", 100),
        f"| ΔP/W from {half:g} s (mean ± std per run) | "
        + " | ".join(late(c, "dp_over_weight", ".3f") for c in codes) + " |",
        f"| bed height from {half:g} s [cm] | " + " | ".join(late(c, "bed_height", ".1f", 100) for c in codes) + " |",
        "| bed height, growth over the span [cm/s] | " + " | ".join(growth(c) for c in codes) + " |",
    ]

    def driver(code: str) -> str:
        ds = [r["driver_analysis"] for r in runs if r["code"] == code]
        return (f"{code}: ΔP/W " + ", ".join(unique([f"{d['dp_bed_over_weight']:.3f} (std "
                                                      f"{d['dp_bed_over_weight_std']:.3f})" for d in ds]))
                + ", bed height " + ", ".join(unique([f"{d['bed_height_mean'] * 100:.1f} cm" for d in ds])))

    lines = rows + [
        "",
        *[f"{NAMES[c][0].upper() + NAMES[c][1:]} / MPPICFoam: **{r['wall']:.2f}×** the wall time per simulated "
          f"second, {r['cpu']:.2f}× the CPU time of all processes per simulated second."
          for c, r in s["ratios"].items()],
        "The case driver's own analysis of our runs (pressure drop from the plenum-layer probes): "
        + "; ".join(driver(c) for c in ours_codes) + ".",
        *([f"The repeats of each code gave the same ΔP/W and bed height to the last digit (both codes are "
           "deterministic for one input); only the timings vary between them."]
          if all(len({json.dumps([r["physics"]["dp_over_weight"], r["physics"]["bed_height"]])
                      for r in runs if r["code"] == c}) == 1 for c in codes) and len(runs) > len(codes) else []),
        "",
        "Runs in order (wall of the whole run, 1-min load average before → after): "
        + "; ".join(f"{r['code']} {r['run_wall_s']:.0f} s ({r['loadavg_1min_before']:.1f} → "
                    f"{r['loadavg_1min_after']:.1f})" for r in runs) + ".",
        f"Simulated {results['sim_time']:g} s per run, MPPICFoam dt {results['settings']['MPPICFoam']['dt']:g} s, "
        f"packingModel {results['settings']['MPPICFoam']['packingModel']}; benchmark wall time "
        f"{results['benchmark_wall_s'] / 60:.0f} min.",
        f"Machine: {results['machine']['cpu']}, {results['machine']['cores']} cores; load average before "
        f"{results['load_average']}, after {results['load_average_after']}; commit {results['commit'][:10]}"
        f"{' (modified tree)' if results.get('dirty') else ''}; `{results['command']}`.",
    ]
    replace_block(report, BLOCK, "\n".join(lines))


def check_arguments(p: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """Refuse, naming it, an option out of range."""
    v = fb.VARIANTS[VARIANT[a.quick]]
    cfd_dt = fb.interval_of(v) * fb.DEM_DT
    if a.quick and a.write_results:
        p.error("--quick with --write-results: the committed results are those of the full benchmark")
    if a.repeats < 1:
        p.error(f"--repeats {a.repeats}: expected at least 1")
    if not 0 <= a.warm_up < a.sim_time:
        p.error(f"--warm-up {a.warm_up:g}: expected 0 <= warm-up < --sim-time ({a.sim_time:g} s)")
    if a.sim_time - a.warm_up < 0.1 - 1e-9:
        p.error(f"--sim-time {a.sim_time:g}: expected at least 0.1 s after --warm-up ({a.warm_up:g} s)")
    for name, value in (("--sim-time", a.sim_time), ("--warm-up", a.warm_up)):
        if abs(value / cfd_dt - round(value / cfd_dt)) > 1e-6:
            p.error(f"{name} {value:g}: expected a multiple of the coupled run's CFD step {cfd_dt:g} s")
    if not (0 < a.mppic_dt <= cfd_dt) or abs(a.sim_time / a.mppic_dt - round(a.sim_time / a.mppic_dt)) > 1e-6:
        p.error(f"--mppic-dt {a.mppic_dt:g}: expected a step of at most {cfd_dt:g} s that divides --sim-time")
    if a.timeout is not None and a.timeout <= 0:
        p.error(f"--timeout {a.timeout:g}: expected a positive number of seconds")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sim-time", type=float, default=None,
                   help=f"simulated seconds per run (default {SIM_TIME[False]:g}, --quick {SIM_TIME[True]:g})")
    p.add_argument("--warm-up", type=float, default=fb.RAMP,
                   help=f"seconds left out of the measures (default {fb.RAMP:g}, the inlet ramp)")
    p.add_argument("--repeats", type=int, default=1, help="runs of each code, alternately (default 1)")
    p.add_argument("--quick", action="store_true", help="the quick variant's mesh (5 x 5 x 16, 4800 parcels) "
                   f"and {SIM_TIME[True]:g} s")
    p.add_argument("--ours", nargs="+", choices=tuple(OURS), default=list(OURS),
                   help="our set-ups to run: ours (the case's divided kernel, lock step), ours-fast (boxOverlap, "
                        "lag 1); default both")
    p.add_argument("--mppic-dt", type=float, default=None,
                   help="MPPICFoam's time step (default: the coupled run's CFD step, 1 ms)")
    p.add_argument("--packing", choices=("implicit", "explicit"), default="implicit",
                   help="MPPICFoam's packingModel (HarrisCrighton stress with the case's coefficients in both)")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-time limit of one MPPICFoam run [s] (default 600 + 2000 per simulated second)")
    p.add_argument("--keep", action="store_true", help="keep the run folders (printed)")
    p.add_argument("--render-only", action="store_true",
                   help="no run: render the committed mppic_side_by_side.json into mppic_side_by_side.md and "
                        "draw mppic_side_by_side.png from it")
    add_output_options(p, "mppic_side_by_side", out="prefix of the JSON and PNG files",
                       renders="the block mppic-side-by-side of validation/benchmarks/mppic_side_by_side.md")
    argv = list(sys.argv[1:] if argv is None else argv)
    a = p.parse_args(argv)
    if a.render_only:
        committed = results_of(argparse.Namespace(write_results=True, out=None), "mppic_side_by_side")
        results = json.loads(committed.file(".json").read_text())
        render(results)
        plot(results, committed.file(".png"))
        print(f"rendered {committed.file('.json').name} into {REPORT.name} and {committed.file('.png').name}")
        return 0
    variant = VARIANT[a.quick]
    v = fb.VARIANTS[variant]
    cfd_dt = fb.interval_of(v) * fb.DEM_DT
    a.sim_time = SIM_TIME[a.quick] if a.sim_time is None else a.sim_time
    a.mppic_dt = cfd_dt if a.mppic_dt is None else a.mppic_dt
    check_arguments(p, a)
    timeout = a.timeout if a.timeout is not None else 600 + 2000 * a.sim_time
    target = results_of(a, "mppic_side_by_side")
    command = target.command("mppic_side_by_side", given_arguments(argv))
    info = provenance(command)
    lay = fb.layout(v["cells"], v["per_cell"])
    t0, t1 = a.warm_up, a.sim_time
    tmp = Path(tempfile.mkdtemp(prefix="mppic-side-by-side-"))
    runs: list[dict[str, Any]] = []
    start = time.perf_counter()
    try:
        codes = ("MPPICFoam", *dict.fromkeys(a.ours))
        for r in range(a.repeats):
            for code in codes:
                folder = tmp / f"{r}-{code}"
                if code == "MPPICFoam":
                    mlay = write_mppic_case(folder, variant, sim_time=a.sim_time, dt=a.mppic_dt, packing=a.packing)
                    m = run_mppic(folder, mlay, t0=t0, t1=t1, timeout=timeout)
                else:
                    ov, olay = write_ours_case(folder, variant, sim_time=a.sim_time, warm_up=a.warm_up, setup=code)
                    m = run_ours(folder, ov, olay, t0=t0, t1=t1, setup=code)
                runs.append({"code": code, "repeat": r, **m})
                ph = m["physics"]
                print(f"[{r}] {code:9s}: {m['wall_s_per_sim_s']:7.1f} wall s per simulated s "
                      f"(solver CPU {m['solver_cpu_s_per_sim_s']:.1f}, all processes' CPU / wall "
                      f"{m['run_cpu_share']:.2f}, run {m['run_wall_s']:.0f} s); dP/W "
                      f"{ph['dp_over_weight']['mean']:.3f} ± {ph['dp_over_weight']['std']:.3f}, bed height "
                      f"{ph['bed_height']['mean'] * 100:.1f} cm; load {m['loadavg_1min_before']:.1f} -> "
                      f"{m['loadavg_1min_after']:.1f}", flush=True)
                if not a.keep:
                    shutil.rmtree(folder, ignore_errors=True)
    except CodeFailed as e:
        print(f"mppic_side_by_side: {e}", file=sys.stderr)
        print(f"mppic_side_by_side: run folders kept in {tmp}", file=sys.stderr)
        return 1
    results: dict[str, Any] = {
        **info, "load_average_after": provenance(command)["load_average"],
        "benchmark_wall_s": time.perf_counter() - start, "quick": a.quick, "variant": variant,
        "sim_time": a.sim_time, "span": [t0, t1], "repeats": a.repeats, "clock_resolution_s": 1.0,
        "scene": {"case": f"cases/fluidized-bed, variant {variant}, start-up without the jet",
                  "cells": list(v["cells"]), "column": [fb.WIDTH, fb.WIDTH, fb.HEIGHT], "parcels": lay["parcels"],
                  "particles_per_parcel": lay["np"], "filled_layers": lay["layers"], "seed": SEED,
                  "particle_diameter": fb.D, "particle_density": fb.RHO_P, "inventory_kg": fb.INVENTORY,
                  "gas_density": fb.RHO_F, "gas_nu": fb.NU, "u0": fb.U_L3, "inlet_ramp_s": fb.RAMP,
                  "drag": "Wen-Yu", "weight_per_area": fb.weight_per_area(), "distributor_z": lay["zdist"]},
        "settings": {
            "MPPICFoam": {"solver": "Debian OpenFOAM v1912 MPPICFoam, 1 rank", "dt": a.mppic_dt,
                          "mesh": f"{v['cells'][0]} x {v['cells'][1]} x {v['cells'][2] - 1} cells above the "
                                  "distributor (the case's cells without its plenum layer)",
                          "packingModel": a.packing, "particleStress": {"type": "HarrisCrighton",
                                                                         **{k: fb.PACKING[k] for k in
                                                                            ("alphaPacked", "pSolid", "beta", "eps")}},
                          **MPPIC_MODELS, "template": "validation/benchmarks/mppic-side-by-side-case"},
            **{code: {"solver": "liggghts-bgk + bgkParcelFoam over ZeroMQ, 1 rank each, "
                            + ("lock step" if OURS[code]["lag"] == 0 else f"lag {OURS[code]['lag']}"),
                      "dem_dt": fb.DEM_DT, "cfd_dt": cfd_dt, "coupling_interval": fb.interval_of(v),
                      "mesh": f"{v['cells'][0]} x {v['cells'][1]} x {v['cells'][2]} cells (plenum layer included)",
                      "packing": {"model": "HarrisCrighton", **fb.PACKING,
                                  "gradient": fb.packing_gradient(CASE)},
                      "void_fraction": ({"model": "divided", "nDivisions": fb.KERNEL_DIVISIONS,
                                         "radius_over_cell": fb.KERNEL_RADIUS} if OURS[code]["kernel"] == "divided"
                                        else {"model": OURS[code]["kernel"], "radius_over_cell": fb.KERNEL_RADIUS}),
                      "collision": {"closepack": fb.CLOSEPACK, "rate": list(fb.RATE)},
                      "case_driver": "bgkcfd.cases.fluidized_bed._write_variant"} for code in codes if code in OURS},
        },
        "measures": {
            "wall_s_per_sim_s": "the CFD log's ClockTime between the steps at the span's ends over the span",
            "solver_cpu_s_per_sim_s": "the CFD log's ExecutionTime (the CFD process only) over the span",
            "run_cpu_share": "CPU seconds of all processes of the run (both codes for ours) over its wall time",
            "dp_over_weight": "rho_f (mean p on the inlet face - mean p of the top cell layer's probes) - rho_f g "
                              "(z_top - z_inlet), over the buoyant weight per area; the inlet face is the "
                              "distributor in MPPICFoam, under the gas-only plenum layer in ours",
            "bed_height": f"first height above the densest layer where the layer solid fraction falls below "
                          f"{THETA_SURFACE}, above the distributor",
        },
        "order": [f"{r['repeat']}-{r['code']}" for r in runs],
        "runs": runs,
    }
    results["summary"] = summarise(runs)
    json_file, png_file = target.file(".json"), target.file(".png")
    json_file.write_text(json.dumps(results, indent=1) + "\n")
    plot(results, png_file)
    if target.committed:
        render(results)
    s = results["summary"]
    for c, r in s["ratios"].items():
        m = s["MPPICFoam"]
        print(f"wall s per simulated s: {c} {s[c]['wall_s_per_sim_s']['mean']:.1f}, MPPICFoam "
              f"{m['wall_s_per_sim_s']['mean']:.1f} ({c} / MPPICFoam {r['wall']:.2f}); dP/W {c} "
              f"{s[c]['dp_over_weight_mean']['mean']:.3f}, MPPICFoam {m['dp_over_weight_mean']['mean']:.3f}")
    print(f"wrote {json_file} and {png_file}" + (f"; run folders in {tmp}" if a.keep else ""))
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
