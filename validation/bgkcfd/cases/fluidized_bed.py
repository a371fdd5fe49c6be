"""cases/fluidized-bed: the bubbling FCC bed of O'Rourke, Zhao & Snider (2009) section 7, before injection.

Stage 1 of the case (cases/fluidized-bed/README.md): the bed of Ariyapadi et
al. (2003), 9.3 kg of FCC (70 um, 1500 kg/m^3) in a 20 x 20 x 65 cm column,
fluidized by air at the L3 velocity (4.2 cm/s) from a warm start: MP-PIC
parcels in LIGGGHTS (``pair_style none``, ``fix bgk/collision`` dry on the CFD
cells) + bgkParcelFoam (model A, Wen-Yu drag, HarrisCrighton packing).

Harness numbers: the bed's mean pressure drop (against its buoyant weight per
area) and the expanded bed height, both time means once fluidized; the
largest cell solid fraction (CFD side, every exchange) against alphaPacked.

Pressure: bgkParcelFoam's p is kinematic (p_static/rho_f) and contains the
gas hydrostatics, so the bed's pressure drop between the plenum cell layer
and the top cell layer is rho_f (p_0 - p_top) - rho_f g (z_top - z_0)
(cross-section means, probes at the cell centres of the two layers).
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

from .._channel import machine
from .._coupled import run_coupled
from .._liggghts import read_dump, read_thermo
from .gas_fluidized_bed import _stats, read_probes

G = 9.81
RHO_F, NU = 1.2, 1.5e-5                     # air, ambient
MU = RHO_F * NU

# bed (cases.md section 2): FCC, inventory of the paper's simulation, its column
D, RHO_P = 70e-6, 1500.0
INVENTORY = 9.3                             # kg
WIDTH, HEIGHT = 0.20, 0.65                  # m; 20 x 20 cm cross-section, 65 cm high
U_L3, U_L1 = 0.042, 0.056                   # fluidizing gas of L3 and L1 [m/s]
# collision model (cases.md: K_S, K_L, R) and packing (README: coefficients and why)
CLOSEPACK = 0.58
RATE = (0.01, 0.1, 4.0)
PACKING = dict(alphaPacked=CLOSEPACK, pSolid=100.0, beta=2.0, eps=0.03, maxAcceleration=1000.0)
THETA_FILL = 0.45                           # warm start: solid fraction of the filled layers
WALL_OMEGA, WALL_RANGE = 2000.0, 2e-3       # harmonic walls: 1/s of one particle, range [m]
DEM_DT, CFD_DT, INTERVAL = 2.5e-4, 1e-3, 4  # window 1 ms = one CFD step (README: coupling stability)
RAMP = 0.2                                  # s: inlet from 0 to U0 (linear)
KERNEL_RADIUS, KERNEL_DIVISIONS = 0.5, 3      # divided kernel: radius / cell size, sub-cubes per axis
SURFACE_THETA = (0.15, 0.05)                # layer solid fractions defining the bed surface

VARIANTS: dict[str, dict[str, Any]] = {
    # coarse: 2 x 2 x 2.03 cm cells, 12 parcels per filled cell (~9 per cell once expanded)
    "coarse": dict(cells=(10, 10, 32), per_cell=12, end=3.0, average_from=1.5, alpha_every=50, p_every=2,
                   snap_every=1.0),
    # quick (smoke test): 4 x 4 x 4.06 cm cells
    "quick": dict(cells=(5, 5, 16), per_cell=24, end=2.5, average_from=1.25, alpha_every=20, p_every=1,
                  snap_every=0.5),
}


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
    cell, none within the walls' range."""
    nx, ny, nz = cells
    dx, dy, dz = WIDTH / nx, WIDTH / ny, HEIGHT / nz
    rng = np.random.default_rng(seed)
    k, j, i = np.meshgrid(np.arange(1, layers + 1), np.arange(ny), np.arange(nx), indexing="ij")
    lo = np.repeat(np.column_stack([i.ravel() * dx, j.ravel() * dy, k.ravel() * dz]), per_cell, axis=0)
    hi = lo + np.array([dx, dy, dz])
    lo = np.maximum(lo, [WALL_RANGE, WALL_RANGE, dz + WALL_RANGE])
    hi = np.minimum(hi, [WIDTH - WALL_RANGE, WIDTH - WALL_RANGE, HEIGHT])
    return lo + rng.random(lo.shape) * (hi - lo)


def _write_data(path: Path, pos: np.ndarray) -> None:
    """LIGGGHTS data file (atom_style granular: id type diameter density x y z)."""
    head = (f"FCC parcels, warm start (cases/fluidized-bed)\n\n{len(pos)} atoms\n1 atom types\n\n"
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


def _write_variant(case_dir: Path, run_dir: Path, v: dict[str, Any], u0: float, seed: int) -> dict[str, Any]:
    """Copy the templates to run_dir and fill in mesh, probes, inlet, packing, parcels, DEM variables."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    shutil.copytree(case_dir, run_dir, ignore=shutil.ignore_patterns("output", "results", "README.md"))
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
    end = v["end"]
    (cfd / "system" / "controlDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"
        "application bgkParcelFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {end};\ndeltaT {CFD_DT};\nwriteControl runTime;\nwriteInterval {end};\n"
        "purgeWrite 0;\nwriteFormat ascii;\nwritePrecision 10;\nwriteCompression off;\ntimeFormat general;\n"
        "timePrecision 6;\nrunTimeModifiable false;\nadjustTimeStep no;\nfunctions\n{\n"
        + _probes("probesP", "p", v["p_every"], _centres(cells, [0, nz - 1]))
        + _probes("probesAlpha", "alpha.air", v["alpha_every"], _centres(cells)) + "}\n")
    u_file = cfd / "0" / "U"
    table = [(0.0, 0.0), (RAMP, u0)] + ([(end, u0)] if end > RAMP else [])
    u_file.write_text(u_file.read_text().replace(
        "INLET_TABLE", "\n".join(f"            ({t!r} (0 0 {u!r}))" for t, u in table)))
    props = cfd / "constant" / "couplingProperties"
    text = props.read_text()
    for key, val in PACKING.items():
        text = text.replace({"alphaPacked": "ALPHA_PACKED", "pSolid": "P_SOLID", "beta": "BETA", "eps": "EPS",
                             "maxAcceleration": "MAX_ACCELERATION"}[key], repr(val))
    text = text.replace("SMOOTHING", repr(KERNEL_RADIUS * min(WIDTH / nx, WIDTH / ny, lay["dz"])))
    props.write_text(text.replace("NDIV", str(KERNEL_DIVISIONS)))
    m = particle_mass()
    variables = dict(np=lay["np"], ms=m, rho=RHO_P, width=w, height=h, zdist=lay["zdist"], ztop=h,
                     wallk=0.5 * m * WALL_OMEGA**2, wallrc=WALL_RANGE, skin=1e-3, closepack=CLOSEPACK,
                     ks=RATE[0], kl=RATE[1], rr=RATE[2], thermoevery=INTERVAL * 10,
                     snapevery=round(v["snap_every"] / DEM_DT))
    toml = (run_dir / "coupled.toml").read_text()
    toml = toml.replace("[dem]\n", "[dem]\nvariables = { %s }\n" % ", ".join(f"{k} = {val!r}" for k, val in variables.items()))
    toml = re.sub(r"timestep = .*", f"timestep = {DEM_DT!r}", toml)
    toml = re.sub(r"interval = .*", f"interval = {INTERVAL}", toml)
    (run_dir / "coupled.toml").write_text(toml)
    _write_data(run_dir / "dem" / "parcels.data", _parcels(cells, v["per_cell"], lay["layers"], seed))
    return lay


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
    """Bed pressure drop and height (time means from average_from), solid-fraction profile, max theta."""
    nx, ny, nz = v["cells"]
    post = run_dir / "cfd" / "postProcessing"
    tp, p = read_probes(post / "probesP" / "0" / "p")
    ta, a = read_probes(post / "probesAlpha" / "0" / "alpha.air")
    z = (np.arange(nz) + 0.5) * lay["dz"]
    p_l = p.reshape(len(tp), 2, nx * ny).mean(axis=2)
    dp_bed = RHO_F * (p_l[:, 0] - p_l[:, 1]) - RHO_F * G * (z[-1] - z[0])
    theta = 1.0 - a.reshape(len(ta), nz, nx * ny).mean(axis=2)
    t0 = v["average_from"]
    sel_p, sel_a = tp > t0 + 1e-9, ta > t0 + 1e-9
    heights = {f"theta_{thr}": bed_surface(theta, z, thr) - lay["zdist"] for thr in SURFACE_THETA}
    pk = np.loadtxt(post / "bgkParcelCoupling" / "0" / "packing.dat", ndmin=2)
    sel_k = pk[:, 0] > t0 + 1e-9
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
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
        "packing_force_z_over_weight": float(pk[sel_k, 6].mean() / (INVENTORY * G)),
        "wall_force_z_over_weight": float(-lay["np"] * th["walls[3]"][th["Time"] > t0].mean() / (INVENTORY * G)),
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
    snaps = read_dump(run_dir / "dem" / "snap.txt")
    res["dem_final_z_max"] = float(snaps[-1][1]["z"].max())
    return res


def run(case_dir: Path, *, quick: bool = False, variants: list[str] | None = None,
        quiet: bool = False, analyse_only: bool = False) -> dict[str, Any]:
    """Run the bed before injection; write ``results/results[-quick].json`` and ``results/fluidized-bed[-quick].png``.

    Parameters
    ----------
    case_dir
        The case folder (cases/fluidized-bed).
    quick
        Run the ``quick`` variant (smoke test) instead of ``coarse``.
    variants
        Explicit variant names (overrides ``quick``).
    quiet
        No progress lines.
    analyse_only
        Analyse the existing ``output/<variant>`` again (no run; the wall time is taken
        from the previous results file).
    """
    names = variants or (["quick"] if quick else ["coarse"])
    tag = "-quick" if names == ["quick"] else ""
    out, res_dir = case_dir / "output", case_dir / "results"
    out.mkdir(exist_ok=True)
    res_dir.mkdir(exist_ok=True)
    u0 = U_L3
    results: dict[str, Any] = {
        "case": "fluidized-bed", "stage": "bed before injection (L3 start-up)", "quick": quick,
        "command": f"bgkcfd run-case cases/{case_dir.name}" + (" --quick" if quick else ""), **machine(),
        "particles": {"d": D, "rho": RHO_P, "inventory": INVENTORY, "closepack": CLOSEPACK},
        "gas": {"rho": RHO_F, "nu": NU, "u0": u0, "inlet_ramp": RAMP}, "column": {"width": WIDTH, "height": HEIGHT},
        "drag": "WenYu", "void_fraction_model": "centre", "packing": {"model": "HarrisCrighton", **PACKING},
        "collision": {"rate": list(RATE), "species": 0}, "dem_dt": DEM_DT, "cfd_dt": CFD_DT,
        "coupling_interval": INTERVAL, "weight_per_area": weight_per_area(), "wen_yu_umf": wen_yu_umf(),
        "homogeneous_voidage_wen_yu": homogeneous_voidage(u0),
        "homogeneous_bed_height": INVENTORY / (RHO_P * WIDTH**2 * (1 - homogeneous_voidage(u0))),
        "variants": {}}
    for name in names:
        v = VARIANTS[name]
        run_dir = out / name
        if analyse_only:
            lay = layout(v["cells"], v["per_cell"])
            old = json.loads((res_dir / f"results{tag}.json").read_text())
            wall = old["variants"][name]["wall_time"]
            results["command"] = old["command"]
            results["analysed_by"] = f"bgkcfd.cases.fluidized_bed.run(..., analyse_only=True)"
        else:
            lay = _write_variant(case_dir, run_dir, v, u0, seed=15485863)
            start = time.monotonic()
            run_coupled(run_dir, progress=None if quiet else sys.stderr)
            wall = time.monotonic() - start
        res = analyse(run_dir, v, lay)
        res.update(settings={k: val for k, val in v.items()}, layout=lay, wall_time=wall,
                   weight_error=res["dp_bed_over_weight"] - 1)
        results["variants"][name] = res
    (res_dir / f"results{tag}.json").write_text(json.dumps(results, indent=1))
    plot(results, res_dir / f"fluidized-bed{tag}.png")
    return results


def plot(results: dict[str, Any], path: Path) -> None:
    """Pressure drop and bed height against time, time-mean solid-fraction profile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    weight = results["weight_per_area"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for name, r in results["variants"].items():
        s = r["series"]
        t0 = r["settings"]["average_from"]
        axes[0].plot(s["t_p"], s["dp_bed"], lw=0.6, label=f"{name}: mean {r['dp_bed']['mean']:.0f} Pa "
                     f"({r['weight_error'] * 100:+.1f} %)")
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
                title=f"bed pressure drop, U0 = {results['gas']['u0'] * 100:.1f} cm/s")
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
