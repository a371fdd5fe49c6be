"""cases/gas-fluidized-bed: a bed of 1 mm glass beads in air, LIGGGHTS (Hertz contacts) + bgkParcelFoam.

Variants (one coupled run each, in ``output/<name>``; the DEM pours the bed
without gas first, then the coupling starts and the inlet follows a schedule;
results in ``output/results``, or ``results/`` with ``--write-results``):

* ``packed-bed``  increasing U0 below U_mf: pressure drop per length in the bed
  interior against Ergun at the voidage of that slab (criterion 5 %);
* ``sweep``       decreasing U0 from ~1.7 U_mf to ~0.4 U_mf: dP(U0); plateau
  against the bed's buoyant weight per area (3 %), U_mf from the intersection of
  the fixed-bed branch with the plateau against Wen & Yu (15 %);
* ``parallel``    one fluidized state (U0 ~ 1.5 U_mf), serial and 2 OpenFOAM x
  2 LIGGGHTS ranks: time-mean dP of the two runs against their noise.

Pressure: bgkParcelFoam's p is kinematic (p_static/rho_f) and contains the
gas hydrostatics, so the bed's pressure drop between two heights is
rho_f (p_lo - p_hi) - rho_f g (z_hi - z_lo), from cross-section means of p
(probes at every cell centre, every CFD step).
"""

from __future__ import annotations

import json
import math
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._coupled import run_coupled
from .._liggghts import read_dump, read_thermo
from .._machine import provenance
from ._common import (TEMPLATE_IGNORE, CaseInfo, CaseOptionError, RunOptions, load_scene, previous_results,
                      require_run, results_dir)

# the scene and its variants: cases/gas-fluidized-bed/scene.toml
SCENE = load_scene("gas-fluidized-bed")
G = SCENE["gas"]["gravity"]
RHO_F, NU = SCENE["gas"]["density"], SCENE["gas"]["nu"]
MU = RHO_F * NU

# particles and column (shared by all variants)
D, RHO_P = SCENE["bed"]["particle_diameter"], SCENE["bed"]["particle_density"]
N_PARTICLES = SCENE["bed"]["particles"]
WIDTH, HEIGHT = SCENE["bed"]["width"], SCENE["bed"]["height"]  # periodic in x and y
CELLS = SCENE["bed"]["cells"]
Z_DIST = SCENE["bed"]["distributor"]  # distributor plate: one empty cell layer (plenum) below the bed
DEM = dict(SCENE["dem"])
DEM_DT, CFD_DT, INTERVAL = SCENE["time"]["dem_dt"], SCENE["time"]["cfd_dt"], SCENE["time"]["interval"]
POUR_STEPS = SCENE["time"]["pour_steps"]  # without gas: the bed comes to rest
RAMP = SCENE["time"]["ramp"]          # s between two inlet levels


def wen_yu_umf() -> float:
    """U_mf of Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7."""
    ar = RHO_F * (RHO_P - RHO_F) * G * D**3 / MU**2
    return (math.sqrt(33.7**2 + 0.0408 * ar) - 33.7) * MU / (RHO_F * D)


def ergun_gradient(eps: Any, u0: float) -> Any:
    """Ergun's -dp/dz [Pa/m] at voidage eps and superficial velocity u0."""
    return (150.0 * MU * u0 * (1 - eps) ** 2 / (eps**3 * D**2)
            + 1.75 * RHO_F * u0 * abs(u0) * (1 - eps) / (eps**3 * D))


def ergun_umf(eps: float) -> float:
    """U0 at which Ergun's gradient equals the buoyant weight (1 - eps)(rho_p - rho_f) g."""
    a = 1.75 * RHO_F * (1 - eps) / (eps**3 * D)
    b = 150.0 * MU * (1 - eps) ** 2 / (eps**3 * D**2)
    w = (1 - eps) * (RHO_P - RHO_F) * G
    return (-b + math.sqrt(b * b + 4 * a * w)) / (2 * a)


def weight_per_area() -> float:
    """Buoyant weight of the particles per cross-section [Pa]."""
    return N_PARTICLES * RHO_P * math.pi / 6 * D**3 * G * (1 - RHO_F / RHO_P) / WIDTH**2


def _variants(quick: bool) -> dict[str, dict[str, Any]]:
    """Inlet schedules (scene.toml): levels (U0 [m/s], hold [s], averaging window at the end of the hold [s])
    and the (DEM, CFD) rank pairs to run each with."""
    return {name: dict(levels=list(v["levels"]), ranks=list(v["ranks"]))
            for name, v in SCENE["quick" if quick else "variants"].items()}


def _schedule(levels: list[tuple[float, float, float]]) -> tuple[list[tuple[float, float]], list[tuple[float, ...]]]:
    """Inlet table (time, U0) with linear ramps, and per level (U0, t_start, t_end, averaging window)."""
    table: list[tuple[float, float]] = []
    spans = []
    t = 0.0
    for k, (u, hold, average) in enumerate(levels):
        start = t + (RAMP if k else 0.0)
        table += [(start, u), (t + hold, u)]
        spans.append((u, start, t + hold, average))
        t += hold
    return table, spans


def _positions(seed: int) -> np.ndarray:
    """Random non-overlapping centres (gap 5 % of d) above the distributor, periodic in x and y."""
    rng = np.random.default_rng(seed)
    z0, z1 = Z_DIST + 0.5 * D, HEIGHT - 0.5 * D
    pts = np.empty((N_PARTICLES, 3))
    n = 0
    while n < N_PARTICLES:
        c = np.array([rng.random() * WIDTH, rng.random() * WIDTH, z0 + rng.random() * (z1 - z0)])
        dd = pts[:n] - c
        dd[:, :2] -= WIDTH * np.round(dd[:, :2] / WIDTH)
        if n and (dd * dd).sum(1).min() < (1.05 * D) ** 2:
            continue
        pts[n] = c
        n += 1
    return pts


def _cell_centres() -> np.ndarray:
    nx, ny, nz = CELLS
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    return np.array([((i + 0.5) * dx, (j + 0.5) * dy, (k + 0.5) * dz)
                     for k in range(nz) for j in range(ny) for i in range(nx)])


def _write_variant(case_dir: Path, run_dir: Path, v: dict[str, Any], seed: int) -> list[tuple[float, ...]]:
    if run_dir.exists():
        shutil.rmtree(run_dir)
    shutil.copytree(case_dir, run_dir, ignore=TEMPLATE_IGNORE)
    cfd = run_dir / "cfd"
    w, h, (nx, ny, nz) = WIDTH, HEIGHT, CELLS
    (cfd / "system" / "blockMeshDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }\n"
        f"vertices ((0 0 0) ({w} 0 0) ({w} {w} 0) (0 {w} 0) (0 0 {h}) ({w} 0 {h}) ({w} {w} {h}) (0 {w} {h}));\n"
        f"blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));\n"
        "boundary (\n  inlet { type patch; faces ((0 3 2 1)); }\n  outlet { type patch; faces ((4 5 6 7)); }\n"
        "  left  { type cyclic; neighbourPatch right; faces ((0 4 7 3)); }\n"
        "  right { type cyclic; neighbourPatch left;  faces ((1 2 6 5)); }\n"
        "  front { type cyclic; neighbourPatch back;  faces ((0 1 5 4)); }\n"
        "  back  { type cyclic; neighbourPatch front; faces ((3 7 6 2)); }\n);\n")
    table, spans = _schedule(v["levels"])
    end = round(spans[-1][2], 9)
    probes = "\n".join(f"            ({x!r} {y!r} {z!r})" for x, y, z in _cell_centres().tolist())
    (cfd / "system" / "controlDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"
        "application bgkParcelFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {end};\ndeltaT {CFD_DT};\nwriteControl runTime;\nwriteInterval {end};\n"
        "purgeWrite 0;\nwriteFormat ascii;\nwritePrecision 10;\nwriteCompression off;\ntimeFormat general;\n"
        "timePrecision 6;\nrunTimeModifiable false;\nadjustTimeStep no;\n"
        "functions\n{\n    probes\n    {\n        type probes;\n        libs (\"libsampling.so\");\n"
        "        writeControl timeStep;\n        writeInterval 1;\n        fields (p alpha.air);\n"
        f"        probeLocations\n        (\n{probes}\n        );\n    }}\n}}\n")
    u_file = cfd / "0" / "U"
    u_file.write_text(u_file.read_text().replace(
        "INLET_TABLE", "\n".join(f"            ({t!r} (0 0 {u!r}))" for t, u in table)))
    toml = (run_dir / "coupled.toml").read_text()
    variables = dict(d=D, skin=0.2 * D, rho=RHO_P, width=w, height=h, zdist=Z_DIST, ztop=h, pour=POUR_STEPS, **DEM)
    toml = toml.replace("[dem]\n", "[dem]\nvariables = { %s }\n" % ", ".join(f"{k} = {val!r}" for k, val in variables.items()))
    toml = re.sub(r"timestep = .*", f"timestep = {DEM_DT!r}", toml)
    toml = re.sub(r"interval = .*", f"interval = {INTERVAL}", toml)
    (run_dir / "coupled.toml").write_text(toml)
    (run_dir / "dem" / "particles.in").write_text(
        "".join(f"create_atoms 1 single {x!r} {y!r} {z!r} units box\n" for x, y, z in _positions(seed).tolist()))
    return spans


def read_probes(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(time, values[time, probe]) of a scalar probes file."""
    rows = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    data = np.array(rows, dtype=float)
    return data[:, 0], data[:, 1:]


def _layers(values: np.ndarray) -> np.ndarray:
    """Cross-section means per cell layer: [time, layer]."""
    nx, ny, nz = CELLS
    return values.reshape(len(values), nz, nx * ny).mean(axis=2)


def _stats(series: np.ndarray, batches: int = 6) -> dict[str, float]:
    """Mean, std of the time series, and the standard error of the mean from batch means."""
    means = np.array([b.mean() for b in np.array_split(series, batches)])
    return {"mean": float(series.mean()), "std": float(series.std(ddof=1)),
            "sem": float(means.std(ddof=1) / math.sqrt(batches)), "samples": int(len(series))}


def analyse(run_dir: Path, spans: list[tuple[float, ...]]) -> dict[str, Any]:
    """Per inlet level: bed and slab pressure drops, voidage profile, distributor force, time series of dP_bed."""
    post = run_dir / "cfd" / "postProcessing" / "probes" / "0"
    t, p = read_probes(post / "p")
    t2, a = read_probes(post / "alpha.air")
    if len(t) != len(t2) or not np.allclose(t, t2):
        raise RuntimeError(f"{post}: p and alpha.air probes have different times")
    p_l, a_l = _layers(p), _layers(a)
    dz = HEIGHT / CELLS[2]
    z = (np.arange(CELLS[2]) + 0.5) * dz
    dp_bed = RHO_F * (p_l[:, 0] - p_l[:, -1]) - RHO_F * G * (z[-1] - z[0])
    # distributor force on the bed from the DEM thermo (gas time = DEM time - pour)
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    t_dem, f_dist = th["Time"] - POUR_STEPS * DEM_DT, th["fdist"]
    levels = []
    for u0, start, stop, average in spans:
        sel = (t > stop - average + 1e-9) & (t <= stop + 1e-9)
        sel_dem = (t_dem > stop - average + 1e-9) & (t_dem <= stop + 1e-9)
        alpha = a_l[sel].mean(axis=0)
        bed = np.nonzero(alpha < 0.9)[0]
        f_plate = float(f_dist[sel_dem].mean()) / WIDTH**2
        f_lid = float(th["flid"][sel_dem].mean()) / WIDTH**2   # <= 0: pushes the bed down
        entry: dict[str, Any] = {"u0": u0, "t_start": start, "t_end": stop, "average_from": stop - average,
                                 "dp_bed": _stats(dp_bed[sel]), "alpha_layers": alpha.tolist(),
                                 "distributor_force_per_area": f_plate, "lid_force_per_area": f_lid,
                                 "balance_error": (float(dp_bed[sel].mean()) + f_plate + f_lid) / weight_per_area() - 1,
                                 "bed_layers": [int(bed.min()), int(bed.max())] if len(bed) else None}
        if len(bed) >= 4:
            lo, hi = int(bed.min()) + 1, int(bed.max()) - 1
            weights = np.ones(hi - lo + 1)
            weights[[0, -1]] = 0.5
            eps = float((alpha[lo:hi + 1] * weights).sum() / weights.sum())
            length = z[hi] - z[lo]
            dp_slab = RHO_F * (p_l[sel, lo] - p_l[sel, hi]) - RHO_F * G * length
            entry["slab"] = {"layers": [lo, hi], "z": [float(z[lo]), float(z[hi])], "voidage": eps,
                             "dp_per_length": float(dp_slab.mean() / length),
                             "dp_per_length_std": float(dp_slab.std(ddof=1) / length),
                             # Ergun applied layer by layer (the bed is not uniform), trapezoid
                             # rule between the layer centres as the measured drop
                             "ergun_per_length": float((ergun_gradient(alpha[lo:hi + 1], u0) * weights).sum()
                                                       / weights.sum()),
                             "ergun_per_length_at_mean_voidage": ergun_gradient(eps, u0)}
            entry["slab"]["ergun_error"] = entry["slab"]["dp_per_length"] / entry["slab"]["ergun_per_length"] - 1
        levels.append(entry)
    return {"time": t.tolist(), "dp_bed": dp_bed.tolist(), "levels": levels}


def fit_umf(u: np.ndarray, dp: np.ndarray) -> dict[str, Any]:
    """Intersection of a fixed-bed branch dP = a U + b U^2 with the plateau (mean of the rest).

    The split between the two branches is the one with the least squared residual
    (at least two levels on each side); no correlation enters the fit.
    """
    order = np.argsort(u)
    u, dp = u[order], dp[order]
    best = None
    for k in range(2, len(u) - 1):
        m = np.column_stack([u[:k], u[:k] ** 2])
        coef, *_ = np.linalg.lstsq(m, dp[:k], rcond=None)
        plateau = dp[k:].mean()
        ssr = float(((m @ coef - dp[:k]) ** 2).sum() + ((dp[k:] - plateau) ** 2).sum())
        if best is None or ssr < best[0]:
            best = (ssr, k, coef, plateau)
    assert best is not None, "need at least 4 levels"
    _, k, (a, b), plateau = best
    umf = (-a + math.sqrt(a * a + 4 * b * plateau)) / (2 * b) if b > 0 else plateau / a
    return {"umf": float(umf), "packed_levels": int(k), "a": float(a), "b": float(b), "plateau": float(plateau)}


CASE = CaseInfo(
    name="gas-fluidized-bed",
    summary="1 mm beads with Hertz contacts in air: Ergun, U_mf vs Wen & Yu, serial vs parallel (coupled)",
    variants=("packed-bed", "sweep", "parallel"), default=("packed-bed", "sweep", "parallel"), one_variant=False,
    required=("coupled.toml", "dem/in.dem", "cfd/0/U", "cfd/constant/couplingProperties", "cfd/system/fvSchemes"),
    no_restart="its DEM pours the bed alone before the coupling starts, so the DEM clock is not the CFD's and "
               "no checkpoint pairs the two (README, Checkpoints and restart): run it again")


def _rank_pairs(name: str, v: dict[str, Any], dem_ranks: int | None, cfd_ranks: int | None) -> list[tuple[int, int]]:
    """(DEM, CFD) ranks of the runs of a variant: the given ranks (default 1); the parallel variant compares
    the serial run with the given ranks (default 2 x 2)."""
    if name != "parallel":
        return [(dem_ranks or 1, cfd_ranks or 1)] if (dem_ranks or cfd_ranks) else list(v["ranks"])
    pair = (dem_ranks or 2, cfd_ranks or 2)
    if pair == (1, 1):
        raise CaseOptionError("cases/gas-fluidized-bed: --dem-ranks 1 --cfd-ranks 1: the parallel variant compares "
                              "the serial run with more ranks")
    return [(1, 1), pair]


def run(case_dir: Path, *, quick: bool = False, variants: list[str] | None = None, quiet: bool = False,
        dem_ranks: int | None = None, cfd_ranks: int | None = None, analyse_only: bool = False,
        write_results: bool = False, command: str | None = None) -> dict[str, Any]:
    """Run the variants; write ``results.json`` and ``gas-fluidized-bed.png``.

    Parameters
    ----------
    case_dir
        The case folder (templates; the runs go to ``output/<variant>[-<cfd>x<dem>]``).
    quick
        The CI schedules (shorter holds, fewer levels).
    variants
        ``packed-bed``, ``sweep``, ``parallel`` (default: all).
    quiet
        No progress lines.
    dem_ranks, cfd_ranks
        MPI ranks of each code in every run (default 1; the parallel variant's second run 2 x 2).
    analyse_only
        Analyse the runs in ``output/`` again (with the ``quick`` of the run); wall times from the earlier
        results.
    write_results
        Write into ``results/`` (the committed results) instead of ``output/results/``.
    command
        The command recorded in the JSON.
    """
    out, res_dir = case_dir / "output", results_dir(case_dir, write_results)
    plans = {name: (v, _rank_pairs(name, v, dem_ranks, cfd_ranks)) for name, v in _variants(quick).items()
             if not variants or name in variants}
    old: dict[str, Any] = {}
    if analyse_only:
        for name, (v, pairs) in plans.items():
            for d, c in pairs:
                require_run(out / (name if (d, c) == (1, 1) else f"{name}-{c}x{d}"), "--analyse-only")
        previous = previous_results(case_dir, "results.json")
        old = json.loads(previous.read_text()) if previous is not None else {}
    out.mkdir(exist_ok=True)
    res_dir.mkdir(parents=True, exist_ok=True)
    umf_wy, weight = wen_yu_umf(), weight_per_area()
    results: dict[str, Any] = {
        "case": "gas-fluidized-bed", "quick": quick,
        **provenance(command or "bgkcfd run-case cases/gas-fluidized-bed" + (" --quick" if quick else "")),
        "particles": {"n": N_PARTICLES, "d": D, "rho": RHO_P, "parcel_count": 1, **DEM},
        "gas": {"rho": RHO_F, "nu": NU, "mu": MU}, "column": {"width": WIDTH, "height": HEIGHT, "cells": list(CELLS),
                                                              "distributor_z": Z_DIST, "periodic": "x y"},
        "dem_dt": DEM_DT, "cfd_dt": CFD_DT, "coupling_interval": INTERVAL, "drag": "Gidaspow",
        "void_fraction_model": "centre", "wen_yu_umf": umf_wy, "weight_per_area": weight,
        "archimedes": RHO_F * (RHO_P - RHO_F) * G * D**3 / MU**2, "variants": {}}
    for name, (v, pairs) in plans.items():
        runs = []
        for i, (d, c) in enumerate(pairs):
            run_dir = out / (name if (d, c) == (1, 1) else f"{name}-{c}x{d}")
            if analyse_only:
                spans = _schedule(v["levels"])[1]
                old_runs = old.get("variants", {}).get(name, {}).get("runs", [])
                wall = old_runs[i]["wall_time"] if i < len(old_runs) else float("nan")
            else:
                spans = _write_variant(case_dir, run_dir, v, seed=15485863)
                start = time.monotonic()
                run_coupled(run_dir, dem_ranks=d, cfd_ranks=c, progress=None if quiet else sys.stderr)
                wall = time.monotonic() - start
            res = analyse(run_dir, spans)
            _, snap = read_dump(run_dir / "dem" / "final.txt")[-1]
            if len(snap["id"]) != N_PARTICLES:
                raise RuntimeError(f"{name}: {len(snap['id'])} of {N_PARTICLES} particles left in the DEM box")
            th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
            res.update(dem_ranks=d, cfd_ranks=c, wall_time=wall,
                       outside_mesh_max=int(np.max(th["cfd[10]"])), outside_mesh_mean=float(np.mean(th["cfd[10]"])))
            runs.append(res)
        entry: dict[str, Any] = {"levels_schedule": [list(x) for x in v["levels"]], "runs": runs}
        main = runs[0]
        if name == "packed-bed":
            errs = [lv["slab"]["ergun_error"] for lv in main["levels"]]
            entry["ergun_errors"] = errs
            entry["ergun_max_abs_error"] = float(np.max(np.abs(errs)))
            entry["dp_bed_over_weight"] = [lv["dp_bed"]["mean"] / weight for lv in main["levels"]]
        elif name == "sweep":
            u = np.array([lv["u0"] for lv in main["levels"]])
            dp = np.array([lv["dp_bed"]["mean"] for lv in main["levels"]])
            fit = fit_umf(u, dp)
            entry["fit"] = fit
            entry["umf_measured"] = fit["umf"]
            entry["umf_wen_yu_error"] = fit["umf"] / umf_wy - 1
            fluid = [lv for lv in main["levels"] if lv["u0"] >= 1.2 * fit["umf"]]
            entry["fluidized_levels"] = [lv["u0"] for lv in fluid]
            entry["weight_errors"] = [lv["dp_bed"]["mean"] / weight - 1 for lv in fluid]
            entry["weight_max_abs_error"] = float(np.max(np.abs(entry["weight_errors"]))) if fluid else float("nan")
            # statistical noise of each level's mean (batch means), relative to the weight
            entry["weight_error_sems"] = [lv["dp_bed"]["sem"] / weight for lv in fluid]
            # all fluidized levels together, weighted by their averaging windows
            windows = np.array([lv["t_end"] - lv["average_from"] for lv in fluid])
            means = np.array([lv["dp_bed"]["mean"] for lv in fluid])
            entry["weight_error_pooled"] = float((windows * means).sum() / windows.sum() / weight - 1) if fluid else float("nan")
            # the model's own prediction: Ergun's U_mf at the voidage of the defluidized bed interior
            packed = [lv for lv in main["levels"] if lv["u0"] < fit["umf"] and "slab" in lv]
            if packed:
                eps_mf = float(max(packed, key=lambda lv: lv["u0"])["slab"]["voidage"])
                entry["voidage_mf"] = eps_mf
                entry["ergun_umf_at_voidage_mf"] = ergun_umf(eps_mf)
                entry["umf_ergun_error"] = fit["umf"] / ergun_umf(eps_mf) - 1
        elif name == "parallel":
            s, p = (r["levels"][0]["dp_bed"] for r in runs)
            noise = math.sqrt(s["sem"] ** 2 + p["sem"] ** 2)
            entry["dp_serial"], entry["dp_parallel"] = s["mean"], p["mean"]
            entry["difference"] = p["mean"] - s["mean"]
            entry["noise_sem_combined"] = noise
            entry["difference_over_noise"] = abs(entry["difference"]) / noise
            entry["serial_vs_parallel_relative_error"] = entry["difference"] / s["mean"]
            entry["weight_errors"] = [s["mean"] / weight - 1, p["mean"] / weight - 1]
        results["variants"][name] = entry
    (res_dir / "results.json").write_text(json.dumps(results, indent=1))
    plot(results, res_dir / "gas-fluidized-bed.png")
    return results


def run_case(case_dir: Path, opts: RunOptions) -> dict[str, Any]:
    """`run` with the options of ``bgkcfd run-case``."""
    return run(case_dir, quick=opts.quick, variants=list(opts.variants) or None, quiet=opts.quiet,
               dem_ranks=opts.dem_ranks, cfd_ranks=opts.cfd_ranks, analyse_only=opts.analyse_only,
               write_results=opts.write_results, command=opts.command)


def main(argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.gas_fluidized_bed CASE_DIR [options]`` (``--help``)."""
    from ..cli import case_main

    return case_main(CASE.name, argv)


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vs = results["variants"]
    weight, umf_wy = results["weight_per_area"], results["wen_yu_umf"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    if "packed-bed" in vs:
        ax = axes[0]
        lv = vs["packed-bed"]["runs"][0]["levels"]
        u = np.array([x["u0"] for x in lv])
        ax.plot(u, [x["slab"]["dp_per_length"] / 1e3 for x in lv], "o", label="bgkParcelFoam + LIGGGHTS")
        uu = np.linspace(0, u.max() * 1.05, 50)
        eps = np.mean([x["slab"]["voidage"] for x in lv])
        ax.plot(uu, [ergun_gradient(eps, x) / 1e3 for x in uu], "k:", label=f"Ergun, voidage {eps:.3f}")
        ax.set(xlabel="U0 [m/s]", ylabel="-dp/dz in the bed [kPa/m]",
               title=f"packed bed: max |error| {vs['packed-bed']['ergun_max_abs_error'] * 100:.2f} %")
        ax.legend(fontsize=8)
    if "sweep" in vs:
        ax = axes[1]
        sw = vs["sweep"]
        lv = sw["runs"][0]["levels"]
        u = np.array([x["u0"] for x in lv])
        ax.errorbar(u, [x["dp_bed"]["mean"] for x in lv], yerr=[x["dp_bed"]["std"] for x in lv], fmt="o",
                    capsize=3, label="dP bed (mean, +- std)")
        f = sw["fit"]
        uu = np.linspace(0, f["umf"], 50)
        ax.plot(uu, f["a"] * uu + f["b"] * uu**2, "C1-", label="fixed-bed fit")
        ax.axhline(weight, color="k", ls=":", label="buoyant weight / area")
        ax.axvline(f["umf"], color="C1", ls="--", label=f"U_mf measured {f['umf']:.3f} m/s")
        ax.axvline(umf_wy, color="k", ls="-.", label=f"U_mf Wen-Yu {umf_wy:.3f} m/s")
        ax.set(xlabel="U0 [m/s] (decreasing sweep)", ylabel="dP bed [Pa]",
               title=f"sweep: U_mf {sw['umf_wen_yu_error'] * 100:+.1f} % vs Wen-Yu, "
                     f"plateau {sw['weight_max_abs_error'] * 100:.2f} %")
        ax.legend(fontsize=7)
    if "parallel" in vs:
        ax = axes[2]
        pa = vs["parallel"]
        for r in pa["runs"]:
            ax.plot(r["time"], r["dp_bed"], lw=0.7,
                    label=f"{r['cfd_ranks']} OpenFOAM x {r['dem_ranks']} LIGGGHTS: mean "
                          f"{r['levels'][0]['dp_bed']['mean']:.1f} Pa")
        ax.axhline(weight, color="k", ls=":", label="buoyant weight / area")
        ax.axvline(pa["runs"][0]["levels"][0]["average_from"], color="grey", ls="--", lw=0.8)
        ax.set(xlabel="t [s]", ylabel="dP bed [Pa]", ylim=(0, 2 * weight),
               title=f"serial vs 2x2: diff {pa['difference']:.2f} Pa = {pa['difference_over_noise']:.2f} x noise")
        ax.legend(fontsize=7)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
