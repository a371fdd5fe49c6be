"""Accuracy cost of the coupling interval: parcels accelerating to terminal velocity, two-way coupled.

    python validation/benchmarks/coupling_interval.py [--quick] [--write-results | --out PREFIX]

Scenes (LIGGGHTS + bgkParcelFoam, the templates of cases/settling written by
its driver, ``settling._write_variant``; only the parcels and the thermo
output are changed in each copy):

* ``parcel``: one 150 um parcel (rho_p = 2500 kg/m^3, Wen-Yu, Re ~ 10 at
  terminal velocity) released from rest in still air in the 1 m column of
  the settling case's ``finite-re`` variant, widened to 3 x 3 x 50 cells of 2 cm;
* ``cloud``: 40 such parcels of N_p = 300 in a block inside the middle column
  of cells (theta_p ~ 7e-4 per cell, mass loading ~ 1.4): the cloud drags the
  gas down in its column, the gas returns up the others, and the parcels fall
  faster than alone.

Knob: the coupling window W = interval x DEM dt at a fixed DEM dt = 1e-4 s,
from 0.001 tau_p to 3 tau_p. First series: CFD dt = W (the cheapest choice;
run_coupled requires a whole number of CFD steps per window). Second series
(cloud): CFD dt held at 1e-4 s, so that only the coupling lag changes.
tau_p = m / Ksl at the terminal slip of a single parcel (the drag law's
response time, 0.10 s). Reference: W = CFD dt = DEM dt = 1e-4 s (exchange
every DEM step), the same model converged in W.

Errors, relative to the reference's final settling speed v_t: the mean
parcel velocity history v(t) (rms and max over the run, sampled every 5 ms by
thermo), the final velocity, and (cloud) the mean gas velocity the parcels
see, u_f(t) (max over the run). Cost: wall time of the coupled run, DEM wall
time in exchanges (fix cfd/coupling's global vector element 8), OpenFOAM's
ExecutionTime. Writes coupling_interval.json and coupling_interval.png into
output/ next to this script (ignored by git), the committed ones next to it
with --write-results, or PREFIX.json and PREFIX.png with --out.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import provenance, read_dump, read_thermo, run_coupled
from bgkcfd.benchmarks._outputs import add_output_options, results_of
from bgkcfd.cases import settling

HERE = Path(__file__).resolve().parent
CASE = HERE.parents[1] / "cases" / "settling"
DEM_DT = 1e-4  # DEM time step [s], fixed for all windows
SAMPLE = 50  # thermo output every SAMPLE DEM steps (5 ms), the same for every window
END = 0.6  # simulated time [s], ~6 tau_p; a whole number of every window below

# the settling case's finite-re variant: 150 um, Re ~ 10, a 1 m column of 2 x 2 x 50 cells
# widened to 3 x 3 columns of cells so that a cloud can ride in the middle one
BASE: dict[str, Any] = dict(settling.VARIANTS["finite-re"], end=END, dem_dt=DEM_DT, width=0.06, cells=(3, 3, 50))

SCENES: dict[str, dict[str, Any]] = {
    "parcel": dict(n=1, np=1),
    # 40 parcels of N_p = 300 in a 1.4 cm x 1.4 cm x 8 cm block inside the middle column of cells:
    # theta_p ~ 6.6e-4 per cell, mass loading theta_p rho_p / rho_f ~ 1.4 there
    "cloud": dict(n=40, np=300),
}

WINDOWS = [1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.3]  # [s]; the first: reference
# second series (cloud only: the single parcel leaves the gas at rest, so its CFD dt does not matter):
# the CFD dt held at FIXED_CFD_DT, the windows below
FIXED_CFD_DT, FIXED_WINDOWS = 1e-4, [1e-3, 5e-3, 2e-2, 0.1, 0.2, 0.3]
QUICK_WINDOWS = [2e-4, 1e-3, 1e-2, 0.1, 0.3]
QUICK_FIXED_CFD_DT, QUICK_FIXED_WINDOWS = 2e-4, [1e-2, 0.3]
# third series: fix cfd/coupling's lagged mode (lag 1), CFD dt = W
LAG_WINDOWS, QUICK_LAG_WINDOWS = [1e-3, 5e-3, 2e-2, 0.1], [1e-2, 0.1]


def tau_p() -> float:
    """Response time m / Ksl of a single parcel at its terminal slip (drag law of BASE), [s]."""
    slip = settling.terminal_slip(BASE["drag"], 1.0, BASE["d"], BASE["rho"])
    return slip / (settling.G * (1.0 - settling.RHO_F / BASE["rho"]))


def parcel_positions(n: int, width: float, height: float, seed: int) -> np.ndarray:
    """Release positions (n x 3): one parcel on the axis, or a cloud in the first column of cells.

    The cloud fills x, y in [0.38, 0.62] width (inside the middle of 3 x 3
    columns) and z in [0.87, 0.95] height.
    """
    if n == 1:
        return np.array([[0.5 * width, 0.5 * width, BASE["release"] * height]])
    rng = np.random.default_rng(seed)
    xy = (0.38 + 0.24 * rng.random((n, 2))) * width
    z = (0.87 + 0.08 * rng.random(n)) * height
    return np.column_stack([xy, z])


def write_run(run_dir: Path, scene: str, window: float, cfd_dt: float, seed: int, lag: int = 0) -> None:
    """One coupled case folder: the settling templates with this scene, window and CFD time step;
    ``lag 1``: fix cfd/coupling's lagged mode (the DEM integrates a window with the answer to the
    previous one while the CFD solves this one)."""
    interval = round(window / DEM_DT)
    v = dict(BASE, **SCENES[scene], cfd_dt=cfd_dt, interval=interval)
    settling._write_variant(CASE, run_dir, v, seed=seed)
    pos = parcel_positions(v["n"], v["width"], v["height"], seed)
    (run_dir / "dem" / "parcels.in").write_text(
        "".join(f"create_atoms 1 single {x!r} {y!r} {z!r} units box\n" for x, y, z in pos.tolist()))
    deck = (run_dir / "dem" / "in.dem").read_text()
    deck = deck.replace("thermo_style custom step time c_vz",
                        "compute ufz all reduce ave f_cfd[4]\nthermo_style custom step time c_vz c_ufz")
    deck = re.sub(r"^thermo \$\{interval\}$", f"thermo {SAMPLE}", deck, flags=re.M)
    if "lag ${lag}" not in deck:
        raise RuntimeError(f"{CASE}/dem/in.dem: fix cfd/coupling has no 'lag ${{lag}}'; update write_run")
    deck = deck.replace("lag ${lag}", f"lag {lag}")
    if f"thermo {SAMPLE}" not in deck or "c_ufz" not in deck:
        raise RuntimeError(f"{CASE}/dem/in.dem: thermo lines changed; update write_run")
    (run_dir / "dem" / "in.dem").write_text(deck)


def run_one(run_dir: Path, scene: str, window: float, cfd_dt: float, seed: int, lag: int = 0) -> dict[str, Any]:
    """Write and run one case (``lag``: see write_run); return its histories and costs."""
    write_run(run_dir, scene, window, cfd_dt, seed, lag)
    start = time.monotonic()
    run_coupled(run_dir, progress=None)
    wall = time.monotonic() - start
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    log = (run_dir / "dem" / "log.liggghts").read_text()
    loop = float(re.findall(r"Loop time of ([0-9.eE+-]+) on", log)[-1])
    cfd_times = re.findall(r"^ExecutionTime = ([0-9.eE+-]+) s", (run_dir / "cfd" / "log.bgkParcelFoam").read_text(),
                           re.M)
    _, snap = read_dump(run_dir / "dem" / "final.txt")[-1]
    if len(snap["id"]) != SCENES[scene]["n"]:
        raise RuntimeError(f"{run_dir}: {len(snap['id'])} of {SCENES[scene]['n']} parcels left in the DEM box")
    return {"window": window, "interval": round(window / DEM_DT), "cfd_dt": cfd_dt, "lag": lag,
            "wall_s": wall, "dem_loop_s": loop, "exchange_s": float(th["cfd[8]"][-1]),
            "exchanges": int(th["cfd[1]"][-1]), "cfd_execution_s": float(cfd_times[-1]) if cfd_times else None,
            "time": th["Time"].tolist(), "vz": th["vz"].tolist(), "ufz": th["ufz"].tolist()}


def errors(run: dict[str, Any], ref: dict[str, Any]) -> dict[str, float]:
    """Errors of one run against the reference, relative to the reference's final settling speed."""
    t, tr = np.array(run["time"]), np.array(ref["time"])
    if t.shape != tr.shape or np.abs(t - tr).max() > 1e-9:
        raise RuntimeError("runs sampled at different times")
    v, vr = -np.array(run["vz"]), -np.array(ref["vz"])
    u, ur = -np.array(run["ufz"]), -np.array(ref["ufz"])
    vt = vr[-1]
    dv = (v - vr) / vt
    return {"v_rms": float(np.sqrt(np.mean(dv**2))), "v_max": float(np.abs(dv).max()),
            "v_terminal": float(abs(v[-1] / vt - 1.0)), "u_gas_max": float(np.abs(u - ur).max() / vt),
            "u_gas_final": float(abs(u[-1] - ur[-1]) / vt)}


def rule(windows: list[float], err: list[float], tau: float, target: float) -> float | None:
    """Largest window (in tau_p) from which on down every measured window has error <= target."""
    best = None
    for w, e in sorted(zip(windows, err)):
        if e > target:
            break
        best = w / tau
    return best




def plot(results: dict[str, Any], path: Path) -> None:
    """Per scene: v(t) and u_f(t) per window; error against window; error against wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(results["scenes"])
    tau = results["tau_p"]
    fig, axes = plt.subplots(len(scenes), 3, figsize=(15, 4.0 * len(scenes)), squeeze=False)
    for row, name in zip(axes, scenes):
        sc = results["scenes"][name]
        runs = [sc["reference"]] + sc["series"]["cfd_dt = W"]["runs"]
        cmap = plt.get_cmap("viridis")
        for k, r in enumerate(runs):
            c = cmap(k / max(1, len(runs) - 1))
            row[0].plot(r["time"], -np.array(r["vz"]), color=c, lw=1, label=f"W = {r['window'] / tau:.3g} tau_p")
            row[0].plot(r["time"], -np.array(r["ufz"]), color=c, lw=0.8, ls="--")
        row[0].set(xlabel="t [s]", ylabel="settling speed [m/s]",
                   title=f"{name} (CFD dt = W): parcels (solid), gas at parcels (dashed)")
        row[0].legend(fontsize=6, ncol=2)
        for series, style in zip(sc["series"], ("-", "--", ":")):
            sruns = sc["series"][series]["runs"]
            w = np.array([r["window"] for r in sruns]) / tau
            keys = [("v_rms", "v(t) rms"), ("v_max", "v(t) max")]
            if name != "parcel":
                keys.append(("u_gas_max", "u_f(t) max"))
            for (key, label), color in zip(keys, ("C0", "C1", "C2")):
                e = np.array([r["errors"][key] for r in sruns])
                row[1].loglog(w, np.maximum(e, 1e-8), "o" + style, color=color, ms=3, label=f"{label}, {series}")
            wall = np.array([r["wall_s"] for r in sruns])
            e_rms = np.array([r["errors"]["v_rms"] for r in sruns])
            row[2].loglog(wall, np.maximum(e_rms, 1e-8), "o" + style, label=f"v(t) rms, {series}")
            for x, y, r in zip(wall, e_rms, sruns):
                row[2].annotate(f"{r['window'] / tau:.2g}", (x, max(y, 1e-8)), fontsize=6)
        row[2].axvline(sc["reference"]["wall_s"], color="k", ls=":", lw=0.8, label="reference run")
        for ax in row[1:]:
            ax.axhline(0.01, color="k", ls=":", lw=0.8)
        row[1].set(xlabel="coupling window W / tau_p", ylabel="error / v_t",
                   title=f"{name}: error against the finest window")
        row[1].legend(fontsize=6)
        row[2].set(xlabel="wall time of the coupled run [s] (labels: W / tau_p)", ylabel="v(t) rms error / v_t",
                   title=f"{name}: cost against error")
        row[2].legend(fontsize=6)
        for ax in row:
            ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)




def run_scene(tmp: Path, name: str, windows: list[float], fixed: tuple[float, list[float]] | None,
              seed: int, lag_windows: list[float] | None = None) -> dict[str, Any]:
    """The reference and the series of one scene (CFD dt = W; CFD dt fixed if ``fixed``), with errors and rules.

    Parameters
    ----------
    windows
        Coupling windows [s] of the first series; the first one is the reference (CFD dt = W too).
    fixed
        (CFD dt, windows) of the second series, or None for none.
    lag_windows
        Windows of a series in fix cfd/coupling's lagged mode (``lag 1``, CFD dt = W), or None.
    """
    tau = tau_p()

    def one(w: float, dt: float, lag: int = 0) -> dict[str, Any]:
        r = run_one(tmp / f"{name}-{w:g}-{dt:g}-lag{lag}", name, w, dt, seed, lag)
        print(f"{name}: window {w:g} s = {w / tau:.3g} tau_p, cfd dt {dt:g} s, lag {lag}: wall {r['wall_s']:.1f} s, "
              f"exchanges {r['exchange_s']:.2f} s, v_end {-r['vz'][-1]:.5f} m/s", file=sys.stderr, flush=True)
        return r

    ref = one(windows[0], windows[0])
    res: dict[str, Any] = {**SCENES[name], "reference": ref, "series": {}}
    plan: dict[str, tuple[list[float], float | None, int]] = {"cfd_dt = W": (windows[1:], None, 0)}
    if fixed is not None:
        plan[f"cfd_dt = {fixed[0]:g} s"] = (fixed[1], fixed[0], 0)
    if lag_windows:
        plan["cfd_dt = W, lag 1"] = (lag_windows, None, 1)
    for series, (ws, dt, lag) in plan.items():
        runs = [one(w, w if dt is None else dt, lag) for w in ws]
        for r in runs:
            r["errors"] = errors(r, ref)
        entry: dict[str, Any] = {"cfd_dt": "W" if dt is None else dt, "lag": lag, "runs": runs}
        for key in ("v_rms", "v_max", "u_gas_max"):
            for target in (0.01, 0.05):
                entry[f"rule_{key}_{target:g}"] = rule(ws, [r["errors"][key] for r in runs], tau, target)
        res["series"][series] = entry
    return res


def print_table(results: dict[str, Any]) -> None:
    """Errors and costs per scene, series and window, on stdout."""
    tau = results["tau_p"]
    for name, sc in results["scenes"].items():
        print(f"\n{name}: reference W = {sc['reference']['window'] / tau:.3g} tau_p, wall {sc['reference']['wall_s']:.1f} s,"
              f" exchanges {sc['reference']['exchange_s']:.2f} s")
        for series, entry in sc["series"].items():
            print(f"  {series}:  W/tau_p  v_rms     v_max     v_final   u_gas_max  wall_s  exchange_s")
            for r in entry["runs"]:
                e = r["errors"]
                print(f"           {r['window'] / tau:7.3g}  " + "  ".join(
                    f"{e[key]:.2e}" for key in ("v_rms", "v_max", "v_terminal", "u_gas_max"))
                    + f"  {r['wall_s']:6.1f}  {r['exchange_s']:6.2f}")
            print("   rules (largest W/tau_p with every smaller W within): " + ", ".join(
                f"{k[5:]}: {v}" for k, v in entry.items() if k.startswith("rule_")))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="cloud scene only, 4 + 2 windows (~1.5 min)")
    add_output_options(p, "coupling_interval", out="prefix of the JSON and PNG files")
    p.add_argument("--keep", action="store_true", help="keep the run folders (printed)")
    a = p.parse_args()
    windows = QUICK_WINDOWS if a.quick else WINDOWS
    fixed = (QUICK_FIXED_CFD_DT, QUICK_FIXED_WINDOWS) if a.quick else (FIXED_CFD_DT, FIXED_WINDOWS)
    scenes = ["cloud"] if a.quick else list(SCENES)
    tmp = Path(tempfile.mkdtemp(prefix="coupling-interval-"))
    t0 = time.monotonic()
    target = results_of(a, "coupling_interval")
    command = target.command("coupling_interval", ["--quick"] if a.quick else [])
    results: dict[str, Any] = {
        **provenance(command), "tau_p": tau_p(), "dem_dt": DEM_DT, "end": END,
        "base": {k: (list(v) if isinstance(v, tuple) else v) for k, v in BASE.items()
                 if k not in ("cfd_dt", "interval", "n", "np")},
        "terminal_slip_single": settling.terminal_slip(BASE["drag"], 1.0, BASE["d"], BASE["rho"]),
        "scenes": {}}
    for name in scenes:
        results["scenes"][name] = run_scene(tmp, name, windows, fixed if name == "cloud" else None,
                                            seed=7919 + list(SCENES).index(name),
                                            lag_windows=QUICK_LAG_WINDOWS if a.quick else LAG_WINDOWS)
    results["wall_total_s"] = time.monotonic() - t0
    target.file(".json").write_text(json.dumps(results, indent=1))
    plot(results, target.file(".png"))
    print_table(results)
    print(f"\ntotal wall {results['wall_total_s']:.0f} s")
    if a.keep:
        print(f"run folders kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
