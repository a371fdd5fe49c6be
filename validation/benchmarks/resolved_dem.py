"""Resolved DEM with liquid transfer against fix bgk/collision on the same scene.

    python validation/benchmarks/resolved_dem.py [--quick] [--write-results | --out PREFIX]

A periodic box of equal 1 mm spheres on a jittered lattice, half of them wet
(LIGGGHTS' `surfaceLiquidContent` = liquid volume / particle volume), random
velocities (an initial granular temperature), nothing else acting. The same
scene runs twice:

* resolved: Hertz contacts with `cohesion washino/capillary/viscous`
  (capillary and viscous bridge forces; liquid moves when a bridge breaks);
* model: parcels with N_p = 1, `pair_style none`, `fix bgk/collision` with
  one liquid species whose film mass is the resolved run's liquid mass.

The fit is done with the whole box as the fix's one cell (`grid 1 1 1`: a
homogeneous scene, no transport between cells). From both runs' dumps the
script computes, with the fix's definitions, sigma-hat (Eq. 62; on a grid the
film-mass-weighted mean over cells) and k = fluctuation energy / mass about
the cells' mean velocities (for the model run checked against the fix's own
global values). The fix's constants are fitted per scene: `rate K K R` gives
K_u + K_t = K at any film content; K is fitted to ln k(t) (with R = 4; k
depends on K only), then K_t = K/R to ln sigma-hat(t) with K held (least
squares over the samples, golden-section search on log K). The fitted
constants are then run on an n^3 grid and compared with the resolved run
measured on the same grid. Speed-up = loop time of the resolved run / loop
time of the model run over the same physical time and the same particles
(output time excluded), with the model at 10 resolved time steps per step
and at the same time step. Writes
resolved_dem.json, resolved_dem_curves.png and resolved_dem_constants.png
into output/ next to this script (ignored by git), the committed ones next to
it with --write-results, or at the --out prefix. --write-results also renders
the numbers of resolved_dem.md (its resolved-* blocks) and of
validation/speed-accuracy.md (its speed-resolved* blocks and the summary table)
from the JSON (`render`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import ParcelScene, cell_measures, dump_commands, provenance, read_dump, read_thermo, run_liggghts
from bgkcfd._report import _e, _pc_span, _sig, _table, results_line, write_blocks
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, results_of
from bgkcfd.benchmarks._speed_accuracy import SPEED_ACCURACY, from_note, render_summary

DIAMETER = 1e-3  # particle diameter [m]
RHO_S = 2500.0  # solid density [kg/m3]
RHO_L = 1000.0  # liquid density [kg/m3]
WET_CONTENT = 0.02  # surfaceLiquidContent of the wet half (liquid volume / particle volume)
VOLUME = math.pi / 6.0 * DIAMETER**3  # particle volume [m3]

# resolved contacts: Hertz, Coulomb friction, washino bridges (water-like liquid)
MATERIAL = {
    "youngsModulus": "peratomtype 5e6",
    "poissonsRatio": "peratomtype 0.45",
    "coefficientFriction": "peratomtypepair 1 0.3",
    "characteristicVelocity": "scalar 1.0",
    "minSeparationDistanceRatio": "scalar 0.01",
    "maxSeparationDistanceRatio": "scalar 1.2",
    "surfaceLiquidContentInitial": "scalar 0",
    "surfaceTension": "scalar 0.072",
    "fluidViscosity": "scalar 0.001",
    "contactAngle": "peratomtype 20",
}
SEED = 15485863  # numpy generator of the scene (positions, velocities, wet set)

MODES: dict[str, dict[str, Any]] = {
    # side: lattice sites per direction (side^3 particles); t_end [s]; cells: grid per side of
    # the grid comparison (the fit uses one cell); iters: golden-section steps per constant
    "default": {"side": 16, "t_end": 0.06, "fractions": (0.2, 0.4), "restitutions": (0.9, 0.5),
                "cells": 4, "iters": 14},
    "quick": {"side": 10, "t_end": 0.03, "fractions": (0.2, 0.4), "restitutions": (0.9,),
              "cells": 3, "iters": 9},
}
DT_DEM = 5e-6  # resolved time step [s]: about 1/25 of a Hertz contact at 1 m/s
SAMPLE_EVERY = 50  # resolved steps between samples (dumps)
BGK_DT_FACTOR = 10  # model time step = this x DT_DEM
TIMING_REPEATS = 3  # model timing runs per scene (median)
DEFAULT_RATE = (0.01, 0.1, 4.0)  # the paper's `rate K_S K_L R`, run against the fit
REPORT = Path(__file__).resolve().parent / "resolved_dem.md"


@dataclass(frozen=True)
class Curves:
    """sigma-hat(t) and k(t) of one run, with its cost and conservation."""

    time: np.ndarray
    sigma: np.ndarray
    k: np.ndarray
    loop_seconds: float
    liquid_drift: float


# ---------------------------------------------------------------- the scene


def make_scene(rng: np.random.Generator, *, side: int, solid_fraction: float) -> ParcelScene:
    """Jittered simple-cubic lattice of side^3 particles filling a periodic cube.

    Velocities uniform in [-1, 1] m/s per component with zero mean; exactly
    half the particles (random) carry WET_CONTENT of liquid. N_p = 1.
    """
    spacing = DIAMETER * (math.pi / (6.0 * solid_fraction)) ** (1.0 / 3.0)
    gap = spacing - DIAMETER
    if gap <= 0:
        raise ValueError(f"solid fraction {solid_fraction}: over the simple-cubic limit {math.pi / 6:.3f}")
    grid = (np.arange(side) + 0.5) * spacing
    pos = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    pos += rng.uniform(-0.4 * gap / 2, 0.4 * gap / 2, pos.shape)
    n = len(pos)
    vel = rng.uniform(-1.0, 1.0, (n, 3))
    vel -= vel.mean(axis=0)
    wet = np.zeros(n, bool)
    wet[rng.permutation(n)[: n // 2]] = True
    film = np.where(wet, RHO_L * VOLUME * WET_CONTENT, 0.0)[:, None]
    box = side * spacing
    return ParcelScene(box_lo=(0.0, 0.0, 0.0), box_hi=(box, box, box), positions=pos, velocities=vel,
                       parcel_count=np.ones(n), solid_mass=np.full(n, RHO_S * VOLUME), film_mass=film)


def dem_deck(scene: ParcelScene, workdir: Path, *, restitution: float, steps: int) -> str:
    """Resolved run: the scene's atoms, Hertz + washino contacts, liquid from filmMass."""
    text = scene.commands(workdir)
    text += f"set group all diameter {DIAMETER} density {RHO_S}\n"
    text += f"neighbor {0.2 * DIAMETER} bin\n"
    props = dict(MATERIAL, coefficientRestitution=f"peratomtypepair 1 {restitution}")
    text += "".join(f"fix m_{name} all property/global {name} {value}\n" for name, value in props.items())
    text += "pair_style gran model hertz tangential history cohesion washino/capillary/viscous\n"
    text += "pair_coeff * *\n"
    text += "fix integr all nve/sphere\n"
    text += f"timestep {DT_DEM}\nrun 0\n"  # the pair creates surfaceLiquidContent at init
    text += f"variable slc atom f_mf/{RHO_L * VOLUME!r}\n"
    text += "set group all property/atom surfaceLiquidContent v_slc\n"
    # `set` changes owned atoms only; the periodic images get the new contents in the next
    # time step. Without this at-rest step, the first step's pairs across the boundary see a
    # stale (dry) image, only one side of such a bridge takes its liquid, and 1e-4 of the
    # liquid is lost at solid fraction 0.4. Then the scene's velocities (atomfile variables).
    text += "set group all vx 0 vy 0 vz 0\nrun 1\nset group all vx v_a_vx vy v_a_vy vz v_a_vz\n"
    text += "reset_timestep 0\n"
    text += dump_commands("d", SAMPLE_EVERY, "dump.txt", ["id", "x", "y", "z", "vx", "vy", "vz", "mass",
                                                         "f_surfaceLiquidContent"])
    text += "compute liq all reduce sum f_surfaceLiquidContent\n"
    text += "thermo_style custom step time c_liq cpu\nthermo_modify format float %.17g\n"
    text += f"thermo {steps // 10}\nrun {steps}\n"
    return text


def bgk_deck(scene: ParcelScene, workdir: Path, *, cells: int, rate: str, dt: float, steps: int,
             thermo_every: int, dump_every: int = 0) -> str:
    """Model run: parcels without contacts and fix bgk/collision with one liquid."""
    text = scene.commands(workdir)
    text += (f"fix bgk all bgk/collision grid {cells} {cells} {cells} solid_density {RHO_S} "
             f"species 1 liquid {RHO_L} rate {rate}\n")
    text += "fix integr all nve/sphere\n"
    text += f"timestep {dt!r}\n"
    if dump_every:
        text += dump_commands("d", dump_every, "dump.txt", ["id", "x", "y", "z", "vx", "vy", "vz", "mass",
                                                           "f_pc", "f_ms", "f_mf"])
    text += "variable k equal f_bgk[6]/f_bgk[9]\n"
    text += "thermo_style custom step time v_k f_bgk[7] f_bgk[1] cpu\nthermo_modify format float %.17g\n"
    text += f"thermo {thermo_every}\nrun {steps}\n"
    return text


# ------------------------------------------------------------ the measures


def cell_ids(x: np.ndarray, box: float, cells: int) -> np.ndarray:
    """Grid cell i + n(j + n k) of each position, periodic, as the fix assigns them."""
    ijk = np.floor(np.mod(x, box) / (box / cells)).astype(int) % cells
    return ijk[:, 0] + cells * (ijk[:, 1] + cells * ijk[:, 2])


def sigma_and_k(x: np.ndarray, v: np.ndarray, count: np.ndarray, solid: np.ndarray, film: np.ndarray,
                mass: np.ndarray, *, box: float, cells: int) -> tuple[float, float]:
    """Film-weighted mean of the cells' sigma-hat (Eq. 62) and k about the cells' u_eq.

    Parameters
    ----------
    x, v
        Positions and velocities, shape (N, 3).
    count, solid, film, mass
        N_p, M_s, M_f and M_p per parcel, shape (N,).
    """
    cm = cell_measures(cell_ids(x, box, cells), cells**3, parcel_count=count, mass=mass, velocity=v,
                       solid_mass=solid, film_mass=film)
    return cm.mean_sigma_hat(), cm.k()


def loop_seconds(output: str) -> float:
    """Loop time minus output time of the last run in a LIGGGHTS screen output."""
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on", output)
    outs = re.findall(r"Outpt\s+time \(%\) = ([0-9.eE+-]+)", output)
    return float(loops[-1]) - (float(outs[-1]) if outs else 0.0)


def dem_curves(workdir: Path, output: str, *, box: float, grids: tuple[int, ...]) -> dict[int, Curves]:
    """sigma-hat(t), k(t) of the resolved run from its dump, measured on each grid (cells per side)."""
    t, liquid = [], []
    s: dict[int, list[float]] = {g: [] for g in grids}
    k: dict[int, list[float]] = {g: [] for g in grids}
    for step, d in read_dump(workdir / "dump.txt"):
        x = np.stack([d["x"], d["y"], d["z"]], axis=1)
        v = np.stack([d["vx"], d["vy"], d["vz"]], axis=1)
        film = RHO_L * VOLUME * d["f_surfaceLiquidContent"]
        for g in grids:
            sig, kk = sigma_and_k(x, v, np.ones(len(x)), d["mass"], film, d["mass"], box=box, cells=g)
            s[g].append(sig)
            k[g].append(kk)
        t.append(step * DT_DEM)
        liquid.append(d["f_surfaceLiquidContent"].sum())
    liq = np.array(liquid)
    drift = float(np.abs(liq - liq[0]).max() / liq[0])
    return {g: Curves(np.array(t), np.array(s[g]), np.array(k[g]), loop_seconds(output), drift) for g in grids}


def bgk_dump_curves(workdir: Path, *, box: float, cells: int, dt: float) -> Curves:
    """sigma-hat(t), k(t) of a model run from its dump, computed as for the resolved run."""
    t, s, k, liquid = [], [], [], []
    for step, d in read_dump(workdir / "dump.txt"):
        x = np.stack([d["x"], d["y"], d["z"]], axis=1)
        v = np.stack([d["vx"], d["vy"], d["vz"]], axis=1)
        sig, kk = sigma_and_k(x, v, d["f_pc"], d["f_ms"], d["f_mf"], d["mass"], box=box, cells=cells)
        t.append(step * dt)
        s.append(sig)
        k.append(kk)
        liquid.append((d["f_pc"] * d["f_mf"]).sum())
    liq = np.array(liquid)
    return Curves(np.array(t), np.array(s), np.array(k), float("nan"), float(np.abs(liq - liq[0]).max() / liq[0]))


# ------------------------------------------------------------------ the runs


def run_dem(scene: ParcelScene, *, restitution: float, t_end: float,
            grids: tuple[int, ...]) -> dict[int, Curves]:
    """Resolved run of the scene over t_end, measured on each grid."""
    steps = round(t_end / DT_DEM)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "in.dem").write_text(dem_deck(scene, work, restitution=restitution, steps=steps))
        out = run_liggghts(work / "in.dem", timeout=3600).output
        return dem_curves(work, out, box=scene.box_hi[0], grids=grids)


def run_bgk(scene: ParcelScene, *, cells: int, rate: str, t_end: float, dt: float,
            dump: bool = False) -> tuple[Curves, Curves | None]:
    """Model run over t_end, sampled like the resolved run: curves of the fix's own
    global values (thermo) and, with dump, those computed from its dump."""
    steps = round(t_end / dt)
    every = max(1, round(SAMPLE_EVERY * DT_DEM / dt))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "in.bgk").write_text(bgk_deck(scene, work, cells=cells, rate=rate, dt=dt, steps=steps,
                                              thermo_every=every, dump_every=every if dump else 0))
        run = run_liggghts(work / "in.bgk", timeout=3600)
        th = read_thermo(run.log)[-1]
        film = th["bgk[1]"]
        fix = Curves(th["Time"], th["bgk[7]"], th["k"], loop_seconds(run.output),
                     float(np.abs(film - film[0]).max() / film[0]))
        return fix, (bgk_dump_curves(work, box=scene.box_hi[0], cells=cells, dt=dt) if dump else None)


def rate_args(k_sum: float, k_t: float) -> str:
    """`rate K_S K_L R` giving K_u + K_t = k_sum at any film content, and K_t = k_t."""
    k_sum, k_t = float(k_sum), float(k_t)
    return f"{k_sum!r} {k_sum!r} {k_sum / k_t!r}"


# ------------------------------------------------------------------ the fit


def golden(f: Callable[[float], float], lo: float, hi: float, iters: int) -> float:
    """Minimiser of a unimodal f on [lo, hi] by golden-section search."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return (a + b) / 2.0


def log_misfit(model_t: np.ndarray, model: np.ndarray, ref_t: np.ndarray, ref: np.ndarray) -> float:
    """RMS of ln(model/ref) over the reference samples after t = 0 (model interpolated)."""
    ok = (ref_t > 0) & (ref > 0)
    m = np.interp(ref_t[ok], model_t, model)
    return float(np.sqrt(np.mean(np.log(np.maximum(m, 1e-300) / ref[ok]) ** 2)))


def fit_constants(scene: ParcelScene, dem: Curves, *, cells: int, t_end: float, dt: float,
                  iters: int) -> dict[str, float]:
    """K_u + K_t from k(t), then K_t from sigma-hat(t) (K_u + K_t held), least squares in log."""

    def k_cost(log_k: float) -> float:
        # K_t = K/4 here; k(t) depends on K_u + K_t only
        fix, _ = run_bgk(scene, cells=cells, rate=rate_args(10**log_k, 10**log_k / 4), t_end=t_end, dt=dt)
        return log_misfit(fix.time, fix.k, dem.time, dem.k)

    k_sum = 10 ** golden(k_cost, -3.0, 1.0, iters)

    def s_cost(log_t: float) -> float:
        fix, _ = run_bgk(scene, cells=cells, rate=rate_args(k_sum, 10**log_t), t_end=t_end, dt=dt)
        return log_misfit(fix.time, fix.sigma, dem.time, dem.sigma)

    k_t = 10 ** golden(s_cost, math.log10(k_sum) - 4.0, math.log10(k_sum * (1 - 1e-6)), iters)
    return {"K_u_plus_K_t": k_sum, "K_t": k_t, "K_u": k_sum - k_t, "R": k_sum / k_t,
            "k_misfit": k_cost(math.log10(k_sum)), "sigma_misfit": s_cost(math.log10(k_t))}


# ------------------------------------------------------------------ driver


def curves_json(c: Curves) -> dict[str, Any]:
    return {"time": c.time.tolist(), "sigma_hat": c.sigma.tolist(), "k": c.k.tolist()}


def initial_step_ratio(scene: ParcelScene, k0: float, k_sum: float, dt: float) -> float:
    """h = dt (1/tau_u + 1/tau_t) of Eq. 13 at t = 0 for the whole box (dry-particle volume)."""
    theta = scene.n * VOLUME / scene.box_hi[0] ** 3
    theta_cp = 0.58
    return dt * k_sum * math.sqrt(2 * k0) / (DIAMETER / 2) * theta * theta_cp / (theta_cp - theta)


def run_scene(solid_fraction: float, restitution: float, mode: dict[str, Any]) -> dict[str, Any]:
    """Resolved run, fit on one cell, fitted/default/same-dt/grid model runs of one scene."""
    scene = make_scene(np.random.default_rng(SEED), side=mode["side"], solid_fraction=solid_fraction)
    grid, t_end = mode["cells"], mode["t_end"]
    dt_bgk = BGK_DT_FACTOR * DT_DEM
    start = time.monotonic()
    dems = run_dem(scene, restitution=restitution, t_end=t_end, grids=(1, grid))
    dem, dem_grid = dems[1], dems[grid]
    dem_wall = time.monotonic() - start
    fit = fit_constants(scene, dem, cells=1, t_end=t_end, dt=dt_bgk, iters=mode["iters"])
    rate = rate_args(fit["K_u_plus_K_t"], fit["K_t"])
    fitted, from_dump = run_bgk(scene, cells=1, rate=rate, t_end=t_end, dt=dt_bgk, dump=True)
    assert from_dump is not None
    # timings: the model run (no dump) and the model at the resolved time step, repeated
    # (the machine is shared); the medians go into the speed-ups
    loops = [run_bgk(scene, cells=1, rate=rate, t_end=t_end, dt=dt_bgk)[0].loop_seconds
             for _ in range(TIMING_REPEATS)]
    loops_same_dt = [run_bgk(scene, cells=1, rate=rate, t_end=t_end, dt=DT_DEM)[0].loop_seconds
                     for _ in range(TIMING_REPEATS)]
    bgk_loop, bgk_loop_same_dt = float(np.median(loops)), float(np.median(loops_same_dt))
    default, _ = run_bgk(scene, cells=1, rate=" ".join(f"{x:g}" for x in DEFAULT_RATE), t_end=t_end, dt=dt_bgk)
    on_grid, _ = run_bgk(scene, cells=grid, rate=rate, t_end=t_end, dt=dt_bgk)
    ok = fitted.k > 0
    steps = round(t_end / DT_DEM)
    entry = {
        "solid_fraction": solid_fraction, "restitution": restitution, "particles": scene.n,
        "box": scene.box_hi[0], "t_end": t_end, "dt_dem": DT_DEM, "dt_bgk": dt_bgk,
        "fit": fit, "rate_keyword": rate,
        "initial_dt_over_tau": initial_step_ratio(scene, float(dem.k[0]), fit["K_u_plus_K_t"], dt_bgk),
        "loop_seconds": {"dem": dem.loop_seconds, "bgk": loops, "bgk_same_dt": loops_same_dt},
        "speedup": dem.loop_seconds / bgk_loop,
        "speedup_same_dt": dem.loop_seconds / bgk_loop_same_dt,
        "ns_per_particle_step": {"dem": dem.loop_seconds / (scene.n * steps) * 1e9,
                                 "bgk": bgk_loop_same_dt / (scene.n * steps) * 1e9},
        "load_average": os.getloadavg()[0],
        "dem_wall_seconds": dem_wall,
        "liquid_drift": {"dem": dem.liquid_drift, "bgk": fitted.liquid_drift},
        # the dump-based measure of the model run against the fix's own global values
        "dump_vs_fix_rel": {
            "sigma_hat": float(np.max(np.abs(from_dump.sigma - fitted.sigma) / fitted.sigma)),
            "k": float(np.max(np.abs(from_dump.k[ok] - fitted.k[ok]) / fitted.k[ok])),
        },
        "sigma_final_over_initial": {"dem": float(dem.sigma[-1] / dem.sigma[0]),
                                     "bgk": float(fitted.sigma[-1] / fitted.sigma[0])},
        "k_final_over_initial": {"dem": float(dem.k[-1] / dem.k[0]), "bgk": float(fitted.k[-1] / fitted.k[0])},
        "default_misfit": {"k": log_misfit(default.time, default.k, dem.time, dem.k),
                           "sigma_hat": log_misfit(default.time, default.sigma, dem.time, dem.sigma)},
        "grid": {"cells": grid**3,
                 "misfit": {"k": log_misfit(on_grid.time, on_grid.k, dem_grid.time, dem_grid.k),
                            "sigma_hat": log_misfit(on_grid.time, on_grid.sigma, dem_grid.time, dem_grid.sigma)},
                 "dem": curves_json(dem_grid), "bgk_fitted": curves_json(on_grid)},
        "dem": curves_json(dem), "bgk_fitted": curves_json(from_dump), "bgk_default": curves_json(default),
    }
    print(f"theta {solid_fraction} e {restitution}: K_u+K_t {fit['K_u_plus_K_t']:.4g} K_t {fit['K_t']:.4g} "
          f"misfit k {fit['k_misfit']:.3f} sigma {fit['sigma_misfit']:.3f} "
          f"speed-up {entry['speedup']:.1f} (same dt {entry['speedup_same_dt']:.1f})", flush=True)
    return entry


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1000 particles, 2 scenes (about 1 minute)")
    add_output_options(p, "resolved_dem", out="prefix of the .json and .png files",
                       renders="the resolved-* blocks of validation/benchmarks/resolved_dem.md, the speed-resolved* "
                               "blocks and the summary of validation/speed-accuracy.md")
    a = p.parse_args(argv)
    target = results_of(a, "resolved_dem")
    mode = MODES["quick" if a.quick else "default"]
    start = time.monotonic()
    result: dict[str, Any] = {
        **provenance(target.command("resolved_dem", ["--quick"] if a.quick else [])),
        "ranks": 1, "mode": mode,
        "scene": {"diameter": DIAMETER, "rho_s": RHO_S, "rho_l": RHO_L, "wet_content": WET_CONTENT,
                  "wet_share": 0.5, "velocity": "uniform [-1, 1] m/s per component, zero mean",
                  "material": MATERIAL, "sample_every_dem_steps": SAMPLE_EVERY},
        "scenes": [],
    }
    for theta in mode["fractions"]:
        for e in mode["restitutions"]:
            result["scenes"].append(run_scene(theta, e, mode))
    result["wall_seconds"] = time.monotonic() - start
    json_file = target.file(".json")
    json_file.write_text(json.dumps(result, indent=1))
    plot_curves(result, target.file("_curves.png"))
    plot_constants(result, target.file("_constants.png"))
    print(f"done in {result['wall_seconds']:.0f} s: {json_file}", file=sys.stderr)
    if target.committed:
        render()
    return result


# ------------------------------------------------------------------ the report


def _span(values: list[float], fmt: str = "{:.0f}") -> str:
    """Smallest–largest of ``values`` in ``fmt`` (one value if both print alike)."""
    low, high = fmt.format(min(values)), fmt.format(max(values))
    return low if low == high else f"{low}–{high}"


def _by_fraction(scenes: list[dict[str, Any]]) -> dict[float, list[dict[str, Any]]]:
    """The scenes grouped by solid fraction, in the order they ran."""
    out: dict[float, list[dict[str, Any]]] = {}
    for s in scenes:
        out.setdefault(s["solid_fraction"], []).append(s)
    return out


def _median(values: list[float]) -> float:
    return float(np.median(values))


def block_run(results: dict[str, Any]) -> str:
    """``resolved-run``: where the committed results come from, the wall time and the load during the run."""
    loads = [s["load_average"] for s in results["scenes"]]
    return results_line(results, f"{results['ranks']} rank, {results['wall_seconds']:.0f} s wall for the command",
                        f"1-min load average after each scene's runs {_span(loads, '{:.2f}')}")


def block_fit(results: dict[str, Any]) -> str:
    """``resolved-fit``: the fitted constants per scene, their misfits and those of the paper's defaults."""
    rate = " ".join(f"{x:g}" for x in DEFAULT_RATE)
    rows = [[f"{s['solid_fraction']:g}", f"{s['restitution']:g}", f"{s['fit']['K_u_plus_K_t']:.3f}",
             _sig(s["fit"]["K_t"], 3), f"{s['fit']['K_u']:.3f}", f"{s['fit']['R']:.1f}", f"{s['fit']['k_misfit']:.2f}",
             _sig(s["fit"]["sigma_misfit"]), f"{s['default_misfit']['k']:.2f} / {s['default_misfit']['sigma_hat']:.2f}"]
            for s in results["scenes"]]
    return "\n".join(_table(["θ", "e", "K_u + K_t", "K_t", "K_u", "R", "misfit ln k", "misfit ln σ̂",
                             f"misfit, paper's `rate {rate}` (k / σ̂)"], rows))


def block_decay(results: dict[str, Any]) -> str:
    """``resolved-decay``: k(0), how far sigma-hat and k fall, the misfits on the grid and the step ratio."""
    cells = {s["grid"]["cells"] for s in results["scenes"]}
    rows = [[f"{s['solid_fraction']:g}", f"{s['restitution']:g}", f"{s['dem']['k'][0]:.3f}",
             f"{s['sigma_final_over_initial']['dem']:.3f} / {s['sigma_final_over_initial']['bgk']:.3f}",
             f"{_e(s['k_final_over_initial']['dem'])} / {_e(s['k_final_over_initial']['bgk'])}",
             f"{s['grid']['misfit']['k']:.2f} / {_sig(s['grid']['misfit']['sigma_hat'])}",
             _sig(s["initial_dt_over_tau"])] for s in results["scenes"]]
    return "\n".join(_table(["θ", "e", "k(0) [J/kg]", "σ̂(end)/σ̂(0) resolved / model",
                             "k(end)/k(0) resolved / model",
                             f"{'/'.join(str(c) for c in sorted(cells))}-cell misfit k / σ̂",
                             "Δt/τ at t = 0 (model)"], rows))


def block_speed(results: dict[str, Any]) -> str:
    """``resolved-speed``: loop times (the model's: median of the repeats), speed-ups and the cost per
    particle-step."""
    s0 = results["scenes"][0]
    factor = s0["dt_bgk"] / s0["dt_dem"]
    rows = [[f"{s['solid_fraction']:g}", f"{s['restitution']:g}", f"{s['loop_seconds']['dem']:.1f}",
             f"{_median(s['loop_seconds']['bgk']):.3f}", f"{_median(s['loop_seconds']['bgk_same_dt']):.2f}",
             f"{s['speedup']:.0f}", f"{s['speedup_same_dt']:.1f}",
             f"{s['ns_per_particle_step']['dem']:.0f} / {s['ns_per_particle_step']['bgk']:.0f}"]
            for s in results["scenes"]]
    return "\n".join(_table(["θ", "e", "resolved loop [s]", f"model loop, dt = {factor:g} dt_DEM [s]",
                             "model loop, same dt [s]", "speed-up", "speed-up, same dt",
                             "ns / particle-step resolved / model (same dt)"], rows))


def block_checks(results: dict[str, Any]) -> str:
    """``resolved-checks``: the liquid drift of both runs and the dump measure against the fix's values."""
    scenes = results["scenes"]
    dem = max(s["liquid_drift"]["dem"] for s in scenes)
    bgk = max(s["liquid_drift"]["bgk"] for s in scenes)
    sigma = max(s["dump_vs_fix_rel"]["sigma_hat"] for s in scenes)
    k = max(s["dump_vs_fix_rel"]["k"] for s in scenes)
    return (f"Liquid drift over the run is ≤ {_e(dem)} (resolved) and ≤ {_e(bgk)} (model) in every scene. For the "
            f"fitted model run the values from the dump equal the fix's own thermo values to {_e(sigma)} (σ̂) and "
            f"{_e(k)} (k), relative, in all {len(scenes)} scenes.")


def _crossing(scene: dict[str, Any]) -> float | None:
    """The last time at which the fitted model's sigma-hat (one cell) is above the resolved one, None if never."""
    t = np.array(scene["dem"]["time"])
    above = np.interp(t, scene["bgk_fitted"]["time"], scene["bgk_fitted"]["sigma_hat"]) > np.array(
        scene["dem"]["sigma_hat"])
    return float(t[np.flatnonzero(above)[-1]]) if above[1:].any() else None


def block_findings(results: dict[str, Any]) -> str:
    """``resolved-findings``: what the comparison shows, with the numbers of the results."""
    scenes = results["scenes"]
    groups = _by_fraction(scenes)
    low, high = min(groups), max(groups)
    fit = {(s["solid_fraction"], s["restitution"]): s["fit"] for s in scenes}
    es = [s["restitution"] for s in groups[low]]
    sc = results["scene"]
    phi = sc["wet_share"] * sc["wet_content"] * sc["rho_l"] / sc["rho_s"]
    k_s, k_l, r_default = DEFAULT_RATE
    default = (k_s + phi * k_l) / (1 + phi)
    k_sums = [f["K_u_plus_K_t"] for f in fit.values()]
    decades = [-math.log10(s["k_final_over_initial"]["dem"]) for s in groups[low]]
    misfit_high = [s["fit"]["k_misfit"] for s in groups[high]]
    growth = [fit[(high, e)]["K_u_plus_K_t"] / fit[(low, e)]["K_u_plus_K_t"] for e in es if (high, e) in fit]
    crossings = [c for s in scenes if (c := _crossing(s)) is not None]
    sigma_misfits = [f["sigma_misfit"] for f in fit.values()]
    ends = [1 - s["sigma_final_over_initial"]["bgk"] / s["sigma_final_over_initial"]["dem"] for s in scenes]
    ending = (f"ends {_pc_span(min(ends), max(ends))} lower" if min(ends) > 0 else
              f"ends within {_pc_span(min(ends), max(ends))} of it")
    factor = scenes[0]["dt_bgk"] / scenes[0]["dt_dem"]
    ns = {th: [s["ns_per_particle_step"] for s in g] for th, g in groups.items()}
    dem_grows = min(x["dem"] for x in ns[high]) > max(x["dem"] for x in ns[low])
    model_ns = [x["bgk"] for g in ns.values() for x in g]
    model_flat = max(model_ns) < 1.2 * min(model_ns)
    grid = groups[low][0]["grid"]["cells"]
    per_cell = scenes[0]["particles"] / grid
    lines = [
        "* **k(t).**",
        f"  * At θ = {low:g} one constant reproduces the resolved cooling over {_span(decades, '{:.1f}')} decades "
        "(rms misfit of ln k " + ", ".join(f"{s['fit']['k_misfit']:.2f} for e = {s['restitution']:g}"
                                           for s in groups[low]) + "). Eq. 13 makes the model's collision rate "
        "proportional to u_rms, so it cools in the same Haff-like way as the granular gas.",
        f"  * At θ = {high:g} the shapes differ and no single K matches: the rms misfit of ln k is "
        f"{_span(misfit_high, '{:.2f}')}, a factor ≈ {_span([math.exp(m) for m in misfit_high], '{:.1f}')}. The "
        "resolved k first falls faster than the model's, then drops again steeply when capillary bridges capture the "
        "slow particles into clusters (`resolved_dem_curves.png`); below that it is a noisy floor. The fitted K is "
        f"therefore poorly determined at θ = {high:g}: a first default run, made before the liquid-loss fix "
        "described under Caveats (slightly different initial state; its results are not kept), gave a different K "
        "for e = 0.5.",
        "* **K_u + K_t is not set by the restitution.** It is " + " and ".join(
            " vs ".join(f"{fit[(th, e)]['K_u_plus_K_t']:.2f}" for e in es if (th, e) in fit) + f" (θ = {th:g})"
            for th in groups) + f" for e = {' vs '.join(f'{e:g}' for e in es)}. Most of the translational energy "
        "goes into friction/rotation and into the liquid's viscous forces, not into the normal restitution. An "
        "exploratory hand run (1000 particles, θ = 0.3, e = 0.9, same material; not kept) lost most of its "
        f"kinetic energy within 5 ms, dry and wet alike. The constant grows {_span(growth, '{:.1f}')}× from "
        f"θ = {low:g} to {high:g}, on top of the θ θ_cp/(θ_cp − θ) factor Eq. 13 already contains.",
        "* **σ̂(t).**",
        "  * The resolved spread falls fast at first and then stops (`resolved_dem_curves.png`): liquid moves only "
        "when a bridge breaks, and once the particles are slow they stay bridged in clusters.",
        "  * The model relaxes smoothly, so the least-squares K_t is a compromise: the model is too slow early, "
        + (f"crosses the resolved curve for the last time at t ≈ {_span(crossings, '{:.3f}')} s and " if crossings
           else "")
        + f"{ending} (rms misfit {_pc_span(min(sigma_misfits), max(sigma_misfits))}).",
        "  * **K_t depends on the restitution, hardly on the solid fraction**: " + " and ".join(
            "/".join(_sig(fit[(th, e)]["K_t"]) for th in groups if (th, e) in fit) + f" at e = {e:g}" for e in es)
        + f" for θ = {'/'.join(f'{th:g}' for th in groups)}.",
        f"  * Hence R = (K_u + K_t)/K_t = {_span([f['R'] for f in fit.values()])}, far from the paper's "
        f"R = {r_default:g}. The paper's default `rate {k_s:g} {k_l:g} {r_default:g}` gives K_u + K_t ≈ "
        f"{default:.3f} at this φ ({phi:.3g}), {_span([k / default for k in k_sums], '{:.0f}')}× below the fitted "
        "values, and relaxes both quantities far too slowly for this resolved scene (misfit of ln k "
        f"{_span([s['default_misfit']['k'] for s in scenes], '{:.1f}')}).",
        f"* **On a grid** ({grid} cells, {per_cell:g} parcels per cell), the same constants give a σ̂ misfit of "
        + ", ".join(_sig(s["grid"]["misfit"]["sigma_hat"]) for s in groups[low]) + f" at θ = {low:g} ("
        + ", ".join(_sig(s["fit"]["sigma_misfit"]) for s in groups[low]) + " on one cell). At "
        f"θ = {high:g} they give " + " and ".join(_sig(s["grid"]["misfit"]["sigma_hat"]) for s in groups[high])
        + ", and k is off by " + " and ".join(f"{s['grid']['misfit']['k']:.2f}" for s in groups[high])
        + " (" + " and ".join(f"{s['fit']['k_misfit']:.2f}" for s in groups[high]) + " on one cell). There the "
        "model's grid σ̂ keeps falling in steps while the resolved one has stopped.",
        "  * The model has nothing that relaxes the cells' mean velocities against each other (no contacts, no gas), "
        "so parcels keep streaming between cells and meet new partners.",
        "  * In a diagnostic quick run (1000 parcels, 27 cells, θ = 0.4, K_t = 1e-4 K; not kept), σ̂ still fell "
        "markedly within 0.03 s. No cell reached close pack (no parcel had τ_coll = 0), so this fall comes from "
        "parcels changing cells, not from collisions. A likely contributor: the per-cell σ̂ scales as 1/√n and "
        "occupancy becomes uneven. This explanation has not been checked separately.",
        "* **Speed-up.**",
        "  * At equal physical time the model is " + " and ".join(
            f"{_span([s['speedup'] for s in g])}× faster at θ = {th:g}" for th, g in groups.items())
        + f", running {factor:g} resolved steps per model step.",
        f"  * At the same time step it is {_span([s['speedup_same_dt'] for s in scenes], '{:.1f}')}× faster per "
        "step.",
        "  * The resolved cost " + ("grows" if dem_grows else "does not grow clearly") + " with θ ("
        + " → ".join(_span([x["dem"] for x in ns[th]]) for th in groups) + " ns per particle-step) and the model's "
        + ("does not" if model_flat else "varies too") + f" ({_span(model_ns)} ns).",
        "  * The model's step size is limited only by Δt/τ: " + " and ".join(
            f"{_span([s['initial_dt_over_tau'] for s in g], '{:.2f}')} at θ = {th:g}" for th, g in groups.items())
        + " at t = 0, falling as k decays. Because the scheme's error is first order in Δt/τ, the constants fitted "
        f"at θ = {high:g} include a step-size effect, and they apply to dt = {_e(scenes[0]['dt_bgk'], 0)} s.",
    ]
    return "\n".join(lines)


def block_caveats(results: dict[str, Any]) -> str:
    """``resolved-caveats``: what the model's wet parcels carry more, and the timings."""
    scenes = results["scenes"]
    sc = results["scene"]
    k0 = max(abs(s["bgk_fitted"]["k"][0] / s["dem"]["k"][0] - 1) for s in scenes)
    s0 = max(abs(s["bgk_fitted"]["sigma_hat"][0] / s["dem"]["sigma_hat"][0] - 1) for s in scenes)
    spread = [max(v) / min(v) for s in scenes for v in (s["loop_seconds"]["bgk"], s["loop_seconds"]["bgk_same_dt"])]
    machine = results.get("machine", {})
    return "\n".join([
        "* The washino model adds no mass or volume to the particles; the model's wet parcels are "
        f"{100 * sc['wet_content'] * sc['rho_l'] / sc['rho_s']:.1f} % heavier and {100 * sc['wet_content']:g} % "
        f"larger in volume. k(0) differs by {_e(k0)} (relative, the largest over the scenes); σ̂(0) "
        + ("is identical." if s0 < 1e-12 else f"by {_e(s0)}."),
        f"* Timings: {results['ranks']} rank on {machine.get('cores', '?')} cores ({machine.get('cpu', '?')}); the "
        "load averages are in the provenance line at the top. The speed-ups come from one benchmark run; the model's "
        f"{len(scenes[0]['loop_seconds']['bgk'])} timing repeats varied by up to {max(spread):.2f}×.",
    ])


def summary_row(results: dict[str, Any]) -> list[str]:
    """The row of BGK against resolved contacts in the summary table of speed-accuracy.md: the speed-ups (as
    ``resolved-findings``) and how far k stays off after the fit, per solid fraction.

    Parameters
    ----------
    results
        The resolved_dem results.
    """
    scenes = results["scenes"]
    off = " and ".join(f"≈ {_span([math.exp(s['fit']['k_misfit']) for s in g], '{:.1f}')} at θ = {th:g}"
                       for th, g in _by_fraction(scenes).items())
    return ["BGK instead of resolved contacts",
            f"{_span([s['speedup'] for s in scenes])}× at equal physical time "
            f"({_span([s['speedup_same_dt'] for s in scenes], '{:.1f}')}× at the same time step)",
            f"calibrate K_u, K_t on a resolved run; after the fit k is off by a factor {off} (rms of ln k)"]


#: the blocks of speed-accuracy.md's §3: the note's blocks they show
OVERVIEW = {"speed-resolved-run": ["resolved-run"], "speed-resolved": ["resolved-fit", "resolved-speed"],
            "speed-resolved-findings": ["resolved-findings"]}


def render(report: Path = REPORT, results: Path | None = None, overview: Path = SPEED_ACCURACY) -> None:
    """The numbers of ``report`` and of its part of ``overview`` from the results (default: the committed
    ``resolved_dem.json``): every ``resolved-*`` block of the note (provenance, the tables, the findings and
    the caveats that quote numbers), the ``speed-resolved*`` blocks of the overview (`OVERVIEW`: made of the
    note's) and the overview's summary table (`render_summary`).

    Parameters
    ----------
    report
        The Markdown note holding the ``resolved-*`` blocks.
    results
        The results file to render.
    overview
        The Markdown report holding the ``speed-resolved*`` blocks and the summary (speed-accuracy.md).
    """
    r = json.loads((results or COMMITTED / "resolved_dem.json").read_text())
    note = {"resolved-run": block_run(r), "resolved-fit": block_fit(r), "resolved-decay": block_decay(r),
            "resolved-speed": block_speed(r), "resolved-checks": block_checks(r),
            "resolved-findings": block_findings(r), "resolved-caveats": block_caveats(r)}
    write_blocks(report, note, "resolved-")
    write_blocks(overview, from_note(note, OVERVIEW), "speed-resolved")
    render_summary(overview, {"resolved_dem": results})


# ------------------------------------------------------------------ pictures


def plot_curves(result: dict[str, Any], path: Path) -> None:
    """k(t)/k(0) and sigma-hat(t) on one cell (resolved, fitted model, default constants),
    and sigma-hat(t) on the grid (resolved, fitted model); one column per scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = result["scenes"]
    fig, axes = plt.subplots(3, len(scenes), figsize=(3.6 * len(scenes), 9.5), squeeze=False)
    styles = {"dem": ("k-", "resolved DEM"), "bgk_fitted": ("C0--", "BGK, fitted"),
              "bgk_default": ("C3:", "BGK, rate 0.01 0.1 4")}
    for col, s in enumerate(scenes):
        for key, (style, label) in styles.items():
            c = s[key]
            t, k = np.array(c["time"]), np.array(c["k"])
            axes[0, col].semilogy(t, k / k[0], style, label=label)
            axes[1, col].semilogy(t, c["sigma_hat"], style, label=label)
            if key in s["grid"]:
                g = s["grid"][key]
                axes[2, col].semilogy(g["time"], g["sigma_hat"], style, label=label)
        f = s["fit"]
        axes[0, col].set_title(f"θ={s['solid_fraction']}, e={s['restitution']}\n"
                               f"K_u={f['K_u']:.3g}, K_t={f['K_t']:.3g}", fontsize=9)
        axes[0, col].set(xlabel="t [s]", ylabel="k / k(0)")
        axes[1, col].set(xlabel="t [s]", ylabel="σ̂ (Eq. 62), one cell")
        axes[2, col].set(xlabel="t [s]", ylabel=f"mean σ̂, {s['grid']['cells']} cells")
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_constants(result: dict[str, Any], path: Path) -> None:
    """Fitted K_u, K_t and the speed-up against solid fraction, one line per restitution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for e in sorted({s["restitution"] for s in result["scenes"]}):
        ss = [s for s in result["scenes"] if s["restitution"] == e]
        th = [s["solid_fraction"] for s in ss]
        axes[0].semilogy(th, [s["fit"]["K_u"] for s in ss], "o-", label=f"K_u, e={e}")
        axes[0].semilogy(th, [s["fit"]["K_t"] for s in ss], "s--", label=f"K_t, e={e}")
        axes[1].plot(th, [s["speedup"] for s in ss], "o-", label=f"e={e}, dt_BGK = {BGK_DT_FACTOR} dt_DEM")
        axes[1].plot(th, [s["speedup_same_dt"] for s in ss], "s--", label=f"e={e}, same dt")
    axes[0].set(xlabel="solid fraction", ylabel="fitted constant", title="BGK constants matching resolved DEM")
    axes[1].set(xlabel="solid fraction", ylabel="loop time DEM / BGK", ylim=(0, None),
                title=f"speed-up at equal physical time ({result['mode']['side'] ** 3} particles)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
