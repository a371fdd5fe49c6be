"""Accuracy of fix bgk/collision against a converged reference, one speed knob at a time.

    python validation/benchmarks/accuracy_knobs.py [--quick] [--write-results | --out PREFIX]

Two scenes, both periodic, nothing acting but fix bgk/collision and nve/sphere:

* ``relaxation box``: the defaults of cases/relaxation-box (1 cm box, 8000
  parcels of N_p = 5 particles of 100 um, theta_p = 0.17, half of them wet with
  0.2 M_s of water, velocities uniform in [-1, 1] m/s, grid 4^3, Eq. 13);
* ``wet stream``: a slab of wet parcels (the first quarter of a 3 cm x 2 mm x
  2 mm box) moving at 1 m/s into dry parcels at rest (both with +-0.2 m/s
  fluctuations, theta_p = 0.3), grid nx x 1 x 1: a front where the stream
  decelerates and its liquid spreads to the dry parcels.

Knobs, each on its own, against a reference of the same model:

* ``every N`` (Delta t_coll / tau_coll from 0.01 to 100 at fixed dt; reference:
  every 1 at half the smallest Delta t_coll);
* parcels per cell at a fixed grid (the same physical loading carried by more
  parcels of smaller N_p; reference: many parcels per cell, two seeds averaged);
* grid resolution, cells per box length at fixed parcels per cell (wet stream;
  reference: the finest grid, two seeds averaged).

Errors: sigma-hat(t) and k(t) (largest relative deviation over the run), and
the cell fields u_eq, u_rms, tau_coll (relative L2 over cells and output
times). The relaxation box reads the fix's global vector (thermo) and its
per-cell VTK files; the wet stream reads per-parcel dumps and measures
everything on fixed analysis bins along x, so that runs on different grids are
compared on the same bins. Cost: loop time of each run (LIGGGHTS' "Loop time"
minus its output time) and ns per parcel-step. Writes accuracy_knobs.json and
accuracy_knobs_<knob>.png into output/ next to this script (ignored by git),
the committed ones next to it with --write-results, or PREFIX.json and
PREFIX_<knob>.png with --out. --write-results also renders the numbers of
accuracy_knobs.md (its knobs-* blocks) and of validation/speed-accuracy.md (its
speed-knobs-* blocks and the summary table) from the JSON (`render`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import (ParcelScene, cell_measures, dump_commands, provenance, read_cells, read_dump, read_thermo,
                    run_liggghts)
from bgkcfd._report import DASH, _e, _g, _pc, _pc_span, _sig, _table, results_line, write_blocks
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, results_of
from bgkcfd.benchmarks._speed_accuracy import SPEED_ACCURACY, from_note, render_summary

RADIUS = 1e-4  # particle radius [m]
RHO_S = 2500.0  # solid density [kg/m^3]
M_S = RHO_S * 4.0 / 3.0 * math.pi * RADIUS**3  # solid mass of one particle [kg]
FILM = 0.2  # film mass of a wet particle, per M_s
SPECIES = "species 1 water 1000"
RHO_L = 1000.0  # water density [kg/m^3]
CLOSEPACK = 0.58  # the fix's default theta_cp,s

SceneBuilder = Callable[[np.random.Generator, int], ParcelScene]


# ----------------------------------------------------------------------------- scenes


@dataclass(frozen=True)
class SceneSpec:
    """A scene family: geometry, grid along each axis and how to build parcels.

    Attributes
    ----------
    name
        Key in the results.
    box
        Box edge lengths (m).
    grid
        Default cells (nx, ny, nz).
    particles
        Physical particles in the box (sum of N_p), the same for any parcel count.
    t_end
        Simulated time of a run [s].
    build
        Parcels for a generator and a parcel count.
    """

    name: str
    box: tuple[float, float, float]
    grid: tuple[int, int, int]
    particles: float
    t_end: float
    build: SceneBuilder


def _parcels(
    rng: np.random.Generator, n: int, box: tuple[float, float, float], particles: float,
    wet: np.ndarray | None, velocities: np.ndarray,
) -> ParcelScene:
    """Uniformly placed parcels sharing ``particles`` equally; ``wet`` parcels carry FILM M_s."""
    positions = rng.random((n, 3)) * np.array(box)
    film = np.zeros((n, 1))
    if wet is not None:
        film[wet, 0] = FILM * M_S
    return ParcelScene(
        box_lo=(0.0, 0.0, 0.0), box_hi=box, positions=positions, velocities=velocities,
        parcel_count=np.full(n, particles / n), solid_mass=np.full(n, M_S), film_mass=film,
    )


def relaxation_box(rng: np.random.Generator, n: int) -> ParcelScene:
    """cases/relaxation-box: 40000 particles in 1 cm^3 on n parcels, half wet, u in [-1, 1] m/s."""
    box = (0.01, 0.01, 0.01)
    velocities = rng.uniform(-1.0, 1.0, (n, 3))
    wet = rng.random(n) < 0.5
    return _parcels(rng, n, box, 40000.0, wet, velocities)


STREAM_BOX = (0.02, 0.002, 0.002)
STREAM_THETA = 0.3
STREAM_U = 1.0  # speed of the wet stream along y [m/s]
STREAM_FLUCT = 0.5  # velocity fluctuations, uniform in +-this [m/s]
STREAM_HALF_WIDTH = 0.125  # half the wet stream's width along x, per box length


def wet_stream(rng: np.random.Generator, n: int) -> ParcelScene:
    """Wet parcels in the middle quarter of x moving along y at STREAM_U past dry parcels, theta_p = 0.3.

    The stream spreads sideways (along x) by the velocity fluctuations; in the
    cells it shares with dry parcels, collisions slow it and spread its liquid.
    """
    particles = STREAM_THETA * float(np.prod(STREAM_BOX)) / (4.0 / 3.0 * math.pi * RADIUS**3)
    scene = _parcels(rng, n, STREAM_BOX, particles, None, np.zeros((n, 3)))
    wet = np.abs(scene.positions[:, 0] / STREAM_BOX[0] - 0.5) < STREAM_HALF_WIDTH
    scene.film_mass[wet, 0] = FILM * M_S
    scene.velocities = rng.uniform(-STREAM_FLUCT, STREAM_FLUCT, (n, 3))
    scene.velocities[wet, 1] += STREAM_U
    return scene


RELAXATION_BOX = SceneSpec("relaxation box", (0.01, 0.01, 0.01), (4, 4, 4), 40000.0, 0.2, relaxation_box)
WET_STREAM = SceneSpec(
    "wet stream", STREAM_BOX, (24, 1, 1),
    STREAM_THETA * float(np.prod(STREAM_BOX)) / (4.0 / 3.0 * math.pi * RADIUS**3), 0.06, wet_stream,
)


# ----------------------------------------------------------------------------- runs


@dataclass
class Run:
    """What one LIGGGHTS run produced.

    Attributes
    ----------
    parcels, steps
        Parcels and time steps of the run.
    loop_seconds
        LIGGGHTS loop time minus its output time [s].
    wall_seconds
        Wall time of the whole process, input set-up included [s].
    thermo
        Thermo columns (``Time``, ``k``, ``sigma`` and ``kbox``, see ``deck``).
    cells
        (time, fields) of each per-cell file (``read_cells``).
    snapshots
        (time, columns) of each per-parcel dump.
    """

    parcels: int
    steps: int
    loop_seconds: float
    wall_seconds: float
    thermo: dict[str, np.ndarray]
    cells: list[tuple[float, dict[str, np.ndarray]]] = field(default_factory=list)
    snapshots: list[tuple[float, dict[str, np.ndarray]]] = field(default_factory=list)

    @property
    def ns_per_parcel_step(self) -> float:
        return self.loop_seconds / (self.parcels * self.steps) * 1e9


DUMP_COLUMNS = ["id", "x", "vx", "vy", "vz", "mass", "f_pc", "f_ms", "f_mf"]


def deck(
    grid: tuple[int, int, int], *, every: int, dt: float, steps: int, samples: int,
    cell_files: int, dumps: int, collide: bool = True,
) -> str:
    """LIGGGHTS commands after the parcels: the fix, nve/sphere, thermo and the run.

    Thermo ``k`` is the fix's fluctuation energy per mass (about the cells'
    u_eq), ``sigma`` its mean sigma-hat, ``kbox`` the fluctuation energy per mass
    about the box's mean velocity (independent of the grid).
    ``collide=False`` leaves the fix out (cost baseline).
    """
    out = []
    if collide:
        cells = f" output cells {steps // cell_files}" if cell_files else ""
        out.append(f"fix bgk all bgk/collision grid {grid[0]} {grid[1]} {grid[2]} solid_density {RHO_S!r} "
                   f"{SPECIES} every {every}{cells}")
    out += ["fix integr all nve/sphere", f"timestep {dt!r}"]
    if collide:
        out += [
            "variable ke atom 0.5*mass*f_pc*(vx*vx+vy*vy+vz*vz)",
            "compute ke all reduce sum v_ke",
            "variable k equal f_bgk[6]/f_bgk[9]",
            "variable sigma equal f_bgk[7]",
            "variable kbox equal (c_ke-(f_bgk[2]^2+f_bgk[3]^2+f_bgk[4]^2)/(2*f_bgk[9]))/f_bgk[9]",
            "thermo_style custom step time v_k v_sigma v_kbox",
        ]
    else:
        out.append("thermo_style custom step time")
    out += ["thermo_modify format float %.12g", f"thermo {max(1, steps // samples)}"]
    text = "\n".join(out) + "\n"
    if dumps:
        text += dump_commands("parcels", steps // dumps, "parcels.dump", DUMP_COLUMNS)
    return text + f"run {steps}\n"


def loop_seconds(output: str) -> float:
    """Loop time minus output time of the last run in a LIGGGHTS screen output."""
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on", output)
    outs = re.findall(r"Outpt\s+time \(%\) = ([0-9.eE+-]+)", output)
    return float(loops[-1]) - (float(outs[-1]) if outs else 0.0)


def run_scene(
    scene: ParcelScene, *, grid: tuple[int, int, int], every: int, dt: float, t_end: float,
    samples: int = 50, cell_files: int = 0, dumps: int = 0, collide: bool = True,
) -> Run:
    """Run ``scene`` for ``t_end`` with ``fix bgk/collision grid ... every N`` and read what it wrote.

    Parameters
    ----------
    scene
        The parcels.
    grid, every, dt, t_end
        Collision grid, collision interval in steps, time step and simulated time
        (rounded to whole steps, a multiple of ``samples``).
    samples, cell_files, dumps
        Thermo rows, per-cell files and per-parcel dumps over the run (0: none).
    collide
        False: only nve/sphere (cost baseline).
    """
    steps = max(samples, round(t_end / dt / samples) * samples)
    with tempfile.TemporaryDirectory(prefix="accuracy-") as tmp:
        work = Path(tmp)
        (work / "in.run").write_text(scene.commands(work) + deck(
            grid, every=every, dt=dt, steps=steps, samples=samples, cell_files=cell_files,
            dumps=dumps, collide=collide))
        start = time.monotonic()
        result = run_liggghts(work / "in.run", workdir=work, timeout=3600)
        wall = time.monotonic() - start
        thermo = read_thermo(result.log)[-1]
        cells = sorted(
            (int(p.stem.rsplit("_", 1)[1]) * dt, read_cells(p)) for p in work.glob("cells_*.vtk"))
        snaps = [(step * dt, cols) for step, cols in read_dump(work / "parcels.dump")] if dumps else []
    return Run(scene.n, steps, loop_seconds(result.output), wall, thermo, cells, snaps)


# ----------------------------------------------------------------------------- measures


def tau_coll_eq13(theta_p: np.ndarray, theta_s: np.ndarray, r32: np.ndarray, u_rms: np.ndarray) -> np.ndarray:
    """Collision time of Eqs. 13 and 17 (0 at or over close pack, -1 without relative motion)."""
    theta_cp = np.minimum(CLOSEPACK * theta_p / theta_s, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):  # tau = 1/rate, rate 0 -> -1
        rate = u_rms / r32 * theta_p * theta_cp / (theta_cp - theta_p)
        tau = np.where(theta_p >= theta_cp, 0.0, np.where(rate > 0, 1.0 / rate, -1.0))
    return tau


def bins_measures(snap: dict[str, np.ndarray], *, box: tuple[float, float, float], nbins: int) -> dict[str, Any]:
    """sigma-hat, k and the cell fields of one dump, measured on ``nbins`` slabs along x.

    Returns ``k`` (fluctuation energy per mass about the bins' mean velocities),
    ``sigma`` (Eq. 62 per bin, weighted by the bins' film mass, as the fix does)
    and per bin ``u_eq`` (Eq. 4, 3 components), ``u_rms`` (Eq. 14), ``tau_coll``
    (Eq. 13 for the bin's u_rms, theta_p, theta_s, r_32) and ``phi`` (Eq. 8).
    Empty bins hold nan.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # empty bins
        return _bins_measures(snap, box, nbins)


def _bins_measures(snap: dict[str, np.ndarray], box: tuple[float, float, float], nbins: int) -> dict[str, Any]:
    b = np.minimum((snap["x"] / box[0] * nbins).astype(int), nbins - 1)
    n_p, m_s, m_f = snap["f_pc"], snap["f_ms"], snap["f_mf"]
    cm = cell_measures(b, nbins, parcel_count=n_p, mass=snap["mass"],
                       velocity=np.stack([snap["vx"], snap["vy"], snap["vz"]], axis=1), solid_mass=m_s,
                       film_mass=m_f)
    volume = m_s / RHO_S + m_f / RHO_L
    radius = np.cbrt(3.0 * volume / (4.0 * np.pi))
    bin_volume = float(np.prod(box)) / nbins
    tau = tau_coll_eq13(cm.total(n_p * volume) / bin_volume, cm.total(n_p * m_s / RHO_S) / bin_volume,
                        cm.total(n_p * radius**3) / cm.total(n_p * radius**2), cm.u_rms)
    return {"k": cm.k(), "sigma": cm.mean_sigma_hat(), "u_eq": cm.u_eq, "u_rms": cm.u_rms, "tau_coll": tau,
            "phi": cm.phi}


@dataclass
class Measured:
    """Time series and fields of one run, on the measuring points all runs share.

    ``series`` maps a name to values at ``times`` (sigma-hat, k); ``fields`` maps a
    name to an array (output times, cells or bins[, 3]); ``weights`` the cells'
    mass share at those times (0: empty).
    """

    times: np.ndarray
    series: dict[str, np.ndarray]
    field_times: np.ndarray
    fields: dict[str, np.ndarray]


def measure_cells(run: Run) -> Measured:
    """Relaxation box: the fix's thermo and per-cell files (output at t > 0)."""
    th = run.thermo
    later = [(t, c) for t, c in run.cells if t > 0]
    fields = {name: np.stack([c[name].reshape(-1, *c[name].shape[3:]) for _, c in later])
              for name in ("u_eq", "u_rms", "tau_coll")}
    fields["1/tau_coll"] = collision_rate(fields.pop("tau_coll"))
    return Measured(th["Time"], {"sigma": th["sigma"], "k": th["k"], "k_box": th["kbox"]},
                    np.array([t for t, _ in later]), fields)


def measure_bins(run: Run, *, box: tuple[float, float, float], nbins: int) -> Measured:
    """Wet stream: every dump measured on ``nbins`` slabs along x."""
    per = [(t, bins_measures(s, box=box, nbins=nbins)) for t, s in run.snapshots]
    later = [(t, m) for t, m in per if t > 0]
    return Measured(
        np.array([t for t, _ in per]), {n: np.array([m[n] for _, m in per]) for n in ("sigma", "k")},
        np.array([t for t, _ in later]),
        {n: np.stack([m[n] for _, m in later]) for n in ("u_eq", "u_rms", "phi")}
        | {"1/tau_coll": collision_rate(np.stack([m["tau_coll"] for _, m in later]))},
    )


def average(runs: Sequence[Measured]) -> Measured:
    """Mean over seeds (same measuring points; nan where a seed has nan)."""
    fields = {name: np.mean([r.fields[name] for r in runs], axis=0) for name in runs[0].fields}
    series = {n: np.mean([r.series[n] for r in runs], axis=0) for n in runs[0].series}
    return Measured(runs[0].times, series, runs[0].field_times, fields)


def series_error(t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray) -> float:
    """Largest relative deviation max |y/y_ref - 1| over t > 0 (y_ref interpolated to t)."""
    later = t > 0
    ref = np.interp(t[later], t_ref, y_ref)
    return float(np.max(np.abs(y[later] / ref - 1.0)))


def field_error(f: np.ndarray, ref: np.ndarray, *, scale: np.ndarray | None = None) -> float:
    """Relative L2 deviation ||f - ref|| / ||scale|| (scale: ref) over times and cells (or bins).

    Arrays have shape (times, cells) or (times, cells, 3); vectors enter by their
    squared length, so a scalar scale (u_rms, which sums 3 components) fits a vector field.
    """
    if scale is None:
        scale = ref
    d2 = (f - ref) ** 2
    s2 = scale**2
    d2 = d2.sum(axis=-1) if d2.ndim == 3 else d2  # vectors: |.|^2 per cell
    s2 = s2.sum(axis=-1) if s2.ndim == 3 else s2
    ok = np.isfinite(d2) & np.isfinite(s2)  # empty bins: nan
    return float(np.sqrt(d2[ok].sum() / s2[ok].sum()))


def collision_rate(tau: np.ndarray) -> np.ndarray:
    """1/tau_coll: 0 without collisions (tau < 0), nan at close pack (tau = 0, an infinite rate).

    The collision step depends on the rate (beta ~ 1/(1 + rate dt)); tau itself
    has a heavy tail where a few parcels share a cell (tau ~ 1/u_rms).
    """
    with np.errstate(divide="ignore"):
        return np.where(tau > 0, 1.0 / tau, np.where(tau < 0, 0.0, np.nan))


def errors(m: Measured, ref: Measured, *, u_scale: str) -> dict[str, float]:
    """Errors of one measured run against the reference.

    ``u_scale``: ``"u_eq"`` normalises the u_eq error by the reference's u_eq
    (a mean-flow field), ``"u_rms"`` by its u_rms (a box at rest on average,
    where u_eq is noise around 0).
    """
    out = {f"{n}(t)": series_error(m.times, m.series[n], ref.times, ref.series[n]) for n in m.series}
    n_t = min(len(m.field_times), len(ref.field_times))
    f = {k: v[:n_t] for k, v in m.fields.items()}
    r = {k: v[:n_t] for k, v in ref.fields.items()}
    scale = r["u_eq"] if u_scale == "u_eq" else r["u_rms"]
    out["u_eq"] = field_error(f["u_eq"], r["u_eq"], scale=scale)
    out["u_rms"] = field_error(f["u_rms"], r["u_rms"])
    out["1/tau_coll"] = field_error(f["1/tau_coll"], r["1/tau_coll"])
    if "phi" in f:
        out["phi"] = field_error(f["phi"], r["phi"])
    return out


# ----------------------------------------------------------------------------- knobs


@dataclass(frozen=True)
class Setting:
    """How a scene is measured: bins along x (wet stream) or the fix's cells (box)."""

    spec: SceneSpec
    nbins: int = 0  # analysis bins along x; 0: the fix's thermo and cells
    samples: int = 50  # thermo rows (or dumps) over a run
    cell_files: int = 4  # per-cell files over a run (bins: dumps)

    def measure(self, run: Run) -> Measured:
        if self.nbins:
            return measure_bins(run, box=self.spec.box, nbins=self.nbins)
        return measure_cells(run)

    def run(self, n: int, seed: int, *, grid: tuple[int, int, int] | None = None, every: int = 1,
            dt: float, collide: bool = True) -> Run:
        scene = self.spec.build(np.random.default_rng(seed), n)
        files = self.cell_files if collide else 0
        return run_scene(
            scene, grid=grid or self.spec.grid, every=every, dt=dt, t_end=self.spec.t_end,
            samples=self.samples, cell_files=0 if self.nbins else files, dumps=files if self.nbins else 0,
            collide=collide)

    @property
    def u_scale(self) -> str:
        return "u_eq" if self.nbins else "u_rms"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def initial_tau(setting: Setting, n: int, seed: int, dt: float) -> dict[str, float]:
    """Parcel-mass mean tau_coll, tau_u, tau_t after the first collision step (a one-step run)."""
    scene = setting.spec.build(np.random.default_rng(seed), n)
    run = run_scene(scene, grid=setting.spec.grid, every=1, dt=dt, t_end=dt, samples=1, cell_files=1)
    _, c = run.cells[-1]
    ok = c["tau_coll"] > 0
    w = c["parcels"][ok]
    return {name: float(np.sum(w * c[name][ok]) / np.sum(w)) for name in ("tau_coll", "tau_u", "tau_t")}


def every_knob(setting: Setting, *, n: int, ratios: Sequence[float], seed: int = 1) -> dict[str, Any]:
    """Collision interval: every N at a fixed dt with Delta t_coll / tau_coll(0) = ``ratios``.

    dt is ratios[0] * tau_coll(0); the reference runs every 1 at dt / 2. Also a run
    without the fix (the integrator's cost) to isolate the fix's.
    """
    tau = initial_tau(setting, n, seed, 1e-6)
    dt = ratios[0] * tau["tau_coll"]
    everies = sorted({max(1, round(r / ratios[0])) for r in ratios})
    _log(f"[{setting.spec.name}] every: tau_coll(0) = {tau['tau_coll']:.3g} s, dt = {dt:.3g} s, N = {everies}")
    ref_run = setting.run(n, seed, dt=dt / 2)
    ref = setting.measure(ref_run)
    base = setting.run(n, seed, dt=dt, collide=False)
    rows = []
    for every in everies:
        run = setting.run(n, seed, every=every, dt=dt)
        row = {"every": every, "dt_coll_over_tau_coll": every * dt / tau["tau_coll"],
               "dt_coll_over_tau_u": every * dt / tau["tau_u"], "dt_coll_over_tau_t": every * dt / tau["tau_t"],
               "loop_seconds": run.loop_seconds, "ns_per_parcel_step": run.ns_per_parcel_step,
               "fix_ns_per_parcel_step": run.ns_per_parcel_step - base.ns_per_parcel_step,
               "errors": errors(setting.measure(run), ref, u_scale=setting.u_scale)}
        rows.append(row)
        _log(f"  every {every:6d}  dt/tau {row['dt_coll_over_tau_coll']:8.3g}  {run.loop_seconds:6.2f} s  "
             + "  ".join(f"{k} {v:.3g}" for k, v in row["errors"].items()))
    return {"knob": "every", "scene": setting.spec.name, "parcels": n, "grid": list(setting.spec.grid),
            "dt": dt, "steps": ref_run.steps // 2, "initial_tau": tau,
            "reference": {"every": 1, "dt": dt / 2, "loop_seconds": ref_run.loop_seconds},
            "integrator_ns_per_parcel_step": base.ns_per_parcel_step, "rows": rows}


def _seeded(setting: Setting, n: int, seeds: Sequence[int], grid: tuple[int, int, int], dt: float
            ) -> tuple[list[Measured], list[Run]]:
    runs = [setting.run(n, s, grid=grid, dt=dt) for s in seeds]
    return [setting.measure(r) for r in runs], runs


def _seed_rows(setting: Setting, ref: Measured, measured: list[Measured], runs: list[Run]) -> dict[str, Any]:
    """Errors of each seed's run (mean: what one run gives) and of the seeds' mean."""
    per_seed = [errors(m, ref, u_scale=setting.u_scale) for m in measured]
    return {
        "seeds": len(runs), "parcels": runs[0].parcels,
        "loop_seconds": float(np.mean([r.loop_seconds for r in runs])),
        "ns_per_parcel_step": float(np.mean([r.ns_per_parcel_step for r in runs])),
        "errors": {k: float(np.mean([e[k] for e in per_seed])) for k in per_seed[0]},
        "errors_of_seed_mean": errors(average(measured), ref, u_scale=setting.u_scale),
    }


def _reference(setting: Setting, n: int, grid: tuple[int, int, int], dt: float, seeds: Sequence[int]
               ) -> tuple[Measured, dict[str, Any]]:
    """Mean of the reference seeds; its noise: one seed against the other, / sqrt 2 per seed."""
    measured, runs = _seeded(setting, n, seeds, grid, dt)
    ref = average(measured)
    floor = {k: v / math.sqrt(2) for k, v in errors(measured[0], measured[1], u_scale=setting.u_scale).items()}
    return ref, {"parcels": n, "grid": list(grid), "seeds": list(seeds), "noise_of_reference": floor,
                 "loop_seconds": float(np.mean([r.loop_seconds for r in runs]))}


def _cells(grid: tuple[int, int, int]) -> int:
    return grid[0] * grid[1] * grid[2]


def ppc_knob(setting: Setting, *, ppc: Sequence[float], ref_ppc: float, dt: float,
             parcel_budget: int, max_seeds: int = 8) -> dict[str, Any]:
    """Parcels per cell at the scene's grid; seeds per value so that seeds x parcels <= budget."""
    grid = setting.spec.grid
    ncell = _cells(grid)
    ref, ref_info = _reference(setting, round(ref_ppc * ncell), grid, dt, (101, 102))
    _log(f"[{setting.spec.name}] parcels per cell: reference {ref_ppc} ppc, noise {ref_info['noise_of_reference']}")
    rows = []
    for p in ppc:
        n = round(p * ncell)
        seeds = list(range(1, 1 + max(1, min(max_seeds, parcel_budget // n))))
        measured, runs = _seeded(setting, n, seeds, grid, dt)
        row = {"parcels_per_cell": n / ncell, **_seed_rows(setting, ref, measured, runs)}
        rows.append(row)
        _log(f"  ppc {n / ncell:7.2f} x{len(seeds)}  {row['loop_seconds']:6.2f} s  "
             + "  ".join(f"{k} {v:.3g}" for k, v in row["errors"].items()))
    return {"knob": "parcels per cell", "scene": setting.spec.name, "grid": list(grid), "dt": dt,
            "reference": ref_info, "rows": rows}


def grid_knob(setting: Setting, *, nx: Sequence[int], ref_nx: int, ppc: float, dt: float,
              parcel_budget: int, max_seeds: int = 4) -> dict[str, Any]:
    """Cells along x (nx x ny x nz, ny, nz of the scene) at fixed parcels per cell."""
    _, ny, nz = setting.spec.grid
    ref, ref_info = _reference(setting, round(ppc * ref_nx * ny * nz), (ref_nx, ny, nz), dt, (101, 102))
    _log(f"[{setting.spec.name}] grid: reference nx {ref_nx}, noise {ref_info['noise_of_reference']}")
    rows = []
    for cells in nx:
        n = round(ppc * cells * ny * nz)
        seeds = list(range(1, 1 + max(1, min(max_seeds, parcel_budget // n))))
        measured, runs = _seeded(setting, n, seeds, (cells, ny, nz), dt)
        row = {"cells_per_length": cells, **_seed_rows(setting, ref, measured, runs)}
        rows.append(row)
        _log(f"  nx {cells:5d} x{len(seeds)}  {row['loop_seconds']:6.2f} s  "
             + "  ".join(f"{k} {v:.3g}" for k, v in row["errors"].items()))
    return {"knob": "grid", "scene": setting.spec.name, "parcels_per_cell": ppc, "dt": dt,
            "analysis_bins": setting.nbins, "reference": ref_info, "rows": rows}


# ----------------------------------------------------------------------------- rules, plots, main

THRESHOLDS = (0.01, 0.05, 0.1)
KNOB_AXIS = {"every": "dt_coll_over_tau_coll", "parcels per cell": "parcels_per_cell", "grid": "cells_per_length"}


def rule(values: Sequence[float], errs: Sequence[float], threshold: float, *, cheap_is_large: bool
         ) -> dict[str, float | None]:
    """Where the error first exceeds ``threshold``, walking from the reference side toward cheaper values.

    Returns the last tested value still within the threshold (``tested``; None if
    even the most accurate one is not) and the log-log interpolated crossing
    (``crossing``; None if no tested value exceeds it).
    """
    order = np.argsort(values)
    if not cheap_is_large:
        order = order[::-1]
    v = np.asarray(values, float)[order]
    e = np.asarray(errs, float)[order]
    tested, crossing = None, None
    for i, (vi, ei) in enumerate(zip(v, e)):
        if not ei <= threshold:
            if i > 0 and e[i - 1] > 0:
                f = (math.log(threshold) - math.log(e[i - 1])) / (math.log(ei) - math.log(e[i - 1]))
                crossing = float(math.exp(math.log(v[i - 1]) + f * (math.log(vi) - math.log(v[i - 1]))))
            break
        tested = float(vi)
    return {"tested": tested, "crossing": crossing}


def shown_errors(knob: dict[str, Any], row: dict[str, Any]) -> dict[str, float]:
    """The errors plotted and ruled on: one run's, but the seeds' mean for the grid
    (its question is the resolution's bias; the parcels-per-cell knob shows one run's noise)."""
    return row["errors_of_seed_mean"] if knob["knob"] == "grid" else row["errors"]


def add_rules(knob: dict[str, Any]) -> None:
    """Per error measure and threshold, the cheapest knob value within it (see ``rule``)."""
    axis = KNOB_AXIS[knob["knob"]]
    values = [r[axis] for r in knob["rows"]]
    knob["rules"] = {
        name: {f"{t:g}": rule(values, [shown_errors(knob, r)[name] for r in knob["rows"]], t,
                               cheap_is_large=knob["knob"] == "every") for t in THRESHOLDS}
        for name in knob["rows"][0]["errors"]
    }


def plot(knobs: list[dict[str, Any]], name: str, path: Path, cpu: str) -> None:
    """Error against the knob (left) and against the run's loop time (right), one row per scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [k for k in knobs if k["knob"] == name]
    axis = KNOB_AXIS[name]
    label = {"every": "Delta t_coll / tau_coll(0)", "parcels per cell": "parcels per cell",
             "grid": "cells per box length (x)"}[name]
    fig, axes = plt.subplots(len(rows), 2, figsize=(12, 4.2 * len(rows)), squeeze=False)
    for (ax_k, ax_c), knob in zip(axes, rows):
        x = [r[axis] for r in knob["rows"]]
        cost = [r["loop_seconds"] for r in knob["rows"]]
        for err_name in knob["rows"][0]["errors"]:
            e = [max(shown_errors(knob, r)[err_name], 1e-7) for r in knob["rows"]]
            ax_k.loglog(x, e, "-o", ms=4, label=err_name)
            ax_c.loglog(cost, e, "-o", ms=4, label=err_name)
        for ax in (ax_k, ax_c):
            for t in THRESHOLDS:
                ax.axhline(t, color="k", lw=0.6, ls=":")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
        if name == "every":
            base = knob["integrator_ns_per_parcel_step"] * knob["parcels"] * knob["steps"] * 1e-9
            ax_c.axvline(base, color="grey", lw=1, label="nve/sphere alone")
            ax_c.legend(fontsize=7)
        ref = knob["reference"]
        what = "error of the seeds' mean" if name == "grid" else "error of one run"
        ax_k.set(xlabel=label, ylabel=what,
                 title=f"{knob['scene']}: {name}" + (f" (reference every 1 at dt/2)" if name == "every" else
                                                     f" (reference {ref['parcels']} parcels, 2 seeds)"))
        ax_c.set(xlabel="loop time of one run [s]", ylabel=what,
                 title=f"cost, 1 rank, {cpu}"[:60])
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plans(quick: bool) -> dict[str, dict[str, Any]]:
    """Knob values and scene sizes of the quick and the default mode."""
    if quick:
        return {
            "box_every": {"n": 1000, "t_end": 0.05, "ratios": [0.01, 0.1, 1.0, 10.0, 100.0]},
            "box_ppc": {"t_end": 0.05, "dt": 2e-5, "ppc": [2, 8, 32], "ref_ppc": 125, "budget": 2000},
            "stream_every": {"n": 1200, "t_end": 0.02, "ratios": [0.01, 0.1, 1.0, 10.0, 100.0]},
            "stream_ppc": {"t_end": 0.02, "dt": 1e-5, "ppc": [5, 25, 100], "ref_ppc": 400, "budget": 2400},
            "stream_grid": {"t_end": 0.02, "dt": 1e-5, "nx": [3, 12, 48], "ref_nx": 96, "ppc": 50, "budget": 2400},
        }
    return {
        "box_every": {"n": 8000, "t_end": 0.2, "ratios": [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]},
        "box_ppc": {"t_end": 0.1, "dt": 2e-5, "ppc": [2, 4, 8, 16, 32, 125], "ref_ppc": 500, "budget": 8000},
        "stream_every": {"n": 2400, "t_end": 0.04, "ratios": [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]},
        "stream_ppc": {"t_end": 0.04, "dt": 1e-5, "ppc": [2, 5, 10, 25, 100, 400], "ref_ppc": 1000,
                       "budget": 9600},
        "stream_grid": {"t_end": 0.04, "dt": 1e-5, "nx": [3, 6, 12, 24, 48, 96], "ref_nx": 192, "ppc": 100,
                        "budget": 19200},
    }


def box_setting(t_end: float) -> Setting:
    """The relaxation box measured by the fix's thermo (100 rows) and 4 per-cell files."""
    return Setting(replace(RELAXATION_BOX, t_end=t_end), nbins=0, samples=100, cell_files=4)


def stream_setting(t_end: float) -> Setting:
    """The wet stream measured on 12 bins along x from 8 dumps."""
    return Setting(replace(WET_STREAM, t_end=t_end), nbins=12, samples=8, cell_files=8)


def run_all(quick: bool) -> list[dict[str, Any]]:
    """Every knob on both scenes (grid: the wet stream only, the box has no spatial structure)."""
    p = plans(quick)
    knobs = [
        every_knob(box_setting(p["box_every"]["t_end"]), n=p["box_every"]["n"], ratios=p["box_every"]["ratios"]),
        every_knob(stream_setting(p["stream_every"]["t_end"]), n=p["stream_every"]["n"],
                   ratios=p["stream_every"]["ratios"]),
    ]
    for key, setting in (("box_ppc", box_setting), ("stream_ppc", stream_setting)):
        q = p[key]
        knobs.append(ppc_knob(setting(q["t_end"]), ppc=q["ppc"], ref_ppc=q["ref_ppc"], dt=q["dt"],
                              parcel_budget=q["budget"]))
    q = p["stream_grid"]
    knobs.append(grid_knob(stream_setting(q["t_end"]), nx=q["nx"], ref_nx=q["ref_nx"], ppc=q["ppc"], dt=q["dt"],
                           parcel_budget=q["budget"], max_seeds=8))
    for knob in knobs:
        add_rules(knob)
    return knobs


def write_results(knobs: list[dict[str, Any]], out: Path, *, quick: bool, wall_seconds: float,
                  command: str | None = None) -> dict[str, Any]:
    """Write ``out``.json (with the command and the machine) and ``out``_{every,ppc,grid}.png.

    ``command`` is the command recorded (default: the benchmark's, ``--quick`` if ``quick``, without
    ``--write-results``).
    """
    info = provenance(command or "python validation/benchmarks/accuracy_knobs.py" + (" --quick" if quick else ""))
    cpu = str(info["machine"]["cpu"])  # type: ignore[index]
    result = {
        **info,
        "ranks": 1, "wall_seconds": wall_seconds, "plans": plans(quick),
        "scenes": {"relaxation box": relaxation_box.__doc__, "wet stream": wet_stream.__doc__},
        "errors": {
            "sigma(t), k(t), k_box(t)": "max over output times t > 0 of |y/y_ref - 1|; k: the fix's (about "
                                        "cell u_eq, box) or about the bins' mean (stream); k_box: about the "
                                        "box mean velocity",
            "u_eq": "||u_eq - u_eq_ref||_2 / ||scale||_2 over cells (bins) and output times; scale: the "
                    "reference's u_rms (box) or u_eq (stream)",
            "u_rms, phi": "||f - f_ref||_2 / ||f_ref||_2 over cells (bins) and output times",
            "1/tau_coll": "collision rate (0 without collisions): ||r - r_ref||_2 / ||r_ref||_2 over cells "
                          "(bins) and output times; bins: Eq. 13 for the bin's state",
            "grid knob": "plots and rules use the error of the seeds' mean (errors_of_seed_mean)",
        },
        "knobs": knobs,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    Path(f"{out}.json").write_text(json.dumps(result, indent=1))
    for name, suffix in (("every", "every"), ("parcels per cell", "ppc"), ("grid", "grid")):
        if any(k["knob"] == name for k in knobs):
            plot(knobs, name, Path(f"{out}_{suffix}.png"), cpu)
    return result


# ----------------------------------------------------------------------------- the report

REPORT = Path(__file__).resolve().parent / "accuracy_knobs.md"
#: how the report names each error measure of the results
LABELS = {"sigma(t)": "σ̂", "k(t)": "k", "k_box(t)": "k_box", "u_eq": "u_eq", "u_rms": "u_rms",
          "1/tau_coll": "1/τ_coll", "phi": "φ"}
#: (scene, error) left out of the rules: the stream's Eq. 13 rate on slabs (see the report's limits)
UNRULED = {("wet stream", "1/tau_coll")}


def _knob(results: dict[str, Any], knob: str, scene: str) -> dict[str, Any]:
    """The results of one knob on one scene."""
    for entry in results["knobs"]:
        if entry["knob"] == knob and entry["scene"] == scene:
            return entry
    raise ValueError(f"accuracy_knobs results: no knob {knob!r} on the {scene}")


def _row(knob: dict[str, Any], value: float) -> dict[str, Any] | None:
    """The row of ``knob`` at the knob value ``value`` (None if it was not run)."""
    axis = KNOB_AXIS[knob["knob"]]
    return next((r for r in knob["rows"] if math.isclose(r[axis], value, rel_tol=1e-6)), None)


def _ruled(knob: dict[str, Any], row: dict[str, Any], skip: Sequence[str] = ()) -> dict[str, float]:
    """The errors of ``row`` that the rules cover (`shown_errors`), without those named in ``skip``."""
    return {n: v for n, v in shown_errors(knob, row).items() if (knob["scene"], n) not in UNRULED and n not in skip}


def _errors(knob: dict[str, Any], names: Sequence[str]) -> list[str]:
    """Per row of ``knob``, the errors ``names`` joined by " / "."""
    return [" / ".join(_sig(shown_errors(knob, r)[n]) for n in names) for r in knob["rows"]]


def _noise(reference: dict[str, Any]) -> str:
    """The reference's own noise, one seed against the other / sqrt 2, per error measure."""
    return ", ".join(f"{LABELS[n]} {_pc(v)}" for n, v in reference["noise_of_reference"].items())


def _grid_text(grid: Sequence[int]) -> str:
    return " × ".join(str(n) for n in grid)


def block_run(results: dict[str, Any]) -> str:
    """``knobs-run``: where the committed results come from and how long the command took."""
    return results_line(results, f"{results['ranks']} rank, {results['wall_seconds']:.0f} s wall for the command")


def block_every_setup(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-every-setup``: the time step, tau_coll(0) and what the largest interval is in tau_u."""
    first, last = box["rows"][0], box["rows"][-1]
    tau = {name: k["initial_tau"] for name, k in (("box", box), ("stream", stream))}
    return (f"Both scenes use a fixed dt = {_g(first['dt_coll_over_tau_coll'])} τ_coll(0), where τ_coll(0) is the "
            f"parcel mean after the first step ({_e(tau['box']['tau_coll'])} s in the box, "
            f"{_e(tau['stream']['tau_coll'])} s in the stream). N runs from {first['every']} to {last['every']} "
            f"(Δt_coll/τ_coll(0) = {_g(first['dt_coll_over_tau_coll'])}…{_g(last['dt_coll_over_tau_coll'])}). The "
            f"reference is `every {box['reference']['every']}` at dt/{box['dt'] / box['reference']['dt']:g}. Here "
            f"τ_u ≈ {tau['box']['tau_u'] / tau['box']['tau_coll']:.0f} τ_coll (box) and "
            f"{tau['stream']['tau_u'] / tau['stream']['tau_coll']:.0f} τ_coll (stream), so Δt_coll/τ_coll(0) = "
            f"{_g(last['dt_coll_over_tau_coll'])} means Δt_coll/τ_u = {_sig(last['dt_coll_over_tau_u'])} (box) and "
            f"{_sig(stream['rows'][-1]['dt_coll_over_tau_u'])} (stream).")


def block_every_table(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-every-table``: the errors and the cost of each collision interval in both scenes."""
    ratios = [r["dt_coll_over_tau_coll"] for r in box["rows"]]
    if not np.allclose(ratios, [r["dt_coll_over_tau_coll"] for r in stream["rows"]], rtol=1e-6):
        raise ValueError("accuracy_knobs results: the two scenes' every-N runs have different intervals")
    rows = [["box: k(t)", *_errors(box, ["k(t)"])], ["box: σ̂(t)", *_errors(box, ["sigma(t)"])],
            ["box: k_box(t)", *_errors(box, ["k_box(t)"])],
            ["box: u_eq / u_rms / 1/τ_coll", *_errors(box, ["u_eq", "u_rms", "1/tau_coll"])],
            ["stream: k(t)", *_errors(stream, ["k(t)"])], ["stream: σ̂(t)", *_errors(stream, ["sigma(t)"])],
            ["stream: u_eq / u_rms / φ", *_errors(stream, ["u_eq", "u_rms", "phi"])]]
    for name, knob in (("box", box), ("stream", stream)):
        rows += [[f"{name}: loop, ns/parcel-step", *(f"{r['ns_per_parcel_step']:.0f}" for r in knob["rows"])],
                 [f"{name}: fix's share, ns/parcel-step", *(f"{r['fix_ns_per_parcel_step']:.1f}"
                                                            for r in knob["rows"])]]
    return "\n".join(_table(["Δt_coll/τ_coll(0)", *(_g(x) for x in ratios)], rows))


def timing_noise(*knobs: dict[str, Any]) -> float:
    """The timing noise of the every-N runs [ns per parcel-step]: the most negative share of the fix (a run
    with the fix cannot cost less than the integrator alone), 0 if none is negative."""
    return max(0.0, -min(r["fix_ns_per_parcel_step"] for k in knobs for r in k["rows"]))


def _gone_from(box: dict[str, Any], noise: float) -> dict[str, Any] | None:
    """The box's first every-N row from which on the fix's share stays within the timing ``noise`` (None if
    the last one is above it)."""
    rows = box["rows"]
    return next((rows[i] for i in range(len(rows)) if all(r["fix_ns_per_parcel_step"] <= noise for r in rows[i:])),
                None)


def block_every_cost(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-every-cost``: the integrator alone, the timing noise and from which N on the fix's share of
    the box's cost stays within it."""
    text = (f"(nve/sphere alone: {box['integrator_ns_per_parcel_step']:.0f} ns per parcel-step in the box run and "
            f"{stream['integrator_ns_per_parcel_step']:.0f} in the stream run; the fix's share is a run's loop cost "
            "minus that.")
    noise = timing_noise(box, stream)
    if noise == 0:
        return text + " No share is negative, so these runs do not show the timing noise.)"
    text += f" A negative share can only be timing noise; the most negative is {-noise:.1f} ns."
    first = _gone_from(box, noise)
    if first is None:
        return text + f" The box's share is above ±{noise:.1f} ns at every N.)"
    later = [r["fix_ns_per_parcel_step"] for r in stream["rows"] if r["every"] >= first["every"]]
    return text + (f" From N = {first['every']} on (Δt_coll/τ_coll(0) ≥ "
                   f"{_g(first['dt_coll_over_tau_coll'])}) the box's share stays within ±{noise:.1f} ns: the "
                   f"fix's cost is gone there. The stream's shares from there on are {min(later):.1f} … "
                   f"{max(later):.1f} ns.)")


def block_every_errors(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-every-errors``: the errors at the intervals the rule names (0.3, 1, 3, then 30 and 100) and the
    box's cell fields at N = 1 against its k_box."""
    lines = []
    at = {ratio: (_row(box, ratio), _row(stream, ratio)) for ratio in (0.3, 1.0, 3.0, 30.0, 100.0)}
    b, s = at[0.3]
    if b and s:
        lines.append(f"* At 0.3: k {_pc(b['errors']['k(t)'])} (box) and {_pc(s['errors']['k(t)'])} (stream), "
                     f"σ̂ {_pc(b['errors']['sigma(t)'])} (box) and {_pc(s['errors']['sigma(t)'])} (stream), the "
                     f"stream's u_eq / u_rms / φ {' / '.join(_pc(s['errors'][n]) for n in ('u_eq', 'u_rms', 'phi'))}; "
                     f"the box's per-cell u_eq and rate {_pc(b['errors']['u_eq'])} and "
                     f"{_pc(b['errors']['1/tau_coll'])}, mostly trajectory noise (below). Δt_coll = 0.3 τ_coll(0) is "
                     f"{_sig(b['dt_coll_over_tau_u'])} τ_u (box, default K).")
    b, s = at[1.0]
    if b and s:
        rest = {**_ruled(box, b, ["1/tau_coll"]), **{f"s{n}": v for n, v in _ruled(stream, s).items()}}
        lines.append(f"* At 1: everything measured within {_pc(max(rest.values()))}, except the box's per-cell "
                     f"rate ({_pc(b['errors']['1/tau_coll'])}).")
    b, s = at[3.0]
    if b and s:
        every = [*_ruled(box, b).values(), *_ruled(stream, s).values()]
        lines.append(f"* At 3: everything measured within {_pc(max(every))} (k within "
                     f"{_pc(max(b['errors']['k(t)'], s['errors']['k(t)']))}, σ̂ within "
                     f"{_pc(max(b['errors']['sigma(t)'], s['errors']['sigma(t)']))}).")
    far = [f"at {ratio:g} the largest error is {_pc(max([*_ruled(box, b).values(), *_ruled(stream, s).values()]))} "
           f"and k is off by {_pc(b['errors']['k(t)'])} (box) and {_pc(s['errors']['k(t)'])} (stream)"
           for ratio in (30.0, 100.0) for b, s in [at[ratio]] if b and s]
    if far:
        lines.append("* Further out, " + "; ".join(far) + ".")
    one = box["rows"][0]
    lines.append(f"* At N = {one['every']} the box's cell fields already differ from the reference by "
                 f"{_pc(one['errors']['u_eq'])} (u_eq) and {_pc(one['errors']['1/tau_coll'])} (rate), while k_box is "
                 f"off by {_sig(one['errors']['k_box(t)'], 1)}. That is trajectory noise, not time error: a parcel "
                 "that changes cell one step earlier changes its cell's u_eq.")
    return "\n".join(lines)


def block_ppc_setup(results: dict[str, Any], box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-ppc-setup``: grids, references and their noise, seeds, time steps."""
    ref = {name: k["reference"] for name, k in (("box", box), ("stream", stream))}
    seeds = max(r["seeds"] for k in (box, stream) for r in k["rows"])
    return (f"The physical loading is fixed and is carried by more parcels of smaller N_p, on a fixed grid (box "
            f"{_grid_text(box['grid'])}, stream {_grid_text(stream['grid'])} cells). The reference is "
            f"{ref['box']['parcels'] / math.prod(box['grid']):g} parcels per cell (box) or "
            f"{ref['stream']['parcels'] / math.prod(stream['grid']):g} (stream), {len(ref['box']['seeds'])} seeds "
            f"averaged. The reference's own noise, one seed against the other /√2, is: box {_noise(ref['box'])}; "
            f"stream {_noise(ref['stream'])}. Each value is the mean error of single runs over up to {seeds} seeds. "
            f"The box runs at dt = {_g(box['dt'])} s for {_g(results['plans']['box_ppc']['t_end'])} s, the stream at "
            f"dt = {_g(stream['dt'])} s for {_g(results['plans']['stream_ppc']['t_end'])} s.")


def _ppc_table(knob: dict[str, Any], title: str, groups: Sequence[Sequence[str]]) -> list[str]:
    rows = [["seeds", *(str(r["seeds"]) for r in knob["rows"])],
            *([" / ".join(LABELS[n] for n in g), *_errors(knob, g)] for g in groups),
            ["loop, ns/parcel-step", *(f"{r['ns_per_parcel_step']:.0f}" for r in knob["rows"])]]
    return _table([f"parcels per cell, {title}", *(f"{r['parcels_per_cell']:g}" for r in knob["rows"])], rows)


def block_ppc_table(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-ppc-table``: one table per scene (their parcel counts differ), errors of one run."""
    return "\n".join([*_ppc_table(box, "box", [["sigma(t)", "k(t)", "k_box(t)"], ["u_eq", "u_rms", "1/tau_coll"]]),
                      "", *_ppc_table(stream, "stream", [["sigma(t)", "k(t)"], ["u_eq", "u_rms", "phi"]])])


PPC_RULED = (16, 32, 125)  # the box's parcel counts the rule names
PPC_FRONT = 100  # the stream's parcel count the rule names
PPC_FRONT_SHOWN = ("sigma(t)", "k(t)", "u_eq", "u_rms", "phi")


def _ppc_box_points(box: dict[str, Any]) -> list[tuple[int, float, float]]:
    """At the counts of `PPC_RULED` that ran: (parcels per cell, the larger error of σ̂ and u_rms, k's)."""
    return [(p, max(row["errors"]["sigma(t)"], row["errors"]["u_rms"]), row["errors"]["k(t)"])
            for p in PPC_RULED if (row := _row(box, p))]


def _ppc_front(stream: dict[str, Any]) -> tuple[float, float] | None:
    """The smallest and largest of the stream's errors `PPC_FRONT_SHOWN` at `PPC_FRONT` parcels per cell."""
    row = _row(stream, PPC_FRONT)
    return None if row is None else (min(row["errors"][n] for n in PPC_FRONT_SHOWN),
                                     max(row["errors"][n] for n in PPC_FRONT_SHOWN))


def block_ppc_errors(box: dict[str, Any], stream: dict[str, Any]) -> str:
    """``knobs-ppc-errors``: the errors at the parcel counts the rule names, the worst at few parcels and
    the cost per parcel-step."""
    lines = []
    box_points = _ppc_box_points(box)
    if box_points:
        lines.append("* Box: " + "; ".join(
            f"at {p} parcels per cell σ̂ and u_rms within {_pc(worst)} (k {_pc(k)})" for p, worst, k in box_points)
            + ".")
    front, s, b = _ppc_front(stream), _row(stream, PPC_FRONT), _row(box, 125)
    if front:
        lines.append(f"* Stream: at {PPC_FRONT} parcels per cell σ̂, k, u_eq, u_rms and φ are off by "
                     f"{_pc_span(*front)}.")
    if s and b:
        lines.append(f"* Per-cell fields at 100–125 parcels per cell: u_eq {_pc(b['errors']['u_eq'])} and rate "
                     f"{_pc(b['errors']['1/tau_coll'])} (box, 125), u_eq {_pc(s['errors']['u_eq'])} (stream, 100).")
    few = [v for k in (box, stream) for r in k["rows"] if r["parcels_per_cell"] <= 10 for v in _ruled(k, r).values()]
    if few:
        lines.append(f"* At ≤ 10 parcels per cell every measured quantity is off by {_pc_span(min(few), max(few))}.")
    costs = []
    for name, knob in (("box", box), ("stream", stream)):
        ns = [r["ns_per_parcel_step"] for r in knob["rows"]]
        top = knob["rows"][int(np.argmax(ns))]["parcels_per_cell"]
        costs.append(f"{min(ns):.0f}–{max(ns):.0f} ns ({name}, the most at {top:g} parcels per cell)")
    lines.append("* Per parcel-step the loop costs " + " and ".join(costs) + ".")
    return "\n".join(lines)


def _across(nx: int) -> float:
    """Cells across the wet stream for nx cells along the box."""
    return nx * 2 * STREAM_HALF_WIDTH


def block_grid_setup(grid: dict[str, Any]) -> str:
    """``knobs-grid-setup``: the resolutions, the reference and its noise."""
    nx = [r["cells_per_length"] for r in grid["rows"]]
    ref = grid["reference"]
    seeds = max(r["seeds"] for r in grid["rows"])
    return (f"nx ranges from {min(nx)} to {max(nx)} at {grid['parcels_per_cell']:g} parcels per cell, so the parcels "
            f"grow with nx. The reference is nx = {ref['grid'][0]}, {len(ref['seeds'])} seeds. Its noise is "
            f"{_noise(ref)}. The table gives the error of the mean of up to {seeds} seeds (the question is the "
            "resolution's bias; one run adds the noise of the table above).")


def block_grid_table(grid: dict[str, Any]) -> str:
    """``knobs-grid-table``: errors of the seeds' mean and the cost per resolution."""
    width = 2 * STREAM_HALF_WIDTH * STREAM_BOX[0] * 1e3
    rows = [["seeds", *(str(r["seeds"]) for r in grid["rows"])],
            ["u_eq / u_rms / φ", *_errors(grid, ["u_eq", "u_rms", "phi"])],
            [f"σ̂ / k (on {grid['analysis_bins']} slabs)", *_errors(grid, ["sigma(t)", "k(t)"])],
            ["loop time of one run [s]", *(_sig(r["loop_seconds"]) for r in grid["rows"])],
            ["loop, ns/parcel-step", *(f"{r['ns_per_parcel_step']:.0f}" for r in grid["rows"])]]
    header = [f"nx (cells across the {width:g} mm stream)",
              *(f"{r['cells_per_length']} ({_across(r['cells_per_length']):g})" for r in grid["rows"])]
    return "\n".join(_table(header, rows))


GRID_FIELDS = ("u_eq", "u_rms", "phi")
GRID_RULED = 6  # cells across the stream the rule names for u_eq, u_rms and phi
GRID_FINE = (12, 24)  # cells across the stream the rule names for sigma-hat and k


def _grid_errors(grid: dict[str, Any]) -> dict[float, dict[str, float]]:
    """The errors of the seeds' mean per resolution, by cells across the stream."""
    return {_across(r["cells_per_length"]): r["errors_of_seed_mean"] for r in grid["rows"]}


def _grid_fields(grid: dict[str, Any]) -> tuple[float, float] | None:
    """At `GRID_RULED` cells across: the largest error of `GRID_FIELDS` and the reference's own noise in them."""
    by_across = _grid_errors(grid)
    if GRID_RULED not in by_across:
        return None
    noise = grid["reference"]["noise_of_reference"]
    return max(by_across[GRID_RULED][n] for n in GRID_FIELDS), max(noise[n] for n in GRID_FIELDS)


def _grid_fine(grid: dict[str, Any]) -> list[tuple[float, float]]:
    """At the resolutions of `GRID_FINE` that ran: (cells across, the larger error of σ̂ and k)."""
    by_across = _grid_errors(grid)
    return [(a, max(by_across[a]["sigma(t)"], by_across[a]["k(t)"])) for a in GRID_FINE if a in by_across]


def block_grid_errors(grid: dict[str, Any]) -> str:
    """``knobs-grid-errors``: the errors at the resolutions the rule names, in cells across the stream."""
    by_across = _grid_errors(grid)
    lines = []
    fields = _grid_fields(grid)
    if fields:
        lines.append(f"* {GRID_RULED} cells across: u_eq, u_rms and φ off by {_pc(fields[0])} (the reference's own "
                     f"noise in them: up to {_pc(fields[1])}).")
    coarse = sorted(a for a in by_across if a < GRID_RULED)
    if coarse:
        lines.append("* Coarser: u_eq off by " + ", ".join(
            f"{_pc(by_across[a]['u_eq'])} at {a:g} cells across" for a in reversed(coarse)) + ".")
    fine = _grid_fine(grid)
    if fine:
        lines.append("* σ̂ and k: " + ", ".join(f"within {_pc(worst)} at {a:g} cells across" for a, worst in fine)
                     + ".")
    return "\n".join(lines)


def block_limits(results: dict[str, Any], box: dict[str, Any], stream: dict[str, Any],
                 stream_ppc: dict[str, Any], grid: dict[str, Any]) -> str:
    """``knobs-limits``: the stream's rate, the timings' load and noise, what is not measured."""
    rate = "1/tau_coll"
    load = results.get("load_average")
    machine = results.get("machine", {})
    return "\n".join([
        f"* The stream's collision rate (Eq. 13 on slabs) is not used for rules. Its reference noise is "
        f"{_pc(stream_ppc['reference']['noise_of_reference'][rate])} (parcels per cell) and "
        f"{_pc(grid['reference']['noise_of_reference'][rate])} (grid). The damped wet parcels stay in place while "
        "dry ones stream in, so the slab at the stream's centre compacts to θ_cp during the run, where the rate "
        "diverges (τ = 0). The box's rate, from the fix's cells, is well behaved.",
        f"* Timings: {results['ranks']} rank on {machine.get('cores', '?')} cores ({machine.get('cpu', '?')}), "
        f"1-min load average {f'{load[0]:.2f}' if load else 'not recorded'} before the run; the load during the "
        f"run is not recorded. The fix's share of the every-N runs is known to ±{timing_noise(box, stream):.1f} ns "
        "per parcel-step (the most negative share), so its small values are indicative.",
        "* The coupling interval is not measured here. The grid knob on the box is left out: the box has no "
        "spatial structure, so at fixed parcels per cell the grid changes only the averaging."])


def summary_rows(results: dict[str, Any]) -> list[list[str]]:
    """The rows of the three knobs in the summary table of speed-accuracy.md: what each buys and its rule.

    `every N`: from which N on the fix's cost is within the timing noise (as ``knobs-every-cost``) and the
    largest intervals keeping k within 1, 5 and 10 % in both scenes (the results' ``rules``); parcels per
    cell and grid: the errors at the counts and resolutions their rules name (as ``knobs-ppc-errors`` and
    ``knobs-grid-errors``).

    Parameters
    ----------
    results
        The accuracy_knobs results.
    """
    box, stream = _knob(results, "every", "relaxation box"), _knob(results, "every", "wet stream")
    box_ppc, stream_ppc = _knob(results, "parcels per cell", "relaxation box"), _knob(results, "parcels per cell",
                                                                                      "wet stream")
    grid = _knob(results, "grid", "wet stream")
    noise = timing_noise(box, stream)
    first = _gone_from(box, noise) if noise > 0 else None
    every_buys = "up to the whole fix cost" + (f": its share is within the timing noise (±{noise:.1f} ns per "
                                              f"parcel-step) from N = {first['every']} on" if first else "")
    limits = [(min(lim), t) for t in THRESHOLDS
              if None not in (lim := [k["rules"]["k(t)"][f"{t:g}"]["tested"] for k in (box, stream)])]
    every_rule = ("Δt_coll/τ_coll(0) " + "; ".join(f"≤ {_g(lim)} → ≤ {100 * t:g} %" for lim, t in limits)
                  + " in k (both scenes)" if limits else "no interval tried keeps k within 10 %")
    ppc = _ppc_box_points(box_ppc)
    front = _ppc_front(stream_ppc)
    ppc_rule = "; ".join(
        (["σ̂, u_rms within " + ", ".join(f"{_pc(worst)} at {p}" for p, worst, _ in ppc) + " (uniform box)"]
         if ppc else [])
        + ([f"a sharp wet/dry front needs ≈ {PPC_FRONT} (there the stream is off by {_pc_span(*front)})"]
           if front else []))
    fields, fine = _grid_fields(grid), _grid_fine(grid)
    grid_rule = "; ".join(
        ([f"{GRID_RULED} cells across a front: u_eq, u_rms, φ within {_pc(fields[0])} (the reference's noise: "
          f"{_pc(fields[1])})"] if fields else [])
        + (["σ̂, k within " + ", ".join(f"{_pc(worst)} at {a:g}" for a, worst in fine)] if fine else []))
    return [["`every N`", every_buys, every_rule],
            ["parcels per cell", "cost ∝ parcels", ppc_rule or DASH],
            ["grid", "fewer cells do not save fix time (it is per parcel); they save CFD time", grid_rule or DASH]]


#: the blocks of speed-accuracy.md's every-N, parcels-per-cell and grid parts: the note's blocks they show
OVERVIEW = {"speed-knobs-run": ["knobs-run"],
            "speed-knobs-every": ["knobs-every-setup", "knobs-every-table", "knobs-every-cost"],
            "speed-knobs-every-errors": ["knobs-every-errors"],
            "speed-knobs-ppc": ["knobs-ppc-setup", "knobs-ppc-table"],
            "speed-knobs-ppc-errors": ["knobs-ppc-errors"],
            "speed-knobs-grid": ["knobs-grid-setup", "knobs-grid-table"],
            "speed-knobs-grid-errors": ["knobs-grid-errors"]}


def render(report: Path = REPORT, results: Path | None = None, overview: Path = SPEED_ACCURACY) -> None:
    """The numbers of ``report`` and of its part of ``overview`` from the results (default: the committed
    ``accuracy_knobs.json``): every ``knobs-*`` block of the note (provenance, tables, the values the rules
    and limits quote), the ``speed-knobs-*`` blocks of the overview (`OVERVIEW`: made of the note's) and the
    overview's summary table (`render_summary`).

    Parameters
    ----------
    report
        The Markdown note holding the ``knobs-*`` blocks.
    results
        The results file to render.
    overview
        The Markdown report holding the ``speed-knobs-*`` blocks and the summary (speed-accuracy.md).
    """
    r = json.loads((results or COMMITTED / "accuracy_knobs.json").read_text())
    box, stream = _knob(r, "every", "relaxation box"), _knob(r, "every", "wet stream")
    box_ppc, stream_ppc = _knob(r, "parcels per cell", "relaxation box"), _knob(r, "parcels per cell", "wet stream")
    grid = _knob(r, "grid", "wet stream")
    note = {
        "knobs-run": block_run(r),
        "knobs-every-setup": block_every_setup(box, stream),
        "knobs-every-table": block_every_table(box, stream),
        "knobs-every-cost": block_every_cost(box, stream),
        "knobs-every-errors": block_every_errors(box, stream),
        "knobs-ppc-setup": block_ppc_setup(r, box_ppc, stream_ppc),
        "knobs-ppc-table": block_ppc_table(box_ppc, stream_ppc),
        "knobs-ppc-errors": block_ppc_errors(box_ppc, stream_ppc),
        "knobs-grid-setup": block_grid_setup(grid),
        "knobs-grid-table": block_grid_table(grid),
        "knobs-grid-errors": block_grid_errors(grid),
        "knobs-limits": block_limits(r, box, stream, stream_ppc, grid),
    }
    write_blocks(report, note, "knobs-")
    write_blocks(overview, from_note(note, OVERVIEW), "speed-knobs-")
    render_summary(overview, {"accuracy_knobs": results})


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer knob values, smaller scenes (~2-3 min)")
    add_output_options(p, "accuracy_knobs", out="prefix of the JSON and PNG files",
                       renders="the knobs-* blocks of validation/benchmarks/accuracy_knobs.md, the speed-knobs-* "
                               "blocks and the summary of validation/speed-accuracy.md")
    a = p.parse_args(argv)
    target = results_of(a, "accuracy_knobs")
    start = time.monotonic()
    knobs = run_all(a.quick)
    write_results(knobs, target.prefix, quick=a.quick, wall_seconds=time.monotonic() - start,
                  command=target.command("accuracy_knobs", ["--quick"] if a.quick else []))
    _log(f"wrote {target.prefix}.json and {target.prefix}_*.png in {time.monotonic() - start:.0f} s")
    if target.committed:
        render()
    return 0


if __name__ == "__main__":
    sys.exit(main())
