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
--write-results also renders the numbers of coupling_interval.md (its ci-*
blocks) and of validation/speed-accuracy.md (its speed-coupling-* blocks and
the summary table) from the JSON (`render`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import provenance, read_dump, read_thermo, run_coupled
from bgkcfd._report import DASH, _pc, _pc_span, _sig, _table, results_line, write_blocks
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, results_of
from bgkcfd.benchmarks._speed_accuracy import SPEED_ACCURACY, from_note, render_summary
from bgkcfd.cases import settling

HERE = Path(__file__).resolve().parent
REPORT = HERE / "coupling_interval.md"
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
    add_output_options(p, "coupling_interval", out="prefix of the JSON and PNG files",
                       renders="the ci-* blocks of validation/benchmarks/coupling_interval.md, the speed-coupling-* "
                               "blocks and the summary of validation/speed-accuracy.md")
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
    if target.committed:
        render()


# ------------------------------------------------------------------ the report

FLOOR = 0.05  # windows of at least this many tau_p are at the start-up floor of the wall time (CFD dt = W)


def _w(ratio: float) -> str:
    """A window in tau_p as the report shows it: 0.000993 -> 0.001, 0.199 -> 0.2, 2.98 -> 3."""
    return f"{ratio:.1g}"


def _span(values: list[float], fmt: Callable[[float], str] = _sig) -> str:
    """Smallest–largest of ``values`` (one value if both print alike)."""
    low, high = fmt(min(values)), fmt(max(values))
    return low if low == high else f"{low}{DASH}{high}"


def _series(scene: dict[str, Any], *, lag: int = 0, fixed: bool = False) -> dict[str, Any] | None:
    """The series of a scene: CFD dt = W (``fixed`` False) or held fixed, in lock step or with ``lag``."""
    return next((e for e in scene["series"].values() if e["lag"] == lag and (e["cfd_dt"] != "W") == fixed), None)


def _v_t(scene: dict[str, Any]) -> float:
    """The reference's final settling speed [m/s]."""
    return -scene["reference"]["vz"][-1]


def _runs_table(tau: float, scene: dict[str, Any], entry: dict[str, Any], gas: bool) -> str:
    """Errors and costs per window of one series, the reference's costs in the first column."""
    ref, runs = scene["reference"], entry["runs"]
    keys = [("v(t) rms", "v_rms"), ("v(t) max", "v_max"), ("v final", "v_terminal")]
    if gas:
        keys.append(("u_f(t) max", "u_gas_max"))
    rows = [[label, DASH, *(_sig(r["errors"][key]) for r in runs)] for label, key in keys]
    rows += [[label, _sig(ref[key]), *(_sig(r[key]) for r in runs)]
             for label, key in (("wall [s]", "wall_s"), ("in exchanges [s]", "exchange_s"))]
    header = ["W/τ_p", f"{_w(ref['window'] / tau)} (ref)", *(_w(r["window"] / tau) for r in runs)]
    return "\n".join(_table(header, rows))


def block_run(results: dict[str, Any]) -> str:
    """``ci-run``: where the committed results come from and how long the command took."""
    return results_line(results, f"{results['wall_total_s']:.0f} s wall for the command")


def block_scenes(results: dict[str, Any]) -> str:
    """``ci-scenes``: the speeds the references reach, tau_p and the run's length."""
    tau, scenes = results["tau_p"], results["scenes"]
    text = ""
    if "cloud" in scenes:
        cloud = scenes["cloud"]["reference"]
        text = (f"In the reference runs the cloud's parcels end at {-cloud['vz'][-1]:.2f} m/s and the gas at them at "
                f"{-cloud['ufz'][-1]:.2f} m/s"
                + (f", against {_v_t(scenes['parcel']):.2f} m/s for the single parcel" if "parcel" in scenes else "")
                + ", so the coupling is two-way. ")
    return text + (f"τ_p = m/Ksl at the single parcel's terminal slip = {tau:.3f} s. The run lasts "
                   f"{results['end']:g} s ≈ {results['end'] / tau:.0f} τ_p; DEM dt = {_sig(results['dem_dt'], 1)} s "
                   "throughout.")


def block_parcel(results: dict[str, Any]) -> str:
    """``ci-parcel``: the single parcel with CFD dt = W, and how still its gas stays."""
    scene = results["scenes"].get("parcel")
    entry = scene and _series(scene)
    if not scene or not entry:
        return "The parcel scene was not run."
    gas = max(abs(u) for u in scene["reference"]["ufz"]) / _v_t(scene)
    return (f"One-way in effect: the gas at the parcel stays below {_sig(gas, 1)} v_t in the reference.\n\n"
            + _runs_table(results["tau_p"], scene, entry, gas=False))


def block_parcel_order(results: dict[str, Any]) -> str:
    """``ci-parcel-order``: the order of the error in W and the overshoot of the longest windows."""
    scene = results["scenes"].get("parcel")
    entry = scene and _series(scene)
    if not scene or not entry:
        return "The parcel scene was not run."
    tau, v_t = results["tau_p"], _v_t(scene)
    short = [r for r in entry["runs"] if r["window"] / tau <= 0.5 * (1 + 1e-6)]
    w = np.array([r["window"] / tau for r in short])
    e = np.array([r["errors"]["v_rms"] for r in short])
    slope = float(np.polyfit(np.log(w), np.log(e), 1)[0]) if len(short) > 1 else math.nan
    order = "first order in W" if 0.8 < slope < 1.25 else f"of order {slope:.1f} in W"
    long = [r for r in entry["runs"] if r["window"] / tau >= 1.5]
    text = (f"The error is {order} up to W ≈ {_w(w.max())} τ_p: a log-log slope of {slope:.2f} from "
            f"{_w(w.min())} to {_w(w.max())} τ_p, v(t) rms / (W/τ_p) = {_span(list(e / w))}.")
    if long:
        text += " The parcel overshoots to " + " and ".join(
            f"{max(-v for v in r['vz']) / v_t:.2f} v_t at W = {_w(r['window'] / tau)} τ_p" for r in long) + "."
    return text


def block_cloud(results: dict[str, Any]) -> str:
    """``ci-cloud``: the two-way cloud with CFD dt = W."""
    scene = results["scenes"]["cloud"]
    return _runs_table(results["tau_p"], scene, _series(scene), gas=True)


def block_cloud_notes(results: dict[str, Any]) -> str:
    """``ci-cloud-notes``: how the cloud's error behaves below and above its 1 % window, and u_f."""
    tau, entry = results["tau_p"], _series(results["scenes"]["cloud"])
    limit = entry["rule_v_rms_0.01"]
    runs = entry["runs"]
    within = [r["errors"]["v_rms"] for r in runs if limit is not None and r["window"] / tau <= limit * (1 + 1e-6)]
    beyond = [r for r in runs if limit is None or r["window"] / tau > limit * (1 + 1e-6)]
    text = (f"Every window up to {_w(limit)} τ_p keeps v(t) within {_pc_span(min(within), max(within))} rms. "
            if within else "No window keeps v(t) within 1 % rms. ")
    if beyond:
        text += "Beyond, the error grows with W: " + ", ".join(
            f"{_pc(r['errors']['v_rms'])} at {_w(r['window'] / tau)} τ_p" for r in beyond) + ". "
    gas = [r["errors"]["u_gas_max"] for r in runs]
    return text + f"u_f(t) max is off by {_pc_span(min(gas), max(gas))} at the windows tried."


def block_cloud_fixed(results: dict[str, Any]) -> str:
    """``ci-cloud-fixed``: the cloud with the CFD dt held fixed."""
    scene = results["scenes"]["cloud"]
    entry = _series(scene, fixed=True)
    return "The fixed-CFD-dt series was not run." if entry is None else _runs_table(
        results["tau_p"], scene, entry, gas=True)


def block_cloud_fixed_notes(results: dict[str, Any]) -> str:
    """``ci-cloud-fixed-notes``: what the fixed CFD dt costs and its error next to CFD dt = W."""
    tau, scene = results["tau_p"], results["scenes"]["cloud"]
    fixed, free = _series(scene, fixed=True), _series(scene)
    if fixed is None:
        return "The fixed-CFD-dt series was not run."
    walls = [r["wall_s"] for r in fixed["runs"]]
    text = (f"With the CFD at {results['end'] / fixed['cfd_dt']:.0f} steps the wall time is "
            f"{_span(walls, lambda x: f'{x:.1f}')} s at every window, against {scene['reference']['wall_s']:.1f} s "
            "for the reference with an exchange every DEM step.")
    by_window = {round(r["window"], 12): r for r in free["runs"]}
    pairs = [(r, by_window[round(r["window"], 12)]) for r in fixed["runs"] if round(r["window"], 12) in by_window]
    if pairs:
        larger = [a["errors"]["v_rms"] > b["errors"]["v_rms"] for a, b in pairs]
        upto = next((i for i, x in enumerate(larger) if not x), len(larger))
        where = ("at every window" if upto == len(pairs) else "at no window" if upto == 0 else
                 f"up to W = {_w(pairs[upto - 1][0]['window'] / tau)} τ_p")
        text += (f" Its v(t) rms error is larger than with CFD dt = W {where}: " + ", ".join(
                     f"{_pc(a['errors']['v_rms'])} against {_pc(b['errors']['v_rms'])} at {_w(a['window'] / tau)} τ_p"
                     for a, b in pairs) + ".")
    return text


def block_lag(results: dict[str, Any]) -> str:
    """``ci-lag``: lag 1 against lock step at the same windows (CFD dt = W), per scene, and their 1 % rules."""
    tau = results["tau_p"]
    parts = []
    for name, scene in results["scenes"].items():
        lag, lock = _series(scene, lag=1), _series(scene)
        if lag is None:
            continue
        by_window = {round(r["window"], 12): r for r in lock["runs"]}
        runs = [(r, by_window.get(round(r["window"], 12))) for r in lag["runs"]]
        rows = []
        for label, key in (("v(t) rms", "v_rms"), ("v(t) max", "v_max")):
            rows.append([f"{label}, lag 1", *(_sig(a["errors"][key]) for a, _ in runs)])
            rows.append([f"{label}, lock step", *(_sig(b["errors"][key]) if b else DASH for _, b in runs)])
        rows.append(["wall [s], lag 1", *(_sig(a["wall_s"]) for a, _ in runs)])
        rows.append(["wall [s], lock step", *(_sig(b["wall_s"]) if b else DASH for _, b in runs)])
        parts += [f"*{name}*:", "", *_table(["W/τ_p", *(_w(a["window"] / tau) for a, _ in runs)], rows), "",
                  f"≤ 1 % rms of v(t) up to W = {_w(lag['rule_v_rms_0.01']) if lag['rule_v_rms_0.01'] else DASH} "
                  f"τ_p with lag 1, against {_w(lock['rule_v_rms_0.01']) if lock['rule_v_rms_0.01'] else DASH} τ_p "
                  "in lock step.", ""]
    return "\n".join(parts) if parts else "The lag 1 series was not run."


def _limit(results: dict[str, Any], key: str) -> float | None:
    """The largest window [τ_p] within a rule of the CFD dt = W series in every scene (the results' ``rule_*``
    key ``key``; None if a scene has none)."""
    values = [_series(s)[key] for s in results["scenes"].values()]
    return None if None in values else min(values)


def _fixed_is_worse(results: dict[str, Any]) -> bool | None:
    """Whether the cloud with the CFD dt held fixed keeps 1 % rms of v(t) up to a shorter window than with
    CFD dt = W (None if that series did not run)."""
    cloud = results["scenes"].get("cloud")
    fixed = cloud and _series(cloud, fixed=True)
    if not fixed:
        return None
    return (fixed["rule_v_rms_0.01"] or 0) < (_series(cloud)["rule_v_rms_0.01"] or 0)


def block_rule(results: dict[str, Any]) -> str:
    """``ci-rule``: the largest windows within 1 % and 5 % (the results' ``rule_*`` keys), the cost of CFD dt = W."""
    tau, scenes = results["tau_p"], results["scenes"]
    free = {name: _series(s) for name, s in scenes.items()}

    def at(name: str, ratio: float | None, key: str) -> str:
        run = next((r for r in free[name]["runs"] if ratio is not None and math.isclose(r["window"] / tau, ratio)),
                   None)
        return _pc(run["errors"][key]) if run else DASH

    rms, top, rms5 = (_limit(results, key) for key in ("rule_v_rms_0.01", "rule_v_max_0.01", "rule_v_rms_0.05"))
    both = "both scenes" if len(scenes) == 2 else "the " + " and ".join(scenes) + " scene"
    lines = [f"* **W ≤ {_w(rms)} τ_p for ≤ 1 % rms error in v(t)** in {both} ("
             + ", ".join(f"{at(n, rms, 'v_rms')} {n}" for n in scenes) + f"); W ≤ {_w(top)} τ_p for ≤ 1 % max."
             if rms and top else "* No window tried keeps v(t) within 1 % in every scene."]
    if rms5:
        long = [r["errors"]["v_max"] for e in free.values() for r in e["runs"] if r["window"] / tau >= 1.5]
        lines.append(f"* W ≤ {_w(rms5)} τ_p for ≤ 5 % rms (" + ", ".join(
            f"{n} up to {_w(e['rule_v_rms_0.05'])} τ_p" for n, e in free.items()) + ")"
                     + (f"; from 2 τ_p on expect {_pc_span(min(long), max(long))} max and an overshoot of the "
                        "terminal speed." if long else "."))
    if "cloud" in scenes and (fixed := _series(scenes["cloud"], fixed=True)):
        limit = fixed["rule_v_rms_0.01"]
        lines.append(f"* Holding the CFD dt at {_sig(fixed['cfd_dt'], 1)} s while the window grows "
                     + ("is worse" if _fixed_is_worse(results) else "is not better")
                     + ": ≤ 1 % rms of the cloud's v(t) only up to "
                     + (f"{_w(limit)} τ_p." if limit else "no window tried."))
    if "parcel" in scenes:
        terminal = [r["errors"]["v_terminal"] for r in free["parcel"]["runs"] if r["window"] / tau <= 1 + 1e-6]
        lines.append(f"* The terminal velocity of a single parcel moves by ≤ {_pc(max(terminal))} up to W = 1 τ_p, "
                     "because a parcel at terminal slip has a Ksl that no longer changes.")
    if "cloud" in scenes:
        gas = free["cloud"]["rule_u_gas_max_0.01"]
        lines.append("* The cloud's u_f(t) is " + (f"within 1 % up to {_w(gas)} τ_p." if gas else
                                                   "off by more than 1 % at every window (above: a poor measure "
                                                   "here)."))
    floors = [r["wall_s"] for e in free.values() for r in e["runs"] if r["window"] / tau >= FLOOR * (1 - 1e-6)]
    refs = ", ".join(f"{s['reference']['wall_s']:.1f} s ({n})" for n, s in scenes.items())
    lines.append(f"* CFD dt = W is also the cheap choice: the wall time falls from {refs} at "
                 f"{_w(next(iter(scenes.values()))['reference']['window'] / tau)} τ_p to "
                 f"{_span(floors, lambda x: f'{x:.1f}')} s from {FLOOR:g} τ_p up, the start-up floor.")
    return "\n".join(lines)


def summary_row(results: dict[str, Any], exchange: str) -> list[str]:
    """The coupling interval's row of the summary table of speed-accuracy.md: what fewer exchanges buy
    (``exchange``, from coupling_cost) and the windows within 1 % rms and max of v(t) in every scene (the
    results' ``rule_*`` keys, as ``ci-rule``).

    Parameters
    ----------
    results
        The coupling_interval results.
    exchange
        What an exchange costs (`coupling_cost.exchange_in_dem_steps`).
    """
    rms, top = _limit(results, "rule_v_rms_0.01"), _limit(results, "rule_v_max_0.01")
    rule = (f"window ≤ {_w(rms)} τ_p → ≤ 1 % rms in v(t)" + (f" (≤ {_w(top)} τ_p for 1 % max)" if top else "")
            if rms else "no window tried keeps v(t) within 1 % rms in every scene")
    if _fixed_is_worse(results):
        rule += "; CFD step = window"
    return ["coupling interval", exchange, rule]


#: the blocks of speed-accuracy.md's coupling-interval part: the note's blocks they show
OVERVIEW = {"speed-coupling-run": ["ci-run", "ci-scenes"], "speed-coupling-parcel": ["ci-parcel"],
            "speed-coupling-cloud": ["ci-cloud"], "speed-coupling-fixed": ["ci-cloud-fixed"],
            "speed-coupling-rule": ["ci-rule"], "speed-coupling-lag": ["ci-lag"]}


def render(report: Path = REPORT, results: Path | None = None, overview: Path = SPEED_ACCURACY) -> None:
    """The numbers of ``report`` and of its part of ``overview`` from the results (default: the committed
    ``coupling_interval.json``): every ``ci-*`` block of the note (provenance, the speeds of the references,
    the tables, the notes and the rule), the ``speed-coupling-*`` blocks of the overview (`OVERVIEW`: made of
    the note's) and the overview's summary table (`render_summary`).

    Parameters
    ----------
    report
        The Markdown note holding the ``ci-*`` blocks.
    results
        The results file to render.
    overview
        The Markdown report holding the ``speed-coupling-*`` blocks and the summary (speed-accuracy.md).
    """
    r = json.loads((results or COMMITTED / "coupling_interval.json").read_text())
    note = {
        "ci-run": block_run(r), "ci-scenes": block_scenes(r), "ci-parcel": block_parcel(r),
        "ci-parcel-order": block_parcel_order(r), "ci-cloud": block_cloud(r), "ci-cloud-notes": block_cloud_notes(r),
        "ci-cloud-fixed": block_cloud_fixed(r), "ci-cloud-fixed-notes": block_cloud_fixed_notes(r),
        "ci-lag": block_lag(r), "ci-rule": block_rule(r)}
    write_blocks(report, note, "ci-")
    write_blocks(overview, from_note(note, OVERVIEW), "speed-coupling-")
    render_summary(overview, {"coupling_interval": results})


if __name__ == "__main__":
    main()
