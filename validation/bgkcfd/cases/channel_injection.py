"""cases/channel-injection: a liquid or solid jet into a dense gas-solid channel flow (paper section 6).

A 60 x 15 x 9 cm duct; air and dry solids enter the inlet face uniformly, the
outlet is a pressure boundary, the other faces are walls. At t = 0.5 s a jet
starts at the centre of the inlet face in the flow direction: droplets of the
feed particles' radius on a very small solid core (Cases 1-4, their film
tracked by ``fix bgk/collision``) or dry particles (Case 5). LIGGGHTS carries
the parcels (no contacts), bgkParcelFoam the gas, two-way.

Runs (one coupled run each, in ``output/<grid>-case<N>``): the five cases of
Table 1 on a grid of ``GRIDS``: ``coarse`` (the default, minutes each on 2
cores), ``paper`` (40 x 15 x 9 cells), ``fine`` (75 x 25 x 15, the paper's
resolution check) and ``smoke`` (``--quick``: a reduced coarse run of Cases 1
and 5 for CI).

Measured, after the flow is established (snapshots from ``average_from``):
time-averaged profiles along the jet centreline of the mean liquid velocity,
u_eq, u_rms, tau_coll and sigma-hat (Eq. 62); the liquid bookkeeping
(injected = in the domain + left through the outlet); a slice of the particle
field through the jet axis (two panels: speed, and the x-velocity about the feed's);
on the axis, the fix's theta_p beside the CFD's kernel-smoothed thetaParcels and
the cell-to-cell (odd-even) pattern of their time means, with what makes it
(``axis_pattern``, ``bgkcfd._channel_pattern``).

Command line (other grids than the default; results in ``output/results``, or
``results/`` with ``--write-results``)::

    bgkcfd run-case cases/channel-injection --grid paper --cases 1
    python -m bgkcfd.cases.channel_injection cases/channel-injection --grid paper --cases 1
"""

from __future__ import annotations

import json
import math
import re
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._channel import (Column, centreline_profiles, column_snapshots, decreasing, equilibrium_distance,
                        liquid_balance, monotone_toward, noise_profiles, parcel_balance, read_thermo_runs,
                        render_slice, subcell_profiles)
from .._channel_pattern import axis_pattern
from .._channel_report import REPORT as CHANNEL_REPORT, RESULTS as CHANNEL_RESULTS, SPEED_ACCURACY
from .._channel_report import block_parcels_noise, render_channel_report
from .._coupled import run_coupled
from .._machine import provenance
from .._profile_fits import decay_length, decay_to_plateau
from .._report import replace_block
from ._common import (TEMPLATE_IGNORE, CaseInfo, CaseOptionError, RunOptions, cfd_clock_time, checkpoint_reached,
                      function_object_rows, load_scene, previous_results, require_run, results_dir)

# the scene, its cases and grids: cases/channel-injection/scene.toml (docs/cases.md section 1)
SCENE = load_scene("channel-injection")
LENGTH = SCENE["scene"]["length"]                 # duct: x (flow), y (height), z (width) [m]
RHO_S, RHO_L = SCENE["scene"]["solid_density"], SCENE["scene"]["liquid_density"]  # [kg/m^3]
GAS_SUPERFICIAL = SCENE["scene"]["gas_superficial"]  # gas volume flux at the inlet [m/s]
K_S, K_L = SCENE["model"]["k_solid"], SCENE["model"]["k_liquid"]
R_RATIO, CLOSEPACK = SCENE["model"]["k_ratio"], SCENE["model"]["closepack"]
T_JET = SCENE["scene"]["jet_start"]               # s
CORE_RADIUS_RATIO = SCENE["scene"]["core_radius_ratio"]  # droplet core radius / droplet radius
OUTLET_MARGIN = SCENE["scene"]["outlet_margin"]   # DEM box beyond the outlet: parcels there are deleted [m]
INLET_MARGIN = SCENE["scene"]["inlet_margin"]     # DEM box behind the inlet [m]
WALL_RANGE = SCENE["scene"]["wall_range"]         # range of the harmonic side walls [m]
AXIS_FAR_FIELD = 0.30  # the far field of the axis pattern (axis_pattern): the centreline cells from here on [m]


@dataclass(frozen=True)
class Case:
    """One row of Table 1."""

    number: int
    injected: str          # "liquid" or "solid"
    radius: float          # particle (and droplet) radius [m]
    feed_fraction: float   # theta_p of the feed
    jet_speed: float       # [m/s]
    jet_mass_flow: float   # [kg/s]
    flux_ratio: float      # jet mass flux / bulk solid mass flux
    packing: bool = False  # particle stress (PACKING) in bgkParcelFoam

    @property
    def feed_speed(self) -> float:
        """Solids (and interstitial gas) speed of the feed: gas superficial 1 m/s over 1 - theta."""
        return GAS_SUPERFICIAL / (1.0 - self.feed_fraction)

    @property
    def bulk_mass_flux(self) -> float:
        """Solid mass flux of the feed [kg/m^2/s]."""
        return self.feed_fraction * RHO_S * self.feed_speed

    @property
    def nozzle_area(self) -> float:
        """Area that carries the jet's mass flow at flux_ratio x the bulk solid mass flux [m^2]."""
        return self.jet_mass_flow / (self.flux_ratio * self.bulk_mass_flux)

    @property
    def jet_fraction(self) -> float:
        """Volume fraction of the jet at the nozzle (its mass flux over density x speed)."""
        return self.flux_ratio * self.bulk_mass_flux / (RHO_L * self.jet_speed)


CASES: dict[int, Case] = {int(n): Case(int(n), **row) for n, row in SCENE["cases"].items()}


# Particle stress for a case whose jet decelerates into a feed near close pack (scene.toml [packing]: the
# coefficients and why), as bgkParcelFoam's couplingProperties entries
_PACKING_COEFFS = {"alphaPacked": CLOSEPACK, **SCENE["packing"]}
PACKING = ("packingModel        HarrisCrighton;\nHarrisCrightonCoeffs\n{\n"
           + "".join(f"    {key:<15} {value!r};\n" for key, value in _PACKING_COEFFS.items()) + "}\n")


@dataclass(frozen=True)
class Grid:
    """Mesh, time steps, parcel weights and schedule of one resolution."""

    name: str
    cells: tuple[int, int, int]
    dem_dt: float            # [s]
    interval: int            # DEM steps per coupling window = per CFD step
    parcels_per_cell: float  # bulk parcels per cell at the feed fraction (sets N_p of the feed)
    jet_parcel_rate: float   # jet parcels per second (sets N_p of the jet)
    end: float               # [s]
    average_from: float      # [s]
    chunk_windows: int       # windows per LIGGGHTS run between two outlet deletions
    checkpoint_chunks: int   # chunks between two checkpoints (CFD write + DEM restart file)
    dump_every: int          # windows between two centreline snapshots
    slice_every: int         # windows between two slice snapshots
    cases: tuple[int, ...] = (1, 2, 3, 4, 5)
    jet_start: float = T_JET  # [s]
    lag: int = 0             # fix cfd/coupling lag (coupled.toml coupling.lag)
    smoothing: float = 0.9   # radius of the volume-fraction kernel / the smallest cell size
    divisions: int = 3       # sub-cubes per axis of the volume-fraction kernel (divided model's nDivisions)
    kernel: str = "divided"  # bgkParcelFoam's voidFractionModel: divided, or boxOverlap (exact cube overlap)
    collision_rates: tuple[float, float] = (K_S, K_L)  # K_S, K_L of fix bgk/collision (Eq. 61)

    @property
    def cfd_dt(self) -> float:
        return self.dem_dt * self.interval

    def check_schedule(self) -> None:
        """Raise ValueError unless the end is a whole number of checkpoints and a window at least 2 DEM steps.

        (Checkpoints fall on chunk ends; insertions half way through a window are never at an exchange step
        nor at a chunk end.)
        """
        n = self.end / (self.chunk_windows * self.cfd_dt)
        if abs(n - round(n)) > 1e-9 * n or round(n) % self.checkpoint_chunks:
            raise ValueError(f"grid {self.name}: end {self.end} s = {n:.6g} chunks of {self.chunk_windows} windows: "
                             f"expected a whole number of checkpoints of {self.checkpoint_chunks} chunks")
        if self.interval < 2:
            raise ValueError(f"grid {self.name}: interval {self.interval}: expected at least 2 DEM steps per window "
                             "(insertions are half way between two exchanges)")

    @property
    def checkpoint_time(self) -> float:
        """Simulated time between two checkpoints [s]."""
        return round(self.checkpoint_chunks * self.chunk_windows * self.cfd_dt, 12)

    @property
    def smoothing_length(self) -> float:
        """Radius of the volume-fraction kernel of bgkParcelFoam's divided model [m]: ``smoothing`` x the
        smallest cell."""
        return round(self.smoothing * min(a / n for a, n in zip(LENGTH, self.cells)), 6)


GRIDS: dict[str, Grid] = {name: Grid(name, **fields) for name, fields in SCENE["grids"].items()}

# The noise floor (``--grid noise``, scene.toml [noise]): the Case 1 feed alone on the paper grid at several
# parcels per cell (feed<N>), its variants at 25 per cell, every count with the boxOverlap kernel
# (feed<N>-box), and Case 1 with its jet at several counts (jet<N>-box), in that order.
NOISE_PARCELS_PER_CELL = SCENE["noise"]["parcels_per_cell"]
NOISE_GRIDS: dict[str, Grid] = {f"feed{n}": Grid(f"feed{n}", parcels_per_cell=float(n), **SCENE["noise"]["grid"])
                                for n in NOISE_PARCELS_PER_CELL}
for _name, _change in SCENE["noise"]["variants"].items():
    _change = dict(_change)
    NOISE_GRIDS[_name] = replace(NOISE_GRIDS[_change.pop("of")], name=_name, **_change)
for _n in NOISE_PARCELS_PER_CELL:
    NOISE_GRIDS[f"feed{_n}-box"] = replace(NOISE_GRIDS[f"feed{_n}"], name=f"feed{_n}-box",
                                           kernel=SCENE["noise"]["box_kernel"])
# Case 1 with its jet (jet<N>-box), the jet's parcel rate in proportion to the feed's parcels per cell
JET_NOISE = SCENE["noise"]["jet"]
for _n in JET_NOISE["parcels_per_cell"]:
    _rate = JET_NOISE["grid"]["jet_parcel_rate"] * _n / JET_NOISE["reference_parcels_per_cell"]
    NOISE_GRIDS[f"jet{_n}-box"] = Grid(f"jet{_n}-box", parcels_per_cell=float(_n),
                                       **{**JET_NOISE["grid"], "jet_parcel_rate": _rate})


def parcel_setup(case: Case, grid: Grid) -> dict[str, float]:
    """Parcel weights, insertion rates, nozzle and jet data of a case on a grid (all SI)."""
    r = case.radius
    vp = 4.0 / 3.0 * math.pi * r**3
    cell_volume = float(np.prod(np.array(LENGTH) / np.array(grid.cells)))
    n_bulk = case.feed_fraction * cell_volume / vp / grid.parcels_per_cell
    inlet = (LENGTH[1] - 2 * WALL_RANGE) * (LENGTH[2] - 2 * WALL_RANGE)  # the feed avoids the walls' range
    rate_bulk = case.bulk_mass_flux * inlet / (RHO_S * vp * n_bulk)
    if case.injected == "liquid":
        v_core = CORE_RADIUS_RATIO**3 * vp
        m_core, m_film = RHO_S * v_core, RHO_L * (vp - v_core)
    else:
        m_core, m_film = RHO_S * vp, 0.0
    m_jet = m_core + m_film
    n_jet = case.jet_mass_flow / (m_jet * grid.jet_parcel_rate)
    side = math.sqrt(case.nozzle_area)
    return {"particle_volume": vp, "parcel_count_bulk": n_bulk, "parcel_rate_bulk": rate_bulk,
            "parcel_count_jet": n_jet, "parcel_rate_jet": grid.jet_parcel_rate, "jet_core_mass": m_core,
            "jet_film_mass": m_film, "jet_particle_mass": m_jet, "liquid_per_jet_parcel": n_jet * m_film,
            "nozzle_side": side, "nozzle_area": case.nozzle_area, "jet_fraction": case.jet_fraction,
            "jet_template_density": m_core / vp, "feed_speed": case.feed_speed,
            "bulk_mass_flux": case.bulk_mass_flux, "bulk_mass_flow": case.bulk_mass_flux * inlet}


def dem_variables(case: Case, grid: Grid) -> dict[str, float]:
    """The -var values of dem/in.dem for a case on a grid."""
    p = parcel_setup(case, grid)
    grid.check_schedule()
    lx, ly, lz = LENGTH
    nx, ny, nz = grid.cells
    dy, dz = ly / ny, lz / nz
    yc, zc, h = 0.5 * ly, 0.5 * lz, 0.5 * p["nozzle_side"]
    window = grid.interval * grid.dem_dt
    # harmonic side walls: omega dt = 1 for the feed particle's mass (velocity Verlet is stable
    # below 2); range 0.5 mm: parcels up to omega * range (2.5 m/s at dt = 2e-4 s) are reflected
    omega = 1.0 / grid.dem_dt
    wall_k = 0.5 * RHO_S * p["particle_volume"] * omega**2
    return dict(
        lx=lx, ly=ly, lz=lz, xlo=-INLET_MARGIN, xhi=lx + OUTLET_MARGIN, blo=-0.001, byhi=ly + 0.001, bzhi=lz + 0.001,
        dx0=-INLET_MARGIN - 1.0, dx1=lx + OUTLET_MARGIN + 1.0, skin=0.005, sortbin=0.01,
        r=case.radius, rhos=RHO_S, rhol=RHO_L,
        npb=p["parcel_count_bulk"], rateb=p["parcel_rate_bulk"], us=case.feed_speed,
        slabb=case.feed_speed * window, iy0=WALL_RANGE, iy1=ly - WALL_RANGE, iz0=WALL_RANGE, iz1=lz - WALL_RANGE,
        npj=p["parcel_count_jet"], ratej=p["parcel_rate_jet"], uj=case.jet_speed, slabj=case.jet_speed * window,
        rhojt=p["jet_template_density"], mfilm=p["jet_film_mass"],
        ny0=yc - h, ny1=yc + h, nz0=zc - h, nz1=zc + h,
        ks=grid.collision_rates[0], kl=grid.collision_rates[1], rr=R_RATIO, closepack=CLOSEPACK, wallk=wall_k, wallrc=WALL_RANGE,
        # insertion every window, half way between two exchanges (see dem/in.dem and README, "Insertion")
        insevery=grid.interval, insstart=grid.interval // 2,
        jetstart=round(grid.jet_start / grid.dem_dt) + grid.interval // 2,
        chunk=grid.chunk_windows * grid.interval,
        dumpevery=grid.dump_every * grid.interval, sliceevery=grid.slice_every * grid.interval,
        # centreline column with a 3 mm margin (the fix's cell is that of the last exchange)
        cy0=yc - 0.5 * dy - 0.003, cy1=yc + 0.5 * dy + 0.003, cz0=zc - 0.5 * dz - 0.003, cz1=zc + 0.5 * dz + 0.003,
        sz0=zc - 0.002, sz1=zc + 0.002,
    )


def write_run(case_dir: Path, run_dir: Path, case: Case, grid: Grid) -> None:
    """One copy of the templates for a case on a grid: mesh, controlDict, inlet, coupled.toml."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    shutil.copytree(case_dir, run_dir, ignore=TEMPLATE_IGNORE)
    cfd = run_dir / "cfd"
    (lx, ly, lz), (nx, ny, nz) = LENGTH, grid.cells
    (cfd / "system" / "blockMeshDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }\n"
        f"vertices ((0 0 0) ({lx} 0 0) ({lx} {ly} 0) (0 {ly} 0) (0 0 {lz}) ({lx} 0 {lz}) ({lx} {ly} {lz}) (0 {ly} {lz}));\n"
        f"blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));\n"
        "boundary (\n  inlet { type patch; faces ((0 4 7 3)); }\n  outlet { type patch; faces ((1 2 6 5)); }\n"
        "  walls { type wall; faces ((0 1 5 4) (3 7 6 2) (0 3 2 1) (4 5 6 7)); }\n);\n")
    (cfd / "system" / "controlDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"
        "application bgkParcelFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {grid.end};\ndeltaT {grid.cfd_dt!r};\nwriteControl runTime;\nwriteInterval {grid.checkpoint_time!r};\n"
        "purgeWrite 0;\nwriteFormat ascii;\nwritePrecision 10;\nwriteCompression off;\ntimeFormat general;\n"
        "timePrecision 6;\nrunTimeModifiable false;\nadjustTimeStep no;\n")
    props = cfd / "constant" / "couplingProperties"
    text = props.read_text()
    for placeholder in ("SMOOTHING_LENGTH", "PACKING_MODEL"):
        if text.count(placeholder) != 1:
            raise ValueError(f"{props}: placeholder {placeholder} found {text.count(placeholder)} times: expected once")
    text, n = re.subn(r"(?m)^(\s*nDivisions\s+)\d+;", rf"\g<1>{grid.divisions};", text)
    if n != 1:
        raise ValueError(f"{props}: {n} nDivisions entries: expected one")
    if grid.kernel == "boxOverlap":
        # the cube of the kernel sphere's volume: half side R (pi/6)^(1/3)
        text, n = re.subn(r"(?m)^voidFractionModel\s+divided;", "voidFractionModel   boxOverlap;\n\nboxOverlapCoeffs\n"
                          "{\n    radiusFactor    1;\n    smoothingLength "
                          f"{grid.smoothing_length * (math.pi / 6) ** (1 / 3)!r};\n}}", text)
        if n != 1:
            raise ValueError(f"{props}: {n} 'voidFractionModel divided' entries: expected one")
    elif grid.kernel != "divided":
        raise ValueError(f"grid {grid.name}: kernel {grid.kernel!r}: expected divided or boxOverlap")
    props.write_text(text.replace("SMOOTHING_LENGTH", repr(grid.smoothing_length)).replace(
        "PACKING_MODEL", PACKING if case.packing else "packingModel        none;"))
    u_file = cfd / "0" / "U"
    u_file.write_text(u_file.read_text().replace("U_INLET", repr(case.feed_speed)))
    variables = dem_variables(case, grid)
    toml = (run_dir / "coupled.toml").read_text()
    toml = toml.replace("[dem]\n", "[dem]\nvariables = { %s }\n" % ", ".join(
        f"{k} = {v!r}" for k, v in variables.items()))
    toml = re.sub(r"timestep = .*", f"timestep = {grid.dem_dt!r}", toml)
    toml = re.sub(r"interval = .*", f"interval = {grid.interval}\nlag = {grid.lag}", toml)
    (run_dir / "coupled.toml").write_text(toml)


def gas_force_series(cfd: Path) -> tuple[np.ndarray, np.ndarray]:
    """Time and streamwise force of the parcels on the gas [N], one value per CFD step (``coupling.dat`` of
    bgkParcelFoam, over the run and those it restarted from)."""
    rows = function_object_rows(cfd / "postProcessing" / "bgkParcelCoupling", "coupling.dat")
    return rows[:, 0], rows[:, 5]  # time nParcels nOutside nLimited solidVolume F_gas(3) ...


def force_steadiness(t: np.ndarray, fx: np.ndarray, *, t_from: float, t_to: float = math.inf,
                     source: str = "coupling.dat") -> dict[str, float]:
    """Mean and standard deviation [N] of the force ``fx`` at the times ``t`` in (``t_from``, ``t_to``], and the
    lag-1 autocorrelation of its fluctuations: about 0 for parcel noise, close to -1 when the force alternates
    from step to step (as it does when the inflow changes from one window to the next, e.g. with an insertion
    every second window)."""
    f = fx[(t > t_from + 1e-12) & (t <= t_to + 1e-12)]
    if f.size < 3:
        raise ValueError(f"{source}: {f.size} CFD steps in ({t_from}, {t_to}] s: expected at least 3")
    d = f - f.mean()
    var = float(np.dot(d, d))
    return {"from": t_from, "steps": int(f.size), "mean_x": float(f.mean()), "std_x": float(f.std()),
            "lag1_autocorrelation": float(np.dot(d[1:], d[:-1]) / var) if var > 0 else 0.0}


def gas_force_steadiness(cfd: Path, *, t_from: float, t_to: float = math.inf) -> dict[str, float]:
    """`force_steadiness` of a run's force on the gas (`gas_force_series`) in (``t_from``, ``t_to``]."""
    return force_steadiness(*gas_force_series(cfd), t_from=t_from, t_to=t_to, source=str(cfd))


def analyse(run_dir: Path, case: Case, grid: Grid) -> dict[str, Any]:
    """Profiles, invariants and derived numbers of a finished run."""
    setup = parcel_setup(case, grid)
    column = Column(grid.cells, LENGTH)
    dem = run_dir / "dem"
    snaps = column_snapshots(dem, dt=grid.dem_dt, t_from=grid.average_from)
    prof = centreline_profiles(dem, column, dt=grid.dem_dt, t_from=grid.average_from, rho_s=RHO_S, rho_l=RHO_L,
                               snapshots=snaps)
    velocity = "u_liquid" if case.injected == "liquid" else "u_jet"
    res: dict[str, Any] = {"case": asdict(case), "grid": {**asdict(grid), "cfd_dt": grid.cfd_dt,
                                                          "smoothing_length": grid.smoothing_length},
                           "setup": setup, "profiles": prof, "jet_velocity_profile": velocity}
    # the cells that held jet parcels in >= 90 % of the snapshots (all of them once the flow is
    # established; liquid alone is no sign: the collision step spreads 1e-30 kg films ahead of the jet)
    reached = np.array(prof["u_jet"]["samples"]) >= 0.9 * len(prof["times"])
    res["jet_reached_cells"] = int(reached.sum())

    def sel(q: str, key: str = "mean") -> list[float | None]:
        return [v for v, ok in zip(prof[q][key], reached) if ok]

    u, ueq = sel(velocity), sel("u_eq")
    res["approach_to_u_eq"] = monotone_toward(u, sel(velocity, "sem"), ueq)
    gap0 = case.jet_speed - case.feed_speed
    res["equilibrium_distance"] = equilibrium_distance([x for x, ok in zip(prof["x"], reached) if ok], u, ueq,
                                                       gap0=gap0)
    res["equilibrium_criterion"] = "first cell centre where u_jet - u_eq < 0.05 (U_jet - u_feed)"
    # grid-independent measures of the approach: fitted decay lengths, on the cells and on slabs of a
    # quarter cell near the inlet (the parcels' own positions)
    sub = subcell_profiles(dem, column, dt=grid.dem_dt, t_from=grid.average_from, snapshots=snaps)
    res["subcell"] = sub
    gap_sem = [None if a is None or b is None else math.hypot(a, b) for a, b in zip(sel(velocity, "sem"),
                                                                                  sel("u_eq", "sem"))]
    x_reached = [x for x, ok in zip(prof["x"], reached) if ok]
    res["decay"] = {"gap_cells": decay_length(x_reached, u, gap_sem, target=ueq),
                    "gap_subcell": decay_length(sub["x"], sub["gap"]["mean"], sub["gap"]["sem"])}
    if case.injected == "liquid":
        res["decay"]["liquid_share_cells"] = decay_to_plateau(x_reached, sel("jet_liquid_fraction"),
                                                              sel("jet_liquid_fraction", "sem"), x_max=0.3)
    if case.injected == "liquid":
        res["sigma_hat_decrease"] = decreasing(sel("sigma_hat"), sel("sigma_hat", "sem"))
        res["jet_liquid_fraction_decrease"] = decreasing(sel("jet_liquid_fraction"), sel("jet_liquid_fraction", "sem"))
        res["liquid_balance"] = liquid_balance(dem / "log.liggghts",
                                               liquid_per_jet_parcel=setup["liquid_per_jet_parcel"])
    th = read_thermo_runs(dem / "log.liggghts")
    last = th[-1]
    res["jet_mass_flow_measured"] = (float(last["insj[1]"][-1]) * setup["parcel_count_jet"] * setup["jet_particle_mass"]
                                     / (float(last["Time"][-1]) - grid.jet_start))
    # the inlet's reflecting wall: momentum it gave the particles [kg m/s], all of it and in the averaging window
    # (None: a run of an input without the wall; with no parcel missing, the wall would not have acted)
    if all("inlet[1]" in b for b in th):
        t_thermo = np.concatenate([b["Time"] for b in th])
        inlet = np.concatenate([b["inlet[1]"] for b in th])
        res["inlet_wall"] = {"momentum_x": float(inlet[-1]),
                             "mean_force_x_averaged": float((inlet[-1] - np.interp(grid.average_from, t_thermo, inlet))
                                                            / (t_thermo[-1] - grid.average_from))}
    else:
        res["inlet_wall"] = None
    res["parcels_final"] = int(last["Atoms"][-1])
    res["jet_parcels_inserted"] = int(last["insj[1]"][-1])
    res["bulk_parcels_inserted"] = int(last["insb[1]"][-1])
    res["outside_mesh_max"] = int(max(float(b["cfd[10]"].max()) for b in th if "cfd[10]" in b))
    res["parcel_balance"] = parcel_balance(dem / "log.liggghts")
    res["gas_force"] = gas_force_steadiness(run_dir / "cfd", t_from=grid.average_from)
    res["history"] = {"time": [float(b["Time"][-1]) for b in th], "parcels": [float(b["Atoms"][-1]) for b in th],
                      "liquid": [float(b["liq"][-1]) for b in th]}
    # the two solid fractions on the axis (the fix's and the CFD's) and the time mean's cell-to-cell pattern
    res["axis_pattern"] = axis_pattern(snaps, column, cfd_dir=run_dir / "cfd", from_x=AXIS_FAR_FIELD,
                                       closepack=CLOSEPACK, rho_s=RHO_S, rho_l=RHO_L)
    return res


def run_one(case_dir: Path, res_dir: Path, case: Case, grid: Grid, *, quiet: bool = False,
            analyse_only: bool = False, restart: bool = False, dem_ranks: int | None = None,
            cfd_ranks: int | None = None, previous: Path | None = None) -> dict[str, Any]:
    """Write, run and analyse one case on one grid; render its slice.

    With ``analyse_only`` the run in ``output/`` is analysed again (its wall
    time is taken from the previous results JSON ``previous``). With ``restart`` the run in
    ``output/`` continues from its latest checkpoint; its wall time is then
    the sum of the CFD logs' clock times over all its parts. ``dem_ranks``,
    ``cfd_ranks``: MPI ranks of each code (default: coupled.toml's).
    """
    name = f"{grid.name}-case{case.number}"
    run_dir = case_dir / "output" / name
    if analyse_only:
        wall = json.loads(previous.read_text())["wall_time"] if previous is not None else float("nan")
    elif restart:
        run_coupled(run_dir, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, progress=None if quiet else sys.stderr,
                    restart=True)
        wall = cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam")
    else:
        write_run(case_dir, run_dir, case, grid)
        start = time.monotonic()
        run_coupled(run_dir, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, progress=None if quiet else sys.stderr)
        wall = time.monotonic() - start
    res = analyse(run_dir, case, grid)
    res["wall_time"] = wall
    res["run_dir"] = str(run_dir.relative_to(case_dir))
    slices = sorted((run_dir / "dem").glob("slice.*.txt"), key=lambda p: int(p.name.split(".")[1]))
    png = res_dir / f"slice-{name}.png"
    res["slice_picture"] = png.name
    res["slice_time"] = int(slices[-1].name.split(".")[1]) * grid.dem_dt
    res["slice_panels"] = ["speed", "x-velocity less the feed speed"]  # what render_slice draws
    res["slice_parcels"] = render_slice(
        slices[-1], png, length=LENGTH, vmax=case.jet_speed, feed_speed=case.feed_speed,
        title=f"Case {case.number} ({case.injected} jet), {grid.name} grid {grid.cells}, "
              f"t = {res['slice_time']:.2f} s, slice |z - 4.5 cm| < 2 mm")
    return res


# centreline profiles a noise run keeps: the collision statistics, and what the collisions set in the jet's
# runs (the droplets' liquid share, sigma-hat, the film mass, the jet's velocity), whose far-field convergence
# with parcels per cell the report sets beside tau_coll's
NOISE_PROFILES = ("u_rms", "tau_coll", "u_eq", "theta_p", "parcels", "u_jet", "jet_liquid_fraction", "sigma_hat",
                  "film_mass")


def run_noise(case_dir: Path, res_dir: Path, *, quiet: bool = False, analyse_only: bool = False,
              restart: bool = False, dem_ranks: int | None = None, cfd_ranks: int | None = None,
              command: str, names: list[str] | None = None) -> dict[str, Any]:
    """The runs of ``NOISE_GRIDS`` (``--grid noise``, or one of them by name: the feed alone, and Case 1 with its
    jet): centreline u_rms, tau_coll and what makes the spread, against the feed's parcels per cell;
    ``noise-floor.json`` and ``noise-floor.png``.

    ``names``: the runs to make (default: all). The results of the others already in ``noise-floor.json``
    are kept if their grid is still the one ``NOISE_GRIDS`` defines (each run records its own provenance),
    so the runs can be made one at a time. A finished run in ``output/`` is analysed again rather than
    rerun; with ``restart`` an unfinished one continues from its latest checkpoint; with ``analyse_only``
    the runs in ``output/`` are analysed again.
    """
    case = CASES[1]
    path = res_dir / "noise-floor.json"
    before = json.loads(path.read_text())["runs"] if path.exists() else {}

    def grid_record(grid: Grid) -> dict[str, Any]:
        record = {**asdict(grid), "cfd_dt": grid.cfd_dt, "smoothing_length": grid.smoothing_length}
        for key, default in (("divisions", 3), ("kernel", "divided")):
            if record[key] == default:    # the records of the runs made before the field existed
                del record[key]
        return json.loads(json.dumps(record))

    runs = {n: r for n, r in before.items() if n in NOISE_GRIDS and r.get("grid") == grid_record(NOISE_GRIDS[n])}
    todo = [n for n in NOISE_GRIDS if names is None or n in names]
    if analyse_only:
        todo = [n for n in todo if (case_dir / "output" / f"{n}-case1").is_dir()]
        if not todo:
            require_run(case_dir / "output" / f"{(names or list(NOISE_GRIDS))[0]}-case1", "--analyse-only")
    for name in todo:
        grid = NOISE_GRIDS[name]
        run_dir = case_dir / "output" / f"{name}-case1"
        made = runs.get(name, {})
        if analyse_only:
            wall = made.get("wall_time", cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam"))
        elif checkpoint_reached(run_dir, grid.end):
            wall = cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam")
        elif restart and (run_dir / "coupled.toml").exists():
            run_coupled(run_dir, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, progress=None if quiet else sys.stderr,
                        restart=True)
            wall = cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam")
        else:
            write_run(case_dir, run_dir, case, grid)
            # what made the run, kept with it: a later --analyse-only records it rather than itself
            (run_dir / "provenance.json").write_text(json.dumps(provenance(command), indent=1))
            run_coupled(run_dir, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, progress=None if quiet else sys.stderr)
            wall = cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam")
        column = Column(grid.cells, LENGTH)
        snaps = column_snapshots(run_dir / "dem", dt=grid.dem_dt, t_from=grid.average_from)
        prof = centreline_profiles(run_dir / "dem", column, dt=grid.dem_dt, t_from=grid.average_from,
                                   rho_s=RHO_S, rho_l=RHO_L, snapshots=snaps)
        kept = run_dir / "provenance.json"
        record = (json.loads(kept.read_text()) if kept.is_file() else
                  {k: made[k] for k in ("command", "commit", "dirty", "machine", "load_average") if k in made})
        runs[name] = {
            "parcels_per_cell": grid.parcels_per_cell, "grid": grid_record(grid),
            "setup": parcel_setup(case, grid), "wall_time": wall,
            "profiles": {q: prof[q] for q in NOISE_PROFILES},
            "x": prof["x"], "snapshots": len(prof["times"]),
            "spread": noise_profiles(run_dir / "dem", column, dt=grid.dem_dt, t_from=grid.average_from,
                                     snapshots=snaps),
            # what made the run (none recorded: older run folders) and what analysed it
            **record, "analysed_by": provenance(command)}
        out = {"case": "channel-injection", "study": "noise floor", "feed": asdict(case), **provenance(command),
               "runs": {n: runs[n] for n in NOISE_GRIDS if n in runs}}
        path.write_text(json.dumps(out, indent=1))
    return json.loads(path.read_text())


CASE = CaseInfo(
    name="channel-injection",
    summary="the paper's section 6: a liquid or solid jet into a dense gas-solid channel flow, Cases 1-5 (coupled)",
    variants=("coarse", "paper", "fine", "noise", *NOISE_GRIDS), default=("coarse",), one_variant=True,
    required=("coupled.toml", "dem/in.dem", "cfd/0/U", "cfd/constant/couplingProperties", "cfd/system/fvSchemes"))


def run(case_dir: Path, *, quick: bool = False, grid: str | None = None, cases: list[int] | None = None,
        quiet: bool = False, command: str | None = None, analyse_only: bool = False,
        restart: bool = False, dem_ranks: int | None = None, cfd_ranks: int | None = None,
        write_results: bool = False) -> dict[str, Any]:
    """Run the cases on a grid; write results JSON per run, the merged results.json and the plots.

    Parameters
    ----------
    case_dir
        The case folder (templates; runs go to ``output/``).
    quick
        The smoke-sized runs (grid ``smoke``); results in ``quick/`` of the results folder.
    grid
        ``coarse`` (default), ``paper`` or ``fine``; ignored with ``quick``.
    cases
        Table 1 case numbers (default: the grid's).
    command
        The command recorded in the JSON (default: the ``bgkcfd run-case`` line).
    analyse_only
        Analyse the runs already in ``output/`` again (no new runs).
    restart
        Continue the runs in ``output/`` from their latest checkpoints (after
        an interruption), then analyse them.
    dem_ranks, cfd_ranks
        MPI ranks of each code (default: coupled.toml's).
    write_results
        Write into ``results/`` (the committed results) instead of ``output/results/``.
    """
    if (grid == "noise" or grid in NOISE_GRIDS) and not quick:
        if cases:
            raise CaseOptionError(f"cases/channel-injection: --cases with --grid {grid}: the noise floor runs "
                                  "Case 1 only (its feed alone, or with its jet)")
        res_dir = results_dir(case_dir, write_results)
        res_dir.mkdir(parents=True, exist_ok=True)
        (case_dir / "output").mkdir(exist_ok=True)
        res = run_noise(case_dir, res_dir, quiet=quiet, analyse_only=analyse_only, restart=restart,
                        dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, names=None if grid == "noise" else [grid],
                        command=command or f"bgkcfd run-case cases/{case_dir.name} --grid {grid}")
        plot_noise(res, res_dir / "noise-floor.png")
        if write_results and res_dir.resolve() == CHANNEL_RESULTS.resolve():
            render_channel_report(res_dir, CHANNEL_REPORT)
            replace_block(SPEED_ACCURACY, "parcels-noise", block_parcels_noise(res_dir))
        return res
    g = GRIDS["smoke" if quick else (grid or "coarse")]
    numbers = list(cases or g.cases)
    bad = [n for n in numbers if n not in CASES]
    if bad:
        raise CaseOptionError(f"cases/channel-injection: --cases {' '.join(map(str, bad))}: expected Table 1 "
                              f"cases {', '.join(map(str, CASES))}")
    if analyse_only or restart:
        for n in numbers:
            require_run(case_dir / "output" / f"{g.name}-case{n}", "--restart" if restart else "--analyse-only")
    sub = "quick" if quick else ""
    res_dir = results_dir(case_dir, write_results) / sub
    res_dir.mkdir(parents=True, exist_ok=True)
    (case_dir / "output").mkdir(exist_ok=True)
    cmd = command or f"bgkcfd run-case cases/{case_dir.name}" + (" --quick" if quick else "")
    merged_path = res_dir / "results.json"
    merged: dict[str, Any] = {}
    for n in numbers:
        c = CASES[n]
        name = f"{g.name}-case{n}"
        previous = previous_results(case_dir, str(Path(sub) / f"{name}.json")) if analyse_only else None
        res = run_one(case_dir, res_dir, c, g, quiet=quiet, analyse_only=analyse_only, restart=restart,
                      dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, previous=previous)
        if previous is not None:  # what made the run, and what analysed it again
            made = json.loads(previous.read_text())
            res.update({k: made[k] for k in ("command", "commit", "dirty", "machine", "load_average") if k in made},
                       analysed_by=provenance(cmd))
        else:
            res.update(provenance(cmd))
        (res_dir / f"{name}.json").write_text(json.dumps(res, indent=1))
        # read again: runs on other grids may have finished meanwhile (drivers run side by side)
        merged = json.loads(merged_path.read_text()) if merged_path.exists() else {}
        merged.setdefault("runs", {})
        merged.update({"case": "channel-injection", "quick": quick, **provenance(cmd)})
        merged["runs"][name] = res
        merged["variants"] = {name: summary(r) for name, r in merged["runs"].items()}
        merged_path.write_text(json.dumps(merged, indent=1))
        plot_all(merged, res_dir)
    # the report is rendered from the committed results, and only from the repository's own
    if write_results and results_dir(case_dir, True).resolve() == CHANNEL_RESULTS.resolve():
        render_channel_report(results_dir(case_dir, True), CHANNEL_REPORT)
    return merged


def run_case(case_dir: Path, opts: RunOptions) -> dict[str, Any]:
    """`run` with the options of ``bgkcfd run-case`` (the variant is the grid)."""
    return run(case_dir, quick=opts.quick, grid=opts.variants[0] if opts.variants else None,
               cases=list(opts.cases) or None, quiet=opts.quiet, command=opts.command,
               analyse_only=opts.analyse_only, restart=opts.restart, dem_ranks=opts.dem_ranks,
               cfd_ranks=opts.cfd_ranks, write_results=opts.write_results)


def summary(res: dict[str, Any]) -> dict[str, float]:
    """The few numbers printed by ``bgkcfd run-case`` (keys ending in _error, _rate ...)."""
    out = {"approach_violations_error": float(res["approach_to_u_eq"]["violations"]),
           "u_eq_fix_error": res["profiles"]["u_eq_fix_max_error"]}
    if "parcel_balance" in res:  # runs analysed before the parcels were counted lack it
        out["parcels_missing_error"] = float(res["parcel_balance"]["max_missing"])
    if "liquid_balance" in res:
        out["liquid_balance_relative_error"] = res["liquid_balance"]["max_relative_error"]
        out["sigma_hat_violations_error"] = float(res["sigma_hat_decrease"]["violations"])
    return out


def plot_all(merged: dict[str, Any], res_dir: Path) -> None:
    """Per grid: velocity (Figs. 3, 5, 7), tau_coll (4, 6), sigma_hat (8), jet_liquid, history; grids-case<N>."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = merged["runs"]
    by_grid: dict[str, list[str]] = {}
    for name in runs:
        by_grid.setdefault(name.split("-case")[0], []).append(name)
    for gname, names in by_grid.items():
        names.sort(key=lambda s: int(s.split("case")[1]))
        _plot_velocity(plt, runs, names, res_dir / f"velocity-{gname}.png")
        _plot_family(plt, runs, names, "tau_coll", "tau_coll [s]", res_dir / f"tau_coll-{gname}.png", log=True)
        liquid = [n for n in names if runs[n]["case"]["injected"] == "liquid"]
        if liquid:
            _plot_family(plt, runs, liquid, "sigma_hat", "sigma-hat (Eq. 62)", res_dir / f"sigma_hat-{gname}.png",
                         log=True)
            _plot_family(plt, runs, liquid, "jet_liquid_fraction", "share of the liquid still on droplets",
                         res_dir / f"jet_liquid-{gname}.png", log=False)
        _plot_history(plt, runs, names, res_dir / f"history-{gname}.png")
    # resolution: the same case on every grid that ran it
    for n in sorted({r["case"]["number"] for r in runs.values()}):
        names = [name for name in runs if runs[name]["case"]["number"] == n]
        if len(names) > 1:
            _plot_grids(plt, runs, names, res_dir / f"grids-case{n}.png")


def plot_noise(res: dict[str, Any], path: Path) -> None:
    """u_rms, tau_coll and the velocity variances on the centreline against parcels per cell: the feed alone,
    and (a second row, where they ran) Case 1 with its jet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [("feed only", {n: r for n, r in res["runs"].items() if not n.startswith("jet")}),
              ("Case 1 with its jet, boxOverlap", {n: r for n, r in res["runs"].items() if n.startswith("jet")})]
    groups = [(what, runs) for what, runs in groups if runs]
    fig, rows = plt.subplots(len(groups), 3, figsize=(15, 4.2 * len(groups)), squeeze=False)
    for axes, (what, runs) in zip(rows, groups):
        for name, r in runs.items():
            x = np.array(r["x"]) * 100
            plain = name in (f"feed{r['parcels_per_cell']:g}", f"jet{r['parcels_per_cell']:g}-box")
            lab = f"{r['parcels_per_cell']:g} parcels per cell" + ("" if plain else f" ({name.split('-', 1)[1]})")
            for ax, q in zip(axes[:2], ("u_rms", "tau_coll")):
                ax.errorbar(x, _arr(r["profiles"][q]["mean"]), yerr=_arr(r["profiles"][q]["sem"]), fmt="o-", ms=3,
                            capsize=2, label=lab)
            sp = r["spread"]
            line, = axes[2].plot(x, _arr(sp["parcel_variance"]["x"]), "o-", ms=3, label=f"{lab}: parcels, x")
            axes[2].plot(x, _arr(sp["gas_variance"]["x"]), "--", color=line.get_color(),
                         label=f"{lab}: gas at parcels, x")
        axes[0].set(ylabel="u_rms (Eq. 14) [m/s]", title=f"u_rms on the centreline\n{what}")
        axes[1].set(ylabel="tau_coll [s]", title=f"tau_coll on the centreline\n{what}")
        axes[2].set(ylabel="mass-weighted variance in the cell [m^2/s^2]",
                    title=f"x-velocity variance: parcels and gas seen\n{what}")
        for ax in axes:
            ax.set_yscale("log")
            ax.set(xlabel="distance from inlet [cm]", xlim=(0, LENGTH[0] * 100))
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _label(r: dict[str, Any]) -> str:
    c = r["case"]
    return (f"Case {c['number']}: {c['injected']}, r = {c['radius'] * 1e6:.0f} um, feed {c['feed_fraction']}, "
            f"U_jet {c['jet_speed']:g} m/s")


def _arr(values: list[float | None], run: dict[str, Any] | None = None) -> np.ndarray:
    """Profile as an array; with ``run``, NaN in the cells the jet did not reach (< 90 % of the snapshots)."""
    a = np.array([np.nan if v is None else v for v in values], dtype=float)
    if run is not None:
        p = run["profiles"]
        a[np.array(p["u_jet"]["samples"]) < 0.9 * len(p["times"])] = np.nan
    return a


def _plot_velocity(plt: Any, runs: dict[str, Any], names: list[str], path: Path) -> None:
    """One panel per case (three to a row): the jet's droplets' (or particles') mean velocity, the film-weighted
    liquid velocity for liquid jets and u_eq on a linear axis, u_rms on a logarithmic one beside them."""
    ncol = min(3, len(names))
    nrow = -(-len(names) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.2 * nrow), squeeze=False)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        r = runs[name]
        p, x = r["profiles"], np.array(r["profiles"]["x"]) * 100
        liquid = r["case"]["injected"] == "liquid"
        ax.errorbar(x, _arr(p["u_jet"]["mean"], r), yerr=_arr(p["u_jet"]["sem"]), fmt="o-", ms=3, capsize=2,
                    label="jet droplets' mean velocity" if liquid else "jet particles' mean velocity")
        if liquid:
            ax.errorbar(x, _arr(p["u_liquid"]["mean"], r), yerr=_arr(p["u_liquid"]["sem"]), fmt="d--", ms=3,
                        capsize=2, label="film-weighted liquid velocity")
        ax.plot(x, _arr(p["u_eq"]["mean"], r), "s-", ms=3, color="C2", label="u_eq, x (cell equilibrium)")
        ax.set(xlabel="distance from inlet [cm]", ylabel="x-velocity on the jet centreline [m/s]",
               xlim=(0, LENGTH[0] * 100), ylim=(0, None))
        ax.set_title(_label(r).replace(", r", "\nr"), fontsize=9)
        ax.grid(True, alpha=0.3)
        rms = ax.twinx()
        rms.plot(x, _arr(p["u_rms"]["mean"], r), "^:", ms=3, color="C3", label="u_rms (Eq. 14), right axis")
        rms.set_yscale("log")
        rms.set_ylabel("u_rms [m/s]", color="C3")
        rms.tick_params(axis="y", colors="C3")
        lines = ax.get_legend_handles_labels(), rms.get_legend_handles_labels()
        ax.legend(lines[0][0] + lines[1][0], lines[0][1] + lines[1][1], fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_family(plt: Any, runs: dict[str, Any], names: list[str], q: str, ylabel: str, path: Path, *,
                 log: bool) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name in names:
        r = runs[name]
        x = np.array(r["profiles"]["x"]) * 100
        ax.errorbar(x, _arr(r["profiles"][q]["mean"], r), yerr=_arr(r["profiles"][q]["sem"]), fmt="o-", ms=3,
                    capsize=2, label=_label(r))
    if log:
        ax.set_yscale("log")
    ax.set(xlabel="distance from inlet [cm]", ylabel=ylabel, xlim=(0, LENGTH[0] * 100), title=f"{q} on the jet centreline ({names[0].split('-case')[0]} grid)")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_history(plt: Any, runs: dict[str, Any], names: list[str], path: Path) -> None:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    for name in names:
        h = runs[name]["history"]
        a1.plot(h["time"], h["parcels"], label=f"Case {runs[name]['case']['number']}")
        a2.plot(h["time"], np.array(h["liquid"]) * 1e3, label=f"Case {runs[name]['case']['number']}")
    for ax in (a1, a2):
        ax.axvline(runs[names[0]]["grid"]["jet_start"], color="grey", ls=":")
        ax.axvline(runs[names[0]]["grid"]["average_from"], color="grey", ls="--")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("t [s]")
    a1.set_ylabel("parcels in the DEM box")
    a2.set_ylabel("liquid in the DEM box [g]")
    a1.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_grids(plt: Any, runs: dict[str, Any], names: list[str], path: Path) -> None:
    qs = [(runs[names[0]]["jet_velocity_profile"], "jet velocity [m/s]", False), ("u_eq", "u_eq [m/s]", False),
          ("u_rms", "u_rms [m/s]", False), ("tau_coll", "tau_coll [s]", True), ("sigma_hat", "sigma-hat", True)]
    if runs[names[0]]["case"]["injected"] != "liquid":
        qs = qs[:4]
    fig, axes = plt.subplots(1, len(qs), figsize=(3.6 * len(qs), 3.5))
    for ax, (q, lab, log) in zip(axes, qs):
        for name in names:
            r = runs[name]
            ax.plot(np.array(r["profiles"]["x"]) * 100, _arr(r["profiles"][q]["mean"], r), "o-", ms=3,
                    label=f"{name.split('-case')[0]} {tuple(r['grid']['cells'])}")
        if log:
            ax.set_yscale("log")
        ax.set(xlabel="distance from inlet [cm]", ylabel=lab, xlim=(0, LENGTH[0] * 100))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(_label(runs[names[0]]), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)



def main(argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.channel_injection CASE_DIR [options]`` (``--help``)."""
    from ..cli import case_main

    return case_main(CASE.name, argv)


if __name__ == "__main__":
    sys.exit(main())
