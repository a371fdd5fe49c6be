"""cases/fluidized-bed: a horizontal ethanol jet into the bubbling FCC bed of O'Rourke, Zhao & Snider (2009) section 7.

The bed of Ariyapadi et al. (2003), 9.3 kg of FCC (70 um, 1500 kg/m^3) in a
20 x 20 x 65 cm column: MP-PIC parcels in LIGGGHTS (``pair_style none``,
``fix bgk/collision`` on the CFD cells with one liquid, ethanol) +
bgkParcelFoam (model A, Wen-Yu drag, HarrisCrighton packing), two-way.

Procedure (docs/cases.md; the paper's): fluidize from a warm start at the L3 gas
velocity (4.2 cm/s) to ``startup`` (24 s in the ``full`` variant); from that
state (a coupled restart, shared by both tests) L3 injects at once for
``inject`` seconds, L1 first runs ``l1_delay`` seconds at 5.6 cm/s, then
injects. One run folder per stage in ``output/<variant>-{startup,L3,L1}``.

Harness numbers: before injection, the bed's mean pressure drop (against its
buoyant weight per area) and height, the largest cell solid fraction; during
injection, the jet penetration length (per liquid snapshot, the distance from
the nozzle within which 95 % of the liquid carried by the droplets still
moving with the jet lies (vx above 10 % of the jet speed), averaged over the
snapshots; and, as Ariyapadi et al. (2003) and the paper measure it, the
farthest distance from the nozzle tip that the droplets still carrying liquid
(film above 10 % of the injected film per droplet) reach, averaged over the
snapshots), the liquid-fraction field in a thin slice
through the nozzle axis at the end of injection (picture), side views of the
droplets at five times of the injection (picture, the paper's Fig. 10), and the
liquid bookkeeping (injected = in the column; nothing leaves).

Pressure: bgkParcelFoam's p is kinematic (p_static/rho_f) and contains the
gas hydrostatics, so the bed's pressure drop between the plenum cell layer
and the top cell layer is rho_f (p_0 - p_top) - rho_f g (z_top - z_0)
(cross-section means, probes at the cell centres of the two layers).
"""

from __future__ import annotations

import functools
import json
import math
import re
import shutil
import sys
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .._bed_report import REPORT as BED_REPORT, RESULTS as BED_RESULTS, render_bed_report
from .._channel import read_thermo_runs
from .._coupled import CoupledRunError, latest_checkpoint, load_case, run_coupled, set_control
from .._liggghts import read_dump, read_thermo
from .._machine import provenance
from .._procs import run_in_parallel
from ._common import (TEMPLATE_IGNORE, CaseInfo, CaseOptionError, RunOptions, cfd_clock_time, checkpoint_reached,
                      function_object_rows, load_scene, previous_results, require_run, results_dir)
from .gas_fluidized_bed import _stats

# the scene and its variants: cases/fluidized-bed/scene.toml (docs/cases.md section 2; README: the coefficients
# and why)
SCENE = load_scene("fluidized-bed")
G = SCENE["gas"]["gravity"]
RHO_F, NU = SCENE["gas"]["density"], SCENE["gas"]["nu"]
MU = RHO_F * NU
D, RHO_P = SCENE["bed"]["particle_diameter"], SCENE["bed"]["particle_density"]
INVENTORY = SCENE["bed"]["inventory"]                          # kg
WIDTH, HEIGHT = SCENE["bed"]["width"], SCENE["bed"]["height"]  # m
CLOSEPACK = SCENE["model"]["closepack"]
RATE = SCENE["model"]["rate"]                                 # K_S, K_L, R
PACKING = {"alphaPacked": CLOSEPACK, **SCENE["model"]["packing"]}  # HarrisCrighton in bgkParcelFoam
THETA_FILL = SCENE["bed"]["fill_fraction"]                    # warm start: solid fraction of the filled layers
FILL_MARGIN = SCENE["bed"]["fill_margin"]                     # warm start: no parcel closer to a wall [m]
DEM_DT, CFD_DT, INTERVAL = SCENE["time"]["dem_dt"], SCENE["time"]["cfd_dt"], SCENE["time"]["interval"]
# the packing stress's stable window shrinks with the cell (T ~ cell size / wave speed, README): 1.9 ms on 2 cm
# cells, so the finer grids exchange every 2 DEM steps (window = CFD step = 0.5 ms)
RAMP = SCENE["bed"]["ramp"]                                   # s: inlet from 0 to U0 (linear)
KERNEL_RADIUS, KERNEL_DIVISIONS = SCENE["model"]["kernel_radius"], SCENE["model"]["kernel_divisions"]
SURFACE_THETA = (0.15, 0.05)                # layer solid fractions defining the bed surface

# the jet: ethanol droplets from a point source pointing +x
RHO_L = SCENE["jet"]["liquid_density"]
D_DROP = SCENE["jet"]["droplet_diameter"]
CORE_RADIUS_RATIO = SCENE["jet"]["core_radius_ratio"]         # droplet core radius / droplet radius
NOZZLE = SCENE["jet"]["nozzle"]                               # x, y from the walls; z above the distributor [m]
NOZZLE_HALF_WIDTH = SCENE["jet"]["nozzle_half_width"]         # half side of the square insertion slab [m]
# the tests and the controls (each jet at the other test's gas velocity)
TESTS: dict[str, dict[str, float]] = {name: dict(t) for name, t in SCENE["tests"].items()}
U_L3, U_L1 = TESTS["L3"]["u0"], TESTS["L1"]["u0"]             # fluidizing gas of L3 and L1 [m/s]
PENETRATION_QUANTILE = 0.95                 # of the liquid on the moving droplets (module docstring)
MOVING = 0.1                                # a droplet moves with the jet while vx > MOVING x jet speed
MOVING_SENSITIVITY = (0.05, 0.2)
# farthest reach (the experiment's and the paper's measure): a droplet still carries liquid while its film mass
# (f_mf, per droplet like the injected mfilm) is above FILM_THRESHOLD x the injected film of one droplet
FILM_THRESHOLD = 0.1
FILM_SENSITIVITY = (0.01, 0.5)
REACH_QUANTILE = 0.99                       # the robust variant: this quantile of those droplets' x
PICTURE_FRACTIONS = (0.2, 0.4, 0.6, 0.8, 1.0)   # droplet pictures at these fractions of the injection
PICTURE_DROPLETS = 2000                     # at most this many droplets stored per picture
PICTURE_UNIT = 1e-4                         # stored droplet positions: integers of 0.1 mm

VARIANTS: dict[str, dict[str, Any]] = {name: dict(v) for name, v in SCENE["variants"].items()}


def particle_mass() -> float:
    """Mass of one FCC particle [kg]."""
    return RHO_P * math.pi / 6 * D**3


def weight_per_area() -> float:
    """Buoyant weight of the inventory per cross-section [Pa]."""
    return INVENTORY * G * (1 - RHO_F / RHO_P) / WIDTH**2


def wen_yu_umf() -> float:
    """U_mf of Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7."""
    ar = RHO_F * (RHO_P - RHO_F) * G * D**3 / MU**2
    return (math.sqrt(33.7**2 + 0.0408 * ar) - 33.7) * MU / (RHO_F * D)


def homogeneous_voidage(u0: float) -> float:
    """Voidage at which Wen-Yu drag (Stokes regime, Re_p << 1) carries the bed at U0: eps^3.65 = U0/u_t."""
    u_t = (RHO_P - RHO_F) * G * D**2 / (18 * MU)
    return (u0 / u_t) ** (1 / 3.65)


def layout(cells: tuple[int, int, int], per_cell: int) -> dict[str, Any]:
    """Fill layers, parcel count, N_p and the exact fill fraction of the warm start."""
    nx, ny, nz = cells
    dz = HEIGHT / nz
    solid = INVENTORY / RHO_P
    layers = max(1, round(solid / (WIDTH**2 * THETA_FILL * dz)))
    if layers >= nz - 2:
        raise ValueError(f"fill of {layers} layers does not fit in {nz} cell layers")
    n = nx * ny * layers * per_cell
    return {"dz": dz, "zdist": dz, "layers": layers, "parcels": n,
            "np": solid / (n * math.pi / 6 * D**3), "theta_fill": solid / (WIDTH**2 * layers * dz)}


def _parcels(cells: tuple[int, int, int], per_cell: int, layers: int, seed: int) -> np.ndarray:
    """Centres: the same number of parcels in every cell of the filled layers, uniform inside each
    cell, none within FILL_MARGIN of a wall."""
    nx, ny, nz = cells
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    rng = np.random.default_rng(seed)
    k, j, i = np.meshgrid(np.arange(1, layers + 1), np.arange(ny), np.arange(nx), indexing="ij")
    lo = np.repeat(np.column_stack([i.ravel() * dx, j.ravel() * dy, k.ravel() * dz]), per_cell, axis=0)
    hi = lo + np.array([dx, dy, dz])
    lo = np.maximum(lo, [FILL_MARGIN, FILL_MARGIN, dz + FILL_MARGIN])
    hi = np.minimum(hi, [WIDTH - FILL_MARGIN, WIDTH - FILL_MARGIN, HEIGHT])
    return lo + rng.random(lo.shape) * (hi - lo)


def _write_data(path: Path, pos: np.ndarray) -> None:
    """LIGGGHTS data file (atom_style granular: id type diameter density x y z)."""
    head = (f"FCC parcels, warm start (cases/fluidized-bed)\n\n{len(pos)} atoms\n2 atom types\n\n"
            f"0 {WIDTH!r} xlo xhi\n0 {WIDTH!r} ylo yhi\n0 {HEIGHT!r} zlo zhi\n\nAtoms\n\n")
    rows = np.column_stack([np.arange(1, len(pos) + 1), np.ones(len(pos)), np.full(len(pos), D),
                            np.full(len(pos), RHO_P), pos])
    with path.open("w") as f:
        f.write(head)
        np.savetxt(f, rows, fmt=["%d", "%d", "%.6g", "%.6g", "%.10g", "%.10g", "%.10g"])


def _centres(cells: tuple[int, int, int], layers: list[int] | None = None) -> np.ndarray:
    """Cell centres in blockMesh order (i fastest, then j, then k), of the given layers (all if None)."""
    nx, ny, nz = cells
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    ks = range(nz) if layers is None else layers
    return np.array([((i + 0.5) * dx, (j + 0.5) * dy, (k + 0.5) * dz) for k in ks for j in range(ny) for i in range(nx)])


def _probes(name: str, field: str, every: int, pts: np.ndarray) -> str:
    locs = "\n".join(f"            ({x!r} {y!r} {z!r})" for x, y, z in pts.tolist())
    return (f"    {name}\n    {{\n        type probes;\n        libs (\"libsampling.so\");\n"
            f"        writeControl timeStep;\n        writeInterval {every};\n        fields ({field});\n"
            f"        probeLocations\n        (\n{locs}\n        );\n    }}\n")


def packing_gradient(case_dir: Path) -> str:
    """The case's ``packingGradient`` (constant/couplingProperties of its CFD template; default compact)."""
    text = (case_dir / "cfd" / "constant" / "couplingProperties").read_text()
    m = re.search(r"^packingGradient\s+(\w+)\s*;", text, re.M)
    return m.group(1) if m else "compact"


def droplet() -> dict[str, float]:
    """One jet droplet (0.42 mm): its ethanol mass, its core's mass and the template density [SI]."""
    v = math.pi / 6 * D_DROP**3
    v_core = CORE_RADIUS_RATIO**3 * v
    return {"film": RHO_L * (v - v_core), "core": RHO_P * v_core, "template_density": RHO_P * v_core / v}


def jet_settings(test: str, parcel_rate: float, zdist: float, start: float,
                 interval: int = INTERVAL) -> dict[str, Any]:
    """DEM variables of the jet of a test (in.dem's jet block): N_p from the liquid flow, the insertion slab, the
    start step; one insertion per coupling window of ``interval`` DEM steps."""
    d, t = droplet(), TESTS[test]
    slab = t["speed"] * interval * DEM_DT        # one insertion period of travel: a uniform stream
    x, y, z = NOZZLE[0], NOZZLE[1], zdist + NOZZLE[2]
    h = NOZZLE_HALF_WIDTH
    start_step = round(start / DEM_DT)
    if start_step % interval:
        raise ValueError(f"jet start {start} s is not at an exchange step (interval {interval} x {DEM_DT} s)")
    return dict(jet=1, npj=t["flow"] / (parcel_rate * d["film"]), ratej=parcel_rate, uj=t["speed"],
                rhojt=d["template_density"], rjet=D_DROP / 2, mfilm=d["film"], jx0=x, jx1=x + slab,
                jy0=y - h, jy1=y + h, jz0=z - h, jz1=z + h, insevery=interval, jetstart=start_step)


def interval_of(v: dict[str, Any]) -> int:
    """DEM steps per coupling window (= one CFD step) of a variant."""
    return int(v.get("interval", INTERVAL))


def _write_variant(case_dir: Path, run_dir: Path, v: dict[str, Any], u0: float, seed: int) -> dict[str, Any]:
    """The start-up stage: copy the templates to run_dir and fill in mesh, probes, inlet, packing, parcels,
    DEM variables (no jet)."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    shutil.copytree(case_dir, run_dir, ignore=TEMPLATE_IGNORE)
    cells, lay = v["cells"], layout(v["cells"], v["per_cell"])
    nx, ny, nz = cells
    cfd = run_dir / "cfd"
    w, h = WIDTH, HEIGHT
    (cfd / "system" / "blockMeshDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }\n"
        f"vertices ((0 0 0) ({w} 0 0) ({w} {w} 0) (0 {w} 0) (0 0 {h}) ({w} 0 {h}) ({w} {w} {h}) (0 {w} {h}));\n"
        f"blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));\n"
        "boundary (\n  inlet { type patch; faces ((0 3 2 1)); }\n  outlet { type patch; faces ((4 5 6 7)); }\n"
        "  walls { type wall; faces ((0 4 7 3) (1 2 6 5) (0 1 5 4) (3 7 6 2)); }\n);\n")
    end, interval = v["startup"], interval_of(v)
    # ascii at 17 digits: a restart continues from the written doubles exactly
    (cfd / "system" / "controlDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"
        "application bgkParcelFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {end};\ndeltaT {interval * DEM_DT!r};\nwriteControl runTime;\nwriteInterval {min(end, v['checkpoint'])};\n"
        "purgeWrite 0;\nwriteFormat ascii;\nwritePrecision 17;\nwriteCompression off;\ntimeFormat general;\n"
        "timePrecision 8;\nrunTimeModifiable false;\nadjustTimeStep no;\nfunctions\n{\n"
        + _probes("probesP", "p", v["p_every"], _centres(cells, [0, nz - 1]))
        + _probes("probesAlpha", "alpha.air", v["alpha_every"], _centres(cells)) + "}\n")
    u_file = cfd / "0" / "U"
    u_file.write_text(u_file.read_text().replace("INLET_TABLE", _inlet_table([(0.0, 0.0), (RAMP, u0)])))
    props = cfd / "constant" / "couplingProperties"
    text = props.read_text()
    for key, val in PACKING.items():
        text = text.replace({"alphaPacked": "ALPHA_PACKED", "pSolid": "P_SOLID", "beta": "BETA", "eps": "EPS",
                             "maxAcceleration": "MAX_ACCELERATION"}[key], repr(val))
    radius = KERNEL_RADIUS * min(WIDTH / nx, WIDTH / ny, lay["dz"])
    text = text.replace("SMOOTHING", repr(radius)).replace("NDIV", str(KERNEL_DIVISIONS))
    if v.get("kernel", "divided") == "boxOverlap":
        # the cube of the kernel sphere's volume (half side R (pi/6)^(1/3)), cut exactly by the cells
        text, n = re.subn(r"(?m)^voidFractionModel\s+divided;", "voidFractionModel   boxOverlap;\nboxOverlapCoeffs "
                          f"{{ radiusFactor 1; smoothingLength {radius * (math.pi / 6) ** (1 / 3)!r}; }}", text)
        if n != 1:
            raise ValueError(f"{props}: {n} 'voidFractionModel divided' entries: expected one")
    props.write_text(text)
    m = particle_mass()
    variables = dict(np=lay["np"], ms=m, rho=RHO_P, rhol=RHO_L, zdist=lay["zdist"], skin=1e-3, closepack=CLOSEPACK,
                     ks=RATE[0], kl=RATE[1], rr=RATE[2], thermoevery=interval * 10,
                     snapevery=round(v["snap_every"] / DEM_DT), liqevery=round(v["liquid_every"] / DEM_DT),
                     jet=0, npj=1.0)
    toml = (run_dir / "coupled.toml").read_text()
    toml = toml.replace("[dem]\n", "[dem]\n" + _toml_variables(variables) + "\n")
    toml = re.sub(r"timestep = .*", f"timestep = {DEM_DT!r}", toml)
    # lag: fix cfd/coupling's lag (0 lock step, the default; 1 the DEM a window ahead of the CFD)
    toml = re.sub(r"interval = .*", f"interval = {interval}\nlag = {int(v.get('lag', 0))}", toml)
    (run_dir / "coupled.toml").write_text(toml)
    _write_data(run_dir / "dem" / "parcels.data", _parcels(cells, v["per_cell"], lay["layers"], seed))
    return lay


def _inlet_table(points: list[tuple[float, float]]) -> str:
    """Entries of the inlet's uniformValue table: (time (0 0 U0)), held constant after the last."""
    return "\n".join(f"            ({t!r} (0 0 {u!r}))" for t, u in points)


def _toml_variables(variables: dict[str, Any]) -> str:
    return "variables = { %s }" % ", ".join(f"{k} = {val!r}" for k, val in variables.items())


def _fork(src: Path, dst: Path, *, end: float, checkpoint: float, jet: dict[str, Any],
          inlet: list[tuple[float, float]] | None, restart_time: str) -> None:
    """A stage that continues from the checkpoint of src: copy (without its dumps), new end time, the jet's
    DEM variables, optionally a new inlet table (set in the restart time's U, which the CFD reads)."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("processor*", "snap.*", "liquid.*"))
    set_control(dst / "cfd", {"endTime": repr(end), "writeInterval": repr(checkpoint)})
    toml_path = dst / "coupled.toml"
    toml = tomllib.loads(toml_path.read_text())
    variables = {**toml["dem"]["variables"], **jet}
    toml_path.write_text(re.sub(r"^variables = .*$", _toml_variables(variables).replace("\\", "\\\\"),
                                toml_path.read_text(), count=1, flags=re.M))
    if inlet is not None:
        u_file = dst / "cfd" / restart_time / "U"
        text, n = re.subn(r"uniformValue\s+table[^;]*;", "uniformValue    table\n        (\n"
                          + _inlet_table(inlet) + "\n        );", u_file.read_text(), count=1)
        if n != 1:
            raise RuntimeError(f"{u_file}: no inlet uniformValue table to change")
        u_file.write_text(text)


def bed_surface(theta_layers: np.ndarray, z: np.ndarray, threshold: float) -> np.ndarray:
    """Per sample, the height where the layer solid fraction first falls below threshold, going up from
    the densest layer (linear between layer centres)."""
    out = np.empty(len(theta_layers))
    for n, th in enumerate(theta_layers):
        k = int(np.argmax(th))
        above = np.nonzero(th[k:] < threshold)[0]
        if not len(above):
            out[n] = z[-1]
            continue
        k1 = k + int(above[0])
        if k1 == k:
            out[n] = z[k]
            continue
        f = (th[k1 - 1] - threshold) / (th[k1 - 1] - th[k1])
        out[n] = z[k1 - 1] + f * (z[k1] - z[k1 - 1])
    return out


def analyse(run_dir: Path, v: dict[str, Any], lay: dict[str, Any]) -> dict[str, Any]:
    """Start-up: bed pressure drop and height (time means from average_from), solid-fraction profile, max theta."""
    nx, ny, nz = v["cells"]
    post = run_dir / "cfd" / "postProcessing"
    # each series over the restarts of the run
    rows = function_object_rows(post / "probesP", "p")
    tp, p = rows[:, 0], rows[:, 1:]
    rows = function_object_rows(post / "probesAlpha", "alpha.air")
    ta, a = rows[:, 0], rows[:, 1:]
    z = (np.arange(nz) + 0.5) * lay["dz"]
    p_l = p.reshape(len(tp), 2, nx * ny).mean(axis=2)
    dp_bed = RHO_F * (p_l[:, 0] - p_l[:, 1]) - RHO_F * G * (z[-1] - z[0])
    theta = 1.0 - a.reshape(len(ta), nz, nx * ny).mean(axis=2)
    t0 = v["average_from"]
    sel_p, sel_a = tp > t0 + 1e-9, ta > t0 + 1e-9
    heights = {f"theta_{thr}": bed_surface(theta, z, thr) - lay["zdist"] for thr in SURFACE_THETA}
    pk = function_object_rows(post / "bgkParcelCoupling", "packing.dat")
    sel_k = pk[:, 0] > t0 + 1e-9
    th = _thermo_over_restarts(run_dir / "dem" / "log.liggghts")
    weight = weight_per_area()
    res: dict[str, Any] = {
        "dp_bed": _stats(dp_bed[sel_p]), "dp_bed_over_weight": float(dp_bed[sel_p].mean() / weight),
        "bed_height": {k: {**_stats(hh[sel_a]), "threshold": float(k.split("_")[1])} for k, hh in heights.items()},
        "theta_profile": {"z": z.tolist(), "mean": theta[sel_a].mean(axis=0).tolist(),
                          "max_over_time": theta[sel_a].max(axis=0).tolist()},
        "max_cell_theta": {"whole_run": float(pk[:, 1].max()), "averaging_window": float(pk[sel_k, 1].max()),
                           "first_exceeding_alpha_packed": float(pk[pk[:, 1] > PACKING["alphaPacked"], 0].min())
                           if (pk[:, 1] > PACKING["alphaPacked"]).any() else None},
        "packing_stable_window_min": float(pk[:, 7].min()), "packing_capped_parcels_mean": float(pk[:, 8].mean()),
        # the explicit stress's diffusion number per CFD step (packingModel.H; runs before it: None)
        "packing_diffusion_number": ({"max": float(pk[:, 9].max()), "averaging_window_mean": float(pk[sel_k, 9].mean())}
                                     if pk.shape[1] > 9 else None),
        "packing_force_z_over_weight": float(pk[sel_k, 6].mean() / (INVENTORY * G)),
        # the walls' output is the momentum they gave the particles: its slope is their mean force
        "wall_force_z_over_weight": float(np.polyfit(th["Time"][th["Time"] > t0], th["walls[3]"][th["Time"] > t0], 1)[0]
                                          / (INVENTORY * G)),
        "outside_mesh_max": int(np.max(th["cfd[10]"])), "parcels_end": int(th["Atoms"][-1]),
        "finite": bool(np.all(np.isfinite(p)) and np.all(np.isfinite(a)) and np.all(np.isfinite(pk))
                       and all(np.all(np.isfinite(col)) for col in th.values())),
        "series": {"t_p": tp[:: max(1, len(tp) // 2000)].tolist(),
                   "dp_bed": dp_bed[:: max(1, len(tp) // 2000)].tolist(),
                   "t_alpha": ta.tolist(), **{f"height_{k}": hh.tolist() for k, hh in heights.items()},
                   "t_packing": pk[:: max(1, len(pk) // 2000), 0].tolist(),
                   "max_theta": pk[:: max(1, len(pk) // 2000), 1].tolist()},
    }
    # bubbles: spread of the cell solid fraction inside the bed (layers with time-mean theta > 0.3)
    cell = 1.0 - a[sel_a].reshape(-1, nz, nx * ny)
    inner = np.nonzero(theta[sel_a].mean(axis=0) > 0.3)[0]
    if len(inner):
        c = cell[:, inner, :]
        res["bed_cells"] = {"layers": [int(inner.min()), int(inner.max())], "theta_mean": float(c.mean()),
                            "theta_std": float(c.std()), "theta_min": float(c.min()),
                            "fraction_below_0.2": float((c < 0.2).mean())}
    snaps = read_dump(_snapshots(run_dir / "dem", "snap")[-1][1])
    res["dem_final_z_max"] = float(snaps[-1][1]["z"].max())
    res["quasi_steady"] = quasi_steady(tp[sel_p], dp_bed[sel_p] / weight, ta[sel_a],
                                       heights[f"theta_{SURFACE_THETA[0]}"][sel_a])
    return res


def _thermo_over_restarts(log: Path) -> dict[str, np.ndarray]:
    """The thermo columns of the last run in a DEM log, joined with those of the runs it restarted from that
    have the same columns (a stage's log holds its start-up's runs too, whose columns differ)."""
    blocks = read_thermo_runs(log)
    keys = blocks[-1].keys()
    same = [b for b in blocks if b.keys() == keys]
    return {k: np.concatenate([b[k] for b in same]) for k in keys}


def quasi_steady(tp: np.ndarray, dp: np.ndarray, ta: np.ndarray, height: np.ndarray,
                 windows: int = 3) -> dict[str, Any]:
    """Is the bed quasi-steady over the averaging span? Per consecutive window (``windows`` of equal length):
    the mean pressure drop over the weight, its standard deviation (bubbling) and the mean bed height; over
    the whole span the linear trends (per second) of both with their standard errors, and the dominant
    frequency of the pressure-drop fluctuation (the bubbling frequency).

    Parameters
    ----------
    tp, dp
        Times [s] and pressure drop over the weight.
    ta, height
        Times [s] and bed height [m] (of the first surface threshold).
    """
    def trend(t: np.ndarray, y: np.ndarray) -> dict[str, float]:
        if len(t) < 3:
            return {"slope_per_s": float("nan"), "stderr_per_s": float("nan")}
        a = np.vstack([t - t.mean(), np.ones_like(t)]).T
        coef, res, *_ = np.linalg.lstsq(a, y, rcond=None)
        resid = y - a @ coef
        # residuals are correlated in time: the standard error from one value per window of
        # ~0.5 s (bubbles last a fraction of a second) rather than per sample
        n_eff = max(3.0, (t[-1] - t[0]) / 0.5)
        se = float(np.sqrt(np.sum(resid**2) / (len(t) - 2) / np.sum((t - t.mean()) ** 2) * len(t) / n_eff))
        return {"slope_per_s": float(coef[0]), "stderr_per_s": se}

    edges = np.linspace(min(tp[0], ta[0]), max(tp[-1], ta[-1]), windows + 1)
    per_window = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sp, sa = (tp >= lo) & (tp <= hi), (ta >= lo) & (ta <= hi)
        per_window.append({"from": float(lo), "to": float(hi), "dp_over_weight_mean": float(dp[sp].mean()),
                           "dp_over_weight_std": float(dp[sp].std()), "height_mean": float(height[sa].mean())})
    freq = None
    if len(tp) > 16:
        dt = float(np.median(np.diff(tp)))
        spec = np.abs(np.fft.rfft(dp - dp.mean())) ** 2
        f = np.fft.rfftfreq(len(dp), dt)
        band = (f > 0.2) & (f < 20.0)
        if band.any():
            freq = float(f[band][np.argmax(spec[band])])
    return {"windows": per_window, "dp_trend": trend(tp, dp), "height_trend": trend(ta, height),
            "dp_dominant_frequency_hz": freq}


def _snapshots(dem_dir: Path, prefix: str) -> list[tuple[int, Path]]:
    """Dump files ``<prefix>.<step>.txt`` by step."""
    files = [(int(f.name.split(".")[1]), f) for f in dem_dir.glob(f"{prefix}.*.txt") if f.name.split(".")[1].isdigit()]
    return sorted(files)


def _weighted_quantile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(x)
    c = np.cumsum(w[order])
    return float(x[order][np.searchsorted(c, q * c[-1])])


def liquid_slice(snap: dict[str, np.ndarray], cells: tuple[int, int, int], y: float) -> np.ndarray:
    """Liquid volume fraction [z, x] on the CFD cells of x and z, in a slab one cell thick in y centred at y."""
    nx, ny, nz = cells
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    sel = np.abs(snap["y"] - y) < dy / 2
    volume = snap["pc"][sel] * snap["mf"][sel] / RHO_L
    ix = np.clip((snap["x"][sel] / dx).astype(int), 0, nx - 1)
    iz = np.clip((snap["z"][sel] / dz).astype(int), 0, nz - 1)
    field = np.zeros((nz, nx))
    np.add.at(field, (iz, ix), volume)
    return field / (dx * dy * dz)


def _liquid_columns(path: Path) -> dict[str, np.ndarray] | None:
    """The columns of a liquid dump (``f_pc``, ``f_mf`` as ``pc``, ``mf``); None if it holds no parcel."""
    snaps = read_dump(path)
    if not snaps or not len(snaps[0][1].get("id", [])):
        return None
    return {k.replace("f_", ""): val for k, val in snaps[0][1].items()}


def _film_key(fraction: float) -> str:
    return f"{fraction:g}"


def liquid_droplets(c: dict[str, np.ndarray], film: float, fraction: float = FILM_THRESHOLD) -> np.ndarray:
    """Which parcels of a liquid snapshot are droplets still carrying liquid: injected parcels (type 2) whose film
    mass per droplet (``mf``) is above ``fraction`` x ``film``, the injected film of one droplet [kg]."""
    return (c["type"] == 2) & (c["mf"] > fraction * film)


def droplet_reach(c: dict[str, np.ndarray], film: float, x0: float = NOZZLE[0],
                  fractions: tuple[float, ...] = (FILM_THRESHOLD, *FILM_SENSITIVITY)) -> dict[str, dict[str, float]]:
    """One liquid snapshot: per film threshold, the farthest distance along the jet (x - x0) that the droplets
    still carrying liquid (`liquid_droplets`) reach, the REACH_QUANTILE quantile of their x - x0, and their
    number; reach 0 if there is none."""
    out: dict[str, dict[str, float]] = {}
    for fraction in fractions:
        x = c["x"][liquid_droplets(c, film, fraction)] - x0
        out[_film_key(fraction)] = {"farthest": float(x.max()) if len(x) else 0.0,
                                    "quantile": float(np.quantile(x, REACH_QUANTILE)) if len(x) else 0.0,
                                    "droplets": int(len(x))}
    return out


def penetration_farthest(dem_dir: Path, jet: dict[str, Any], t_inject: float, inject: float,
                         fractions: tuple[float, ...] = (FILM_THRESHOLD, *FILM_SENSITIVITY)) -> dict[str, Any]:
    """The penetration as Ariyapadi et al. (2003) and the paper measure it, from the liquid dumps
    ``liquid.<step>.txt`` of ``dem_dir``: per snapshot during injection (from ``jet["jetstart"]``), the farthest
    distance from the nozzle tip along the jet that the droplets still carrying liquid reach (`droplet_reach`);
    statistics over the snapshots after the first tenth of the injection (``inject`` seconds from ``t_inject``).

    Returns
    -------
    ``{"series": {"t", "farthest_<F>", "quantile_<F>", "droplets_<F>"}, "farthest": {F: stats}, "quantile":
    {F: stats}, "droplets_mean": {F: mean number}, "main_threshold", "film_per_droplet", "definition"}``, F the
    film thresholds (fractions of the injected film of one droplet, ``jet["mfilm"]``).
    """
    keys = [_film_key(f) for f in fractions]
    series: dict[str, list[float]] = {"t": [], **{f"{m}_{k}": [] for k in keys
                                                  for m in ("farthest", "quantile", "droplets")}}
    for step, f in _snapshots(Path(dem_dir), "liquid"):
        if step < jet["jetstart"]:
            continue
        c = _liquid_columns(f)
        if c is None:
            continue
        series["t"].append(step * DEM_DT)
        for k, reach in droplet_reach(c, jet["mfilm"], NOZZLE[0], fractions).items():
            for m, value in reach.items():
                series[f"{m}_{k}"].append(value)
    if not series["t"]:
        raise RuntimeError(f"{dem_dir}: no liquid snapshot during injection")
    settled = np.array(series["t"]) >= t_inject + 0.1 * inject - 1e-9
    if not settled.any():
        raise RuntimeError(f"{dem_dir}: no liquid snapshot after the first tenth of the injection")

    def stats(name: str) -> dict[str, float]:
        values = np.array(series[name], dtype=float)[settled]
        return {**_stats(values), "empty_snapshots": int(np.sum(np.array(series[f"droplets_{name.split('_')[1]}"])
                                                               [settled] == 0))}

    main = _film_key(fractions[0])
    return {
        "main_threshold": fractions[0], "film_per_droplet": jet["mfilm"],
        "farthest": {k: stats(f"farthest_{k}") for k in keys},
        "quantile": {k: {**stats(f"quantile_{k}"), "quantile": REACH_QUANTILE} for k in keys},
        "droplets_mean": {k: float(np.mean(np.array(series[f"droplets_{k}"])[settled])) for k in keys},
        "definition": f"per liquid snapshot during injection, the farthest distance from the nozzle tip along the "
                      f"jet (x - x0) that the droplets still carrying liquid reach: injected parcels whose film mass "
                      f"per droplet is above {main} x the injected film of one droplet; mean over the snapshots "
                      f"after the first tenth of the injection (0 in a snapshot without such droplets). "
                      f"farthest.F: film thresholds F; quantile.F: the {REACH_QUANTILE:.0%} quantile of those "
                      "droplets' x - x0 instead of their largest",
        "series": series,
    }


def droplet_pictures(dem_dir: Path, jet: dict[str, Any], t_inject: float, inject: float,
                     fractions: tuple[float, ...] = PICTURE_FRACTIONS, film_threshold: float = FILM_THRESHOLD,
                     max_droplets: int = PICTURE_DROPLETS) -> dict[str, Any]:
    """The droplets still carrying liquid (`liquid_droplets`) in the liquid snapshots nearest ``t_inject +
    fraction x inject``, for the side views of the paper's Fig. 10: per picture their x, y, z as integers of
    PICTURE_UNIT (0.1 mm) and their film as per mille of the injected film of one droplet, at most
    ``max_droplets`` of them (evenly by id when there are more; ``droplets`` is their full number)."""
    files = [(step, f) for step, f in _snapshots(Path(dem_dir), "liquid") if step >= jet["jetstart"]]
    if not files:
        raise RuntimeError(f"{dem_dir}: no liquid snapshot during injection")
    times = np.array([step * DEM_DT for step, _ in files])
    pictures = []
    for fraction in fractions:
        k = int(np.argmin(np.abs(times - (t_inject + fraction * inject))))
        c = _liquid_columns(files[k][1])
        sel = np.zeros(0, dtype=int) if c is None else np.nonzero(liquid_droplets(c, jet["mfilm"], film_threshold))[0]
        n = len(sel)
        if n > max_droplets:
            sel = sel[np.linspace(0, n - 1, max_droplets).round().astype(int)]
        pic: dict[str, Any] = {"fraction": fraction, "time": round(float(times[k]), 9),
                               "after_start": round(float(times[k] - t_inject), 9),
                               "droplets": int(n), "stored": int(len(sel))}
        for axis in ("x", "y", "z"):
            pic[axis] = [] if c is None else np.round(c[axis][sel] / PICTURE_UNIT).astype(int).tolist()
        pic["film_permille"] = [] if c is None else np.round(c["mf"][sel] / jet["mfilm"] * 1000).astype(int).tolist()
        pictures.append(pic)
    return {"film_threshold": film_threshold, "unit": PICTURE_UNIT, "max_droplets": max_droplets,
            "pictures": pictures}


def collision_cells(c: dict[str, np.ndarray], cells: tuple[int, int, int], film: float,
                    bed_theta: float = 0.1) -> dict[str, Any] | None:
    """The collision model's cell quantities (docs/model.md, Eqs. 4, 8, 13-19, 61) from one snapshot of every
    parcel (``snap.<step>.txt``: id type x y z vx vy vz radius mass f_pc f_mf, as ``pc``/``mf``), on the
    case's regular CFD cells.

    Jet cells hold at least one droplet still carrying liquid (`liquid_droplets`); bed cells away from the
    jet hold no droplet and have theta_p >= ``bed_theta``. Jet cells: medians weighted by their droplet liquid;
    bed cells: means weighted by cell mass. Returns None if the snapshot has no jet cell.

    Returns
    -------
    ``{"jet_cells", "jet": {"u_eq_x", "u_rms", "jet_mass_share", "phi", "efficiency", "r32", "theta_p",
    "tau_coll"}, "bed": {"cells", "u_rms", "u_rms_median", "theta_p", "tau_coll"}}``
    """
    nx, ny, nz = cells
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    cell = (np.clip((c["x"] / dx).astype(int), 0, nx - 1)
            + nx * (np.clip((c["y"] / dy).astype(int), 0, ny - 1)
                    + ny * np.clip((c["z"] / dz).astype(int), 0, nz - 1)))
    n_cells = nx * ny * nz
    np_, m, mf, r = c["pc"], c["mass"], c["mf"], c["radius"]

    def total(values: np.ndarray) -> np.ndarray:
        return np.bincount(cell, weights=values, minlength=n_cells)

    mass = total(np_ * m)                                           # M_tot
    ueq = np.stack([total(np_ * m * c[k]) for k in ("vx", "vy", "vz")], axis=1) / np.maximum(mass, 1e-300)[:, None]
    du2 = sum((c[k] - ueq[cell, j]) ** 2 for j, k in enumerate(("vx", "vy", "vz")))
    urms = np.sqrt(total(np_ * m * du2) / np.maximum(mass, 1e-300))  # Eq. 14
    solid = total(np_ * (m - mf))
    phi = total(np_ * mf) / np.maximum(solid, 1e-300)                # Eqs. 8, 10
    efficiency = (RATE[0] + phi * RATE[1]) / (1 + phi)               # Eq. 61: K_u + K_t
    r32 = total(np_ * r**3) / np.maximum(total(np_ * r**2), 1e-300)  # Eq. 19
    volume = dx * dy * dz
    theta_p = total(np_ * 4 / 3 * math.pi * r**3) / volume          # Eq. 15
    droplet = liquid_droplets(c, film)
    theta_s = total(np_ * (m - mf) / RHO_P) / volume                # Eq. 18
    theta_cp = np.minimum(CLOSEPACK * theta_p / np.maximum(theta_s, 1e-300), 1.0)  # Eq. 17
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = urms / r32 * theta_p * theta_cp / (theta_cp - theta_p)  # Eq. 13: 1/tau_coll
        tau = np.where((theta_p < theta_cp) & (rate > 0), 1 / rate, np.where(theta_p >= theta_cp, 0.0, np.inf))
    jet_liquid = total(np.where(droplet, np_ * mf, 0.0))
    jet_mass = total(np.where(c["type"] == 2, np_ * m, 0.0))
    jet_cells = jet_liquid > 0
    if not jet_cells.any():
        return None
    wj = jet_liquid[jet_cells] / jet_liquid[jet_cells].sum()
    bed = (~(total(droplet.astype(float)) > 0)) & (theta_p >= bed_theta) & (total((c["type"] == 2).astype(float)) == 0)
    wb = mass[bed] / mass[bed].sum() if bed.any() else np.array([])

    def jet_mean(values: np.ndarray) -> float:
        """The droplet-liquid-weighted median over the jet cells (a ratio such as phi is large in the few
        cells near the nozzle that hold little bed; a mean would be theirs)."""
        vals = values[jet_cells]
        order = np.argsort(vals)
        cum = np.cumsum(wj[order])
        return float(vals[order][np.searchsorted(cum, 0.5 * cum[-1])])

    def median_tau(group: np.ndarray) -> float | None:
        """Median tau_coll of the cells with a finite one (u_rms > 0), None if there is none."""
        finite = tau[group][np.isfinite(tau[group])]
        return float(np.median(finite)) if len(finite) else None

    return {"jet_cells": int(jet_cells.sum()),
            "jet": {"u_eq_x": jet_mean(ueq[:, 0]), "u_rms": jet_mean(urms),
                    "jet_mass_share": jet_mean(jet_mass / np.maximum(mass, 1e-300)), "phi": jet_mean(phi),
                    "efficiency": jet_mean(efficiency), "r32": jet_mean(r32), "theta_p": jet_mean(theta_p),
                    "tau_coll_median": median_tau(jet_cells)},
            "bed": {"cells": int(bed.sum()),
                    "u_rms": float(np.sum(wb * urms[bed])) if bed.any() else float("nan"),
                    "u_rms_median": float(np.median(urms[bed])) if bed.any() else float("nan"),
                    "theta_p": float(np.sum(wb * theta_p[bed])) if bed.any() else float("nan"),
                    "tau_coll_median": median_tau(bed)}}


def collision_cell_series(dem_dir: Path, v: dict[str, Any], jet: dict[str, Any], t_inject: float) -> dict[str, Any]:
    """`collision_cells` of every full snapshot during injection (after its first tenth), and their means."""
    rows: list[tuple[float, dict[str, Any]]] = []
    for step, f in _snapshots(dem_dir, "snap"):
        t = step * DEM_DT
        if t < t_inject + 0.1 * v["inject"] - 1e-9:
            continue
        snaps = read_dump(f)
        if not snaps or "mass" not in snaps[0][1]:
            continue     # a snapshot of the older layout (positions only)
        cc = collision_cells({k.replace("f_", ""): val for k, val in snaps[0][1].items()}, v["cells"], jet["mfilm"])
        if cc is not None:
            rows.append((t, cc))
    if not rows:
        return {"snapshots": 0}
    out: dict[str, Any] = {"snapshots": len(rows), "t": [t for t, _ in rows], "jet_cells": [r["jet_cells"] for _, r in rows],
                           "definition": "per full snapshot during injection (after its first tenth): jet cells hold "
                           f"a droplet with film above {FILM_THRESHOLD} x the injected film; of their quantities the "
                           "median weighted by that droplet liquid (tau_coll: the plain median); bed cells hold no droplet and theta_p >= 0.1, weighted "
                           "by mass; the mean over the snapshots"}
    for group in ("jet", "bed"):
        keys = rows[0][1][group].keys()
        out[group] = {k: float(np.nanmean([np.nan if r[group][k] is None else r[group][k] for _, r in rows]))
                      for k in keys}
        out[group + "_series"] = {k: [r[group][k] for _, r in rows] for k in keys}
    return out


def analyse_jet(run_dir: Path, v: dict[str, Any], jet: dict[str, Any], t_inject: float) -> dict[str, Any]:
    """Liquid bookkeeping, penetration length per liquid snapshot and its mean (the liquid quantile on the moving
    droplets, and the farthest reach of the droplets still carrying liquid, `penetration_farthest`), the droplets'
    velocity along the jet, the liquid-fraction slice at the end of injection, the droplets of the side-view
    pictures (`droplet_pictures`)."""
    dem = run_dir / "dem"
    th = read_thermo(dem / "log.liggghts")[-1]     # this stage's run (the earlier ones are log.liggghts.N)
    injected = th["injected"] * jet["npj"] * jet["mfilm"]
    x0, u_jet = NOZZLE[0], jet["uj"]
    measures = {"moving": MOVING, **{f"moving_{f}": f for f in MOVING_SENSITIVITY}, "all_droplets": None}
    series: dict[str, list[float]] = {"t": [], **{k: [] for k in measures}, "on_droplets": [], "liquid": []}
    edges = np.linspace(0.0, WIDTH - x0, 17)
    profile_w, profile_wv = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)
    last = None
    for step, f in _snapshots(dem, "liquid"):
        snaps = read_dump(f)
        if not snaps or step < jet["jetstart"] or not len(snaps[0][1].get("id", [])):
            continue
        c = {k.replace("f_", ""): val for k, val in snaps[0][1].items()}
        last = (step, c)
        drop = c["type"] == 2
        w = c["pc"] * c["mf"]
        t = step * DEM_DT
        series["t"].append(t)
        series["liquid"].append(float(w.sum()))
        series["on_droplets"].append(float(w[drop].sum() / w.sum()) if w.sum() > 0 else 0.0)
        for name, fraction in measures.items():
            sel = drop if fraction is None else drop & (c["vx"] > fraction * u_jet)
            series[name].append(_weighted_quantile(c["x"][sel], w[sel], PENETRATION_QUANTILE) - x0
                                if w[sel].sum() > 0 else 0.0)
        if t >= t_inject + 0.1 * v["inject"] - 1e-9:
            k = np.digitize(c["x"][drop] - x0, edges) - 1
            ok = (k >= 0) & (k < len(profile_w))
            np.add.at(profile_w, k[ok], w[drop][ok])
            np.add.at(profile_wv, k[ok], (w[drop] * c["vx"][drop])[ok])
    if last is None:
        raise RuntimeError(f"{dem}: no liquid snapshot during injection")
    t = np.array(series["t"])
    settled = t >= t_inject + 0.1 * v["inject"] - 1e-9     # the first tenth: the jet establishing itself
    pen = {k: {**_stats(np.array(series[k])[settled]), "moving_fraction_of_jet_speed": f}
           for k, f in measures.items()}
    slice_field = liquid_slice(last[1], v["cells"], NOZZLE[1])
    reach = penetration_farthest(dem, jet, t_inject, v["inject"])
    reach_series = reach.pop("series")
    if reach_series["t"] != series["t"]:
        raise RuntimeError(f"{dem}: the liquid snapshots changed while they were read")
    series.update({k: val for k, val in reach_series.items() if k != "t"})
    return {
        "jet": jet, "injection_start": t_inject, "injection_end": float(th["Time"][-1]),
        "liquid_injected": float(injected[-1]), "liquid_in_column": float(th["liq"][-1]),
        "liquid_balance_error": float((th["liq"][-1] - injected[-1]) / injected[-1]),
        "liquid_balance_max_error": float(np.max(np.abs(th["liq"] - injected)) / injected[-1]),
        "jet_parcels": int(th["injected"][-1]), "parcels_end": int(th["Atoms"][-1]),
        # nothing leaves the column, so the parcels less those inserted stay those of the stage's first row: a
        # parcel lost through a wall would go unseen otherwise (the insertion fix recounts the atoms, so
        # `thermo_modify lost error` does not see it)
        "parcels_missing_max": int(np.max((th["Atoms"][0] - th["injected"][0]) - (th["Atoms"] - th["injected"]))),
        "outside_mesh_max": int(np.max(th["cfd[10]"])),
        "finite": bool(all(np.all(np.isfinite(col)) for col in th.values())),
        "penetration": {**pen, "definition": f"per snapshot, the distance from the nozzle exit within which "
                        f"{PENETRATION_QUANTILE:.0%} of the liquid on the droplets moving with the jet (vx > "
                        f"{MOVING} x jet speed) lies; mean over the snapshots after the first tenth of the "
                        "injection. moving_F: other speed fractions F; all_droplets: the liquid on every droplet"},
        "penetration_mean": pen["moving"]["mean"],
        "penetration_farthest": reach,
        "penetration_farthest_mean": reach["farthest"][_film_key(FILM_THRESHOLD)]["mean"],
        "droplet_pictures": droplet_pictures(dem, jet, t_inject, v["inject"]),
        "collision_cells": collision_cell_series(dem, v, jet, t_inject),
        "liquid_on_droplets_end": series["on_droplets"][-1],
        "droplet_velocity_profile": {"distance": (0.5 * (edges[1:] + edges[:-1])).tolist(),
                                     "vx": np.where(profile_w > 0, profile_wv / np.maximum(profile_w, 1e-300),
                                                    np.nan).tolist(),
                                     "liquid_share": (profile_w / profile_w.sum()).tolist()},
        "slice": {"time": last[0] * DEM_DT, "y": NOZZLE[1], "thickness": WIDTH / v["cells"][1],
                  "max": float(slice_field.max()), "field": slice_field.tolist()},
        "series": series,
    }


# a start-up carries the bed when its gas pressure drop is within this share of the bed's weight (time mean
# over the averaging window); the injection stages start only from such a bed
WEIGHT_TOLERANCE = 0.1


class BedNotHeldError(CoupledRunError):
    """The start-up of a variant does not carry the bed: its injection stages were not run."""


def bed_not_held(startup: dict[str, Any]) -> str | None:
    """Why a start-up's bed is not one to inject into (its pressure drop is not its weight), or None.

    Parameters
    ----------
    startup
        The start-up's analysis (`analyse`): ``dp_bed_over_weight``, ``max_cell_theta``,
        ``wall_force_z_over_weight``.
    """
    ratio = float(startup["dp_bed_over_weight"])
    if abs(ratio - 1.0) <= WEIGHT_TOLERANCE:
        return None
    return (f"the gas carries {ratio:.2f} of the bed's weight over the averaging window (expected 1 ± "
            f"{WEIGHT_TOLERANCE:g}), the walls {float(startup['wall_force_z_over_weight']):.2f}; the largest cell "
            f"solid fraction {float(startup['max_cell_theta']['averaging_window']):.2f}")


def _startup_analysis(startup_dir: Path, v: dict[str, Any], lay: dict[str, Any], results: Path,
                      name: str) -> dict[str, Any]:
    """analyse() of the start-up; a start-up copied without its probe files (only its checkpoint) has none, and then
    the analysis committed with it in the results file is taken."""
    if (startup_dir / "cfd" / "postProcessing" / "probesP").exists():
        return analyse(startup_dir, v, lay)
    if results.exists():
        previous = json.loads(results.read_text())["variants"].get(name, {})
        if "startup" in previous:
            return previous["startup"]
    raise RuntimeError(f"{startup_dir}: no probe files and no earlier analysis in {results}")


def _clock_time(run_dir: Path) -> float:
    """Wall time of a stage and of the parts it continued [s] (its CFD logs' clock times)."""
    return cfd_clock_time(run_dir / "cfd" / "log.bgkParcelFoam")


def _stage_finished(run_dir: Path, end: float) -> bool:
    """True if the latest CFD run of a stage reached ``end`` and ended (its log's last time, its End line):
    a stage whose end is not a checkpoint time (L3's) is finished without a checkpoint at its end. A stage
    forked but not run yet holds the start-up's log, whose last time is the start-up's end."""
    log = run_dir / "cfd" / "log.bgkParcelFoam"
    if not log.exists():
        return False
    text = log.read_text(errors="replace")
    times = re.findall(r"^Time = (\S+)", text, re.M)
    return bool(times) and float(times[-1]) >= end - 1e-9 and re.search(r"^End\s*$", text, re.M) is not None


def _stage_clock_time(stage_dir: Path, startup_dir: Path) -> float:
    """Clock time of an injection stage's own runs: its CFD logs' less those of the start-up, which the fork
    copied."""
    return _clock_time(stage_dir) - _clock_time(startup_dir)


def _run_stage(run_dir: Path, stop: threading.Event | None = None, *, restart: bool, quiet: bool,
               dem_ranks: int | None = None, cfd_ranks: int | None = None) -> float:
    start = time.monotonic()
    run_coupled(run_dir, restart=restart, progress=None if quiet else sys.stderr, dem_ranks=dem_ranks,
                cfd_ranks=cfd_ranks, stop=stop)
    return time.monotonic() - start


CASE = CaseInfo(
    name="fluidized-bed",
    summary="the paper's section 7: an ethanol jet into a bubbling FCC bed, Ariyapadi's L1 and L3 (coupled)",
    variants=tuple(VARIANTS), default=("coarse",), one_variant=True,
    required=("coupled.toml", "dem/in.dem", "cfd/0/U", "cfd/constant/couplingProperties", "cfd/system/fvSchemes"))


def run(case_dir: Path, *, quick: bool = False, variants: list[str] | None = None, quiet: bool = False,
        analyse_only: bool = False, tests: tuple[str, ...] = ("L3", "L1"), command: str | None = None,
        restart: bool = False, dem_ranks: int | None = None, cfd_ranks: int | None = None,
        write_results: bool = False) -> dict[str, Any]:
    """Run the start-up and the injection tests; write ``results[-<variant>].json`` and the pictures into
    ``output/results`` (``results/``, the committed results, with ``write_results``).

    Parameters
    ----------
    case_dir
        The case folder (cases/fluidized-bed).
    quick
        Run the ``quick`` variant (smoke test) instead of ``coarse``.
    variants
        Explicit variant names (overrides ``quick``; ``full`` is the paper's procedure).
    quiet
        No progress lines.
    analyse_only
        Analyse the existing ``output/<variant>-*`` again (no run; wall times from the previous results).
    tests
        The injection tests to run from the start-up; they run side by side (each coupled run is lock-step,
        about one core).
    command
        The command recorded in the JSON (default: the ``bgkcfd run-case`` line).
    restart
        Continue the stages in ``output/`` that have not reached their end from their latest checkpoints
        (a stage not begun yet starts as without it); wall times are then the CFD logs' clock times.
    dem_ranks, cfd_ranks
        MPI ranks of each code in every stage (default: coupled.toml's).
    write_results
        Write into ``results/`` (the committed results) instead of ``output/results/``.
    """
    names = variants or (["quick"] if quick else ["coarse"])
    bad = [test for test in tests if test not in TESTS]
    if bad:
        raise CaseOptionError(f"cases/fluidized-bed: --tests {' '.join(bad)}: expected {' or '.join(TESTS)}")
    tag = "" if names == ["coarse"] else "-" + "-".join(names)
    out, res_dir = case_dir / "output", results_dir(case_dir, write_results)
    if analyse_only or restart:
        for name in names:
            require_run(out / f"{name}-startup", "--restart" if restart else "--analyse-only")
    out.mkdir(exist_ok=True)
    res_dir.mkdir(parents=True, exist_ok=True)
    old_file = previous_results(case_dir, f"results{tag}.json")
    old = json.loads(old_file.read_text()) if analyse_only and old_file is not None else None
    results: dict[str, Any] = {
        "case": "fluidized-bed", "quick": quick,
        **provenance(command or f"bgkcfd run-case cases/{case_dir.name}" + (" --quick" if quick else "")),
        "particles": {"d": D, "rho": RHO_P, "inventory": INVENTORY, "closepack": CLOSEPACK},
        "liquid": {"name": "ethanol", "rho": RHO_L, "droplet_diameter": D_DROP, **droplet()},
        "nozzle": {"x": NOZZLE[0], "y": NOZZLE[1], "height_above_distributor": NOZZLE[2]},
        "tests": TESTS, "gas": {"rho": RHO_F, "nu": NU, "u0_startup": U_L3, "inlet_ramp": RAMP},
        "column": {"width": WIDTH, "height": HEIGHT}, "drag": "WenYu",
        "void_fraction_model": {"model": "divided", "nDivisions": KERNEL_DIVISIONS, "radius_over_cell": KERNEL_RADIUS},
        "packing": {"model": "HarrisCrighton", **PACKING, "gradient": packing_gradient(case_dir)},
        "collision": {"rate": list(RATE), "species": ["ethanol"]}, "dem_dt": DEM_DT, "cfd_dt": CFD_DT,
        "coupling_interval": INTERVAL, "weight_per_area": weight_per_area(), "wen_yu_umf": wen_yu_umf(),
        "homogeneous_voidage_wen_yu": homogeneous_voidage(U_L3),
        "homogeneous_bed_height": INVENTORY / (RHO_P * WIDTH**2 * (1 - homogeneous_voidage(U_L3))),
        "variants": {}}
    if old is not None:
        results["command"] = old["command"]
        results["analysed_by"] = "bgkcfd.cases.fluidized_bed.run(..., analyse_only=True)"
    for name in names:
        v = VARIANTS[name]
        lay = layout(v["cells"], v["per_cell"])
        startup_dir = out / f"{name}-startup"
        stage_dirs = {test: out / f"{name}-{test}" for test in tests}
        t_s = v["startup"]
        # at the start-up's gas velocity (L3's): from the first exchange after the restart (an insertion fix
        # cannot insert at a run's first step); at another (L1's): after l1_delay at that velocity
        interval = interval_of(v)
        inject_at = {test: t_s + (interval * DEM_DT if TESTS[test]["u0"] == U_L3 else v["l1_delay"])
                     for test in tests}
        jets = {test: jet_settings(test, v["jet_rate"], lay["zdist"], inject_at[test], interval) for test in tests}
        if analyse_only:
            # wall times of a previous analysis, else the CFD logs' clock times
            wall_times = old["variants"][name]["wall_time"] if old is not None else {
                "startup": _clock_time(startup_dir),
                **{test: _stage_clock_time(d, startup_dir) for test, d in stage_dirs.items()}}
        else:
            if checkpoint_reached(startup_dir, t_s):
                # a finished start-up (an earlier run, or one copied here): its state is reused
                print(f"[{name}-startup] complete to {t_s:g} s in {startup_dir}: reused", file=sys.stderr)
                wall_times = {"startup": _clock_time(startup_dir)}
            elif restart:
                _run_stage(startup_dir, restart=True, quiet=quiet, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks)
                wall_times = {"startup": _clock_time(startup_dir)}
            else:
                _write_variant(case_dir, startup_dir, v, U_L3, seed=15485863)
                wall_times = {"startup": _run_stage(startup_dir, restart=False, quiet=quiet, dem_ranks=dem_ranks,
                                                    cfd_ranks=cfd_ranks)}
            if tests:
                startup = _startup_analysis(startup_dir, v, lay, previous_results(case_dir, f"results{tag}.json")
                                            or res_dir / f"results{tag}.json", name)
                why = bed_not_held(startup)
                if why is not None:
                    raise BedNotHeldError(
                        f"cases/fluidized-bed --variant {name}: the start-up in {startup_dir} does not carry the "
                        f"bed: {why}. The injection stages would start from a collapsed bed and were not run; "
                        f"the start-up's results: bgkcfd run-case cases/fluidized-bed --variant {name} "
                        "--startup-only")
            restart_time = latest_checkpoint(load_case(startup_dir))[1]
            # with restart: a stage already forked continues from its own latest checkpoint
            continued = {test for test in tests if restart and (stage_dirs[test] / "coupled.toml").exists()}
            for test in tests:
                if test in continued:
                    continue
                end = inject_at[test] + v["inject"]
                inlet = None
                if TESTS[test]["u0"] != U_L3:   # L1's gas velocity from the restart on
                    inlet = [(0.0, 0.0)] + ([(RAMP, U_L3)] if RAMP < t_s else []) + [
                        (t_s, U_L3 * min(1.0, t_s / RAMP)), (t_s + RAMP, TESTS[test]["u0"])]
                _fork(startup_dir, stage_dirs[test], end=end, checkpoint=v["checkpoint"], jet=jets[test],
                      inlet=inlet, restart_time=restart_time)
            if tests:
                # side by side; a signal stops both stages (each continues from its checkpoints with --restart)
                wall_times.update(run_in_parallel({
                    test: functools.partial(_run_stage, stage_dirs[test], restart=True, quiet=quiet,
                                            dem_ranks=dem_ranks, cfd_ranks=cfd_ranks)
                    for test in tests if not (checkpoint_reached(stage_dirs[test], inject_at[test] + v["inject"])
                                              or _stage_finished(stage_dirs[test], inject_at[test] + v["inject"]))}))
                if continued:  # a continued stage: the clock times of all its parts
                    wall_times.update({test: _stage_clock_time(stage_dirs[test], startup_dir) for test in continued})
        res: dict[str, Any] = {"settings": dict(v), "layout": lay, "wall_time": wall_times,
                               "coupling_interval": interval, "cfd_dt": interval * DEM_DT,
                               "void_fraction_model": v.get("kernel", "divided"),
                               "startup": _startup_analysis(startup_dir, v, lay,
                                                            previous_results(case_dir, f"results{tag}.json")
                                                            or res_dir / f"results{tag}.json", name)}
        res["weight_error"] = res["startup"]["dp_bed_over_weight"] - 1
        for test in tests:
            res[test] = analyse_jet(stage_dirs[test], v, jets[test], inject_at[test])
            res[f"{test}_penetration_mean"] = res[test]["penetration_mean"]
            res[f"{test}_penetration_farthest_mean"] = res[test]["penetration_farthest_mean"]
            res[f"{test}_liquid_balance_error"] = res[test]["liquid_balance_error"]
        results["variants"][name] = res
    (res_dir / f"results{tag}.json").write_text(json.dumps(results, indent=1))
    plot(results, res_dir / f"fluidized-bed{tag}.png")
    if tests:
        plot_jet(results, res_dir / f"jet{tag}.png")
    # the report is rendered from the committed results, and only from the repository's own
    if write_results and res_dir.resolve() == BED_RESULTS.resolve():
        render_bed_report(res_dir, BED_REPORT)
    return results


def plot(results: dict[str, Any], path: Path) -> None:
    """Start-up: pressure drop and bed height against time, time-mean solid-fraction profile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    weight = results["weight_per_area"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for name, rv in results["variants"].items():
        r = rv["startup"]
        s = r["series"]
        t0 = rv["settings"]["average_from"]
        axes[0].plot(s["t_p"], s["dp_bed"], lw=0.6, label=f"{name}: mean {r['dp_bed']['mean']:.0f} Pa "
                     f"({rv['weight_error'] * 100:+.1f} %)")
        for k in SURFACE_THETA:
            hh = r["bed_height"][f"theta_{k}"]
            axes[1].plot(s["t_alpha"], np.array(s[f"height_theta_{k}"]) * 100, lw=0.8,
                         label=f"{name}, theta = {k}: mean {hh['mean'] * 100:.1f} cm")
        pr = r["theta_profile"]
        axes[2].plot(pr["mean"], np.array(pr["z"]) * 100, "o-", ms=3, label=f"{name}: time mean from {t0} s")
        axes[2].plot(pr["max_over_time"], np.array(pr["z"]) * 100, ":", label=f"{name}: max over time")
        for ax in axes[:2]:
            ax.axvline(t0, color="grey", ls="--", lw=0.8)
    axes[0].axhline(weight, color="k", ls=":", label="buoyant weight / area")
    axes[0].set(xlabel="t [s]", ylabel="dP bed [Pa]", ylim=(0, 2 * weight),
                title=f"start-up: bed pressure drop, U0 = {results['gas']['u0_startup'] * 100:.1f} cm/s")
    axes[1].axhline(40, color="k", ls=":", label="experiment ~40 cm")
    axes[1].set(xlabel="t [s]", ylabel="bed height above distributor [cm]", title="bed surface (layer theta)")
    axes[2].axvline(results["packing"]["alphaPacked"], color="k", ls=":", label="alphaPacked")
    axes[2].set(xlabel="cross-section mean solid fraction", ylabel="z [cm]", title="solid fraction profile")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_jet(results: dict[str, Any], path: Path) -> None:
    """Penetration length against time (top) and the liquid-fraction slices at the end of injection (below, the
    paper's Fig. 9 c, f); the droplet side views (`plot_droplets`) beside it as ``jet-droplets<tag>.png`` when the
    results hold them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    runs = [(name, test, rv[test]) for name, rv in results["variants"].items() for test in TESTS if test in rv]
    fig = plt.figure(figsize=(4.5 * max(2, len(runs)), 9))
    grid = fig.add_gridspec(2, max(2, len(runs)), height_ratios=(1, 1.6))
    ax = fig.add_subplot(grid[0, : max(2, len(runs)) // 2])
    for name, test, r in runs:
        s = r["series"]
        t = np.array(s["t"]) - r["injection_start"]
        line, = ax.plot(t, np.array(s["moving"]) * 100, lw=0.8,
                        label=f"{name} {test}: mean {r['penetration_mean'] * 100:.1f} cm")
        ax.plot(t, np.array(s["all_droplets"]) * 100, lw=0.5, ls=":", color=line.get_color())
        far = r.get("penetration_farthest")
        if far is not None:
            key = _film_key(far["main_threshold"])
            ax.plot(t, np.array(s[f"farthest_{key}"]) * 100, lw=0.8, ls="--", color=line.get_color(),
                    label=f"{name} {test}: farthest droplet, mean {far['farthest'][key]['mean'] * 100:.1f} cm")
    ax.axhline((WIDTH - NOZZLE[0]) * 100, color="k", lw=0.8, ls="-.", label="opposite wall")
    ax.set(xlabel="time since injection start [s]", ylabel="penetration [cm]")
    ax.set_title(f"penetration: {PENETRATION_QUANTILE:.0%} of the liquid on moving droplets (vx > {MOVING} u_jet)\n"
                 f"dotted: on all droplets; dashed: farthest droplet with film > {FILM_THRESHOLD:g} x injected",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax = fig.add_subplot(grid[0, max(2, len(runs)) // 2:])
    for name, test, r in runs:
        pr = r["droplet_velocity_profile"]
        ax.plot(np.array(pr["distance"]) * 100, np.array(pr["vx"]) / r["jet"]["uj"], "o-", ms=3,
                label=f"{name} {test} (u_jet {r['jet']['uj']} m/s)")
    ax.axhline(MOVING, color="k", lw=0.8, ls=":", label="moving threshold")
    ax.set(xlabel="distance from the nozzle [cm]", ylabel="vx / u_jet (liquid-weighted, droplets)",
           title="droplet velocity along the jet (time mean)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    vmax = max(max(r["slice"]["max"] for _, _, r in runs), 1e-12)
    for k, (name, test, r) in enumerate(runs):
        a = fig.add_subplot(grid[1, k])
        field = np.array(r["slice"]["field"])
        nz, nx = field.shape
        im = a.pcolormesh(np.linspace(0, WIDTH, nx + 1) * 100, np.linspace(0, HEIGHT, nz + 1) * 100,
                          np.where(field > 0, field, np.nan), norm=LogNorm(vmin=vmax * 1e-4, vmax=vmax), cmap="viridis")
        a.plot(NOZZLE[0] * 100, (r["jet"]["jz0"] + r["jet"]["jz1"]) / 2 * 100, "r>", ms=6)
        a.set(aspect="equal", xlabel="x [cm]", ylabel="z [cm]", ylim=(0, 50),
              title=f"{name} {test}: liquid fraction, y = {r['slice']['y'] * 100:.0f} ± "
                    f"{r['slice']['thickness'] * 50:.0f} cm,\n{r['slice']['time'] - r['injection_start']:.2f} s "
                    "after injection start")
        fig.colorbar(im, ax=a, shrink=0.8, label="liquid volume fraction")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if any("droplet_pictures" in r for _, _, r in runs):
        plot_droplets(results, path.with_name(path.name.replace("jet", "jet-droplets", 1)))


def plot_droplets(results: dict[str, Any], path: Path) -> None:
    """The paper's Fig. 10: side views (x-z) of the droplets still carrying liquid at the stored fractions of the
    injection (columns), one row per variant and test (L1, L3), coloured by their film over the injected film of
    one droplet; column walls, distributor (dashed) and nozzle (red marker). Drawn from the results alone
    (``droplet_pictures`` of each test)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    runs = [(name, test, rv[test]) for name, rv in results["variants"].items() for test in ("L1", "L3")
            if test in rv and "droplet_pictures" in rv[test]]
    if not runs:
        raise ValueError("no droplet pictures in the results")
    cols = max(len(r["droplet_pictures"]["pictures"]) for _, _, r in runs)
    zdist = {name: float(results["variants"][name]["layout"]["zdist"]) for name, _, _ in runs}
    top = max([0.0] + [max(p["z"], default=0) * r["droplet_pictures"]["unit"]
                       for _, _, r in runs for p in r["droplet_pictures"]["pictures"]])
    z_top = min(HEIGHT, max(max(zdist.values()) + 0.15, math.ceil((top + 0.01) / 0.05) * 0.05))
    threshold = min(float(r["droplet_pictures"]["film_threshold"]) for _, _, r in runs)
    norm = Normalize(vmin=threshold, vmax=1.0)
    panel = 2.6
    fig, axes = plt.subplots(len(runs), cols, squeeze=False, sharex=True, sharey=True,
                             figsize=(panel * cols + 1.2, (panel * z_top / WIDTH + 0.7) * len(runs) + 0.6))
    scatter = None
    for row, (name, test, r) in enumerate(runs):
        pics = r["droplet_pictures"]
        unit = float(pics["unit"])
        z_nozzle = (r["jet"]["jz0"] + r["jet"]["jz1"]) / 2
        for col in range(cols):
            a = axes[row, col]
            a.plot([0, 0, WIDTH * 100, WIDTH * 100], [z_top * 100, 0, 0, z_top * 100], color="k", lw=1.0)
            a.axhline(zdist[name] * 100, color="grey", lw=0.8, ls="--")
            a.set(aspect="equal", xlim=(-0.5, WIDTH * 100 + 0.5), ylim=(-0.5, z_top * 100))
            if col >= len(pics["pictures"]):
                a.axis("off")
                continue
            p = pics["pictures"][col]
            x, z = np.array(p["x"]) * unit * 100, np.array(p["z"]) * unit * 100
            scatter = a.scatter(x, z, c=np.array(p["film_permille"]) / 1000, s=3, lw=0, cmap="viridis", norm=norm)
            a.plot(NOZZLE[0] * 100, z_nozzle * 100, "r>", ms=6)
            shown = "" if p["stored"] == p["droplets"] else f", {p['stored']} shown"
            a.set_title(f"{name} {test}: {p['after_start']:.2f} s\n{p['droplets']} droplets{shown}", fontsize=9)
            if not p["droplets"]:
                a.text(WIDTH * 50, z_top * 50, "no droplet with liquid", ha="center", fontsize=8)
            if row == len(runs) - 1:
                a.set_xlabel("x [cm]")
            if col == 0:
                a.set_ylabel("z [cm]")
    fig.suptitle(f"droplets with film > {threshold:g} x injected (side view; dashed: distributor; time after the "
                 "start of injection)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.93, 1))
    if scatter is not None:
        cax = fig.add_axes((0.94, 0.15, 0.012, 0.7))
        fig.colorbar(scatter, cax=cax, label="film / injected film per droplet", extend="max")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_case(case_dir: Path, opts: RunOptions) -> dict[str, Any]:
    """`run` with the options of ``bgkcfd run-case``."""
    return run(case_dir, quick=opts.quick, variants=list(opts.variants) or None, quiet=opts.quiet,
               analyse_only=opts.analyse_only, tests=("L3", "L1") if opts.tests is None else opts.tests,
               command=opts.command, restart=opts.restart, dem_ranks=opts.dem_ranks, cfd_ranks=opts.cfd_ranks,
               write_results=opts.write_results)


def main(argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.fluidized_bed CASE_DIR [--variant full] [--tests L3] [--startup-only]
    [--analyse-only] ...`` (``--help``)."""
    from ..cli import case_main

    return case_main(CASE.name, argv)


if __name__ == "__main__":
    sys.exit(main())
