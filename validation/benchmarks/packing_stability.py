"""Whether the FCC bed keeps its weight on a finer grid: one start-up forked into coupling and packing settings.

    python validation/benchmarks/packing_stability.py [--variant medium] [--fork 1.0] [--span 1.5]
        [--forks NAME ...] [--write-results | --out PREFIX]

cases/fluidized-bed's start-up of ``--variant`` (default ``medium``: 15 x 15 x 48 cells of 1.33 cm, 67 500
parcels) runs to ``--fork`` seconds with the variant's settings, then continues from that checkpoint once
per fork for ``--span`` seconds, two forks side by side, each changing one setting:

* ``variant``: the variant as the case runs it (medium: 0.5 ms window, coupling lagged by one window);
* ``lock-step``: lag 0;
* ``window/2``: half the window (DEM steps per window halved), the lag as the variant's;
* ``lock-step,window/2``: both;
* ``eps=0.03``: the HarrisCrighton ``eps`` of the solver's default, 0.03 (the scene's before the grid
  study; its stiffest slope 13 times the 0.1's);
* ``eps=0.1``: ``eps`` 0.1, the scene's since the grid study (the fork made the choice when the scene
  held 0.03);
* ``eps=0.1,pSolid=200``: ``eps`` 0.1 with pSolid doubled;
* ``maxAcceleration=1e4``: the cap on the packing acceleration ten times higher.

Per window of 0.1 s: the bed's pressure drop over its buoyant weight (mean and standard deviation of the
probe samples), the largest cell solid fraction (packing.dat) and the number of cells above 0.6 in the
solid-fraction probes (every cell centre; 1 - alphaMin = 0.7 is the most the gas equations see), and the
largest diffusion number of the explicit packing stress, D T / dx^2 with D = theta (dtau/dtheta) / Ksl and T
the CFD step (openfoam-solver/lib/packingModels/packingModel.H), in the table for the first window after the
fork and over the whole fork, times (1 + lag), the delay of a lagged force. A bed that keeps its weight has a
pressure drop of one weight and no cell far past close pack.

Writes packing_stability.json and packing_stability.png into output/ next to this script (ignored by git),
or PREFIX.json / PREFIX.png with --out; --write-results replaces the committed ones next to this script.
The default runs take about an hour on 2 cores. --write-results also renders the table into the block
packing-stability of validation/fluidized-bed.md.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import shutil
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import provenance, replace_block, run_coupled
from bgkcfd._coupled import set_control
from bgkcfd._procs import run_in_parallel
from bgkcfd.benchmarks._outputs import add_output_options, given_arguments, results_of
from bgkcfd.benchmarks.packing_gradient import run_fork, set_end
from bgkcfd.cases import fluidized_bed as fb
from bgkcfd.cases._common import function_object_rows

HERE = Path(__file__).resolve().parent
REPORT = HERE.parents[0] / "fluidized-bed.md"
ROOT = HERE.parents[1]
CASE = ROOT / "cases" / "fluidized-bed"
WINDOW = 0.1  # s, analysis window
DENSE = 0.6   # cells above this solid fraction are counted
# fork name -> what it changes: "lag", "interval" (a factor on the variant's DEM steps per window), or a
# HarrisCrightonCoeffs entry
FORKS: dict[str, dict[str, float]] = {
    "variant": {},
    "lock-step": {"lag": 0},
    "window/2": {"interval": 0.5},
    "lock-step,window/2": {"lag": 0, "interval": 0.5},
    "eps=0.03": {"eps": 0.03},
    "eps=0.1": {"eps": 0.1},
    "eps=0.1,pSolid=200": {"eps": 0.1, "pSolid": 200.0},
    "maxAcceleration=1e4": {"maxAcceleration": 1e4},
}


def apply_fork(run_dir: Path, variant: dict[str, Any], change: dict[str, float]) -> dict[str, Any]:
    """Change one copy of the start-up as ``change`` says; returns the fork's window, lag and packing."""
    toml_path = run_dir / "coupled.toml"
    toml = toml_path.read_text()
    interval = fb.interval_of(variant)
    lag = int(variant.get("lag", 0))
    if "interval" in change:
        interval = round(interval * change["interval"])
        if interval < 1:
            raise ValueError(f"fork interval factor {change['interval']}: the variant's {fb.interval_of(variant)} "
                             "DEM steps per window would become none")
        toml = re.sub(r"(?m)^interval = \d+$", f"interval = {interval}", toml)
        set_control(run_dir / "cfd", {"deltaT": repr(interval * fb.DEM_DT)})
    if "lag" in change:
        lag = int(change["lag"])
        toml = re.sub(r"(?m)^lag = \d+$", f"lag = {lag}", toml)
    toml_path.write_text(toml)
    packing = dict(fb.PACKING)
    props = run_dir / "cfd" / "constant" / "couplingProperties"
    text = props.read_text()
    for key in ("eps", "pSolid", "maxAcceleration"):
        if key in change:
            text, n = re.subn(rf"(?m)^(\s*){key}\s+[^;]+;", rf"\g<1>{key} {change[key]!r};", text)
            if n != 1:
                raise ValueError(f"{props}: {n} '{key}' entries: expected one")
            packing[key] = change[key]
    props.write_text(text)
    return {"window": interval * fb.DEM_DT, "lag": lag, "packing": packing}


def windows(run_dir: Path, variant: dict[str, Any], t0: float, t1: float) -> list[dict[str, float]]:
    """Per analysis window from t0 to t1: pressure drop over weight (mean, std), largest cell theta, cells above
    DENSE in the solid-fraction probes (their largest count over the window's samples), the largest diffusion
number of the packing stress (packing.dat; None for runs made before it was written)."""
    nx, ny, nz = variant["cells"]
    lay = fb.layout(variant["cells"], variant["per_cell"])
    post = run_dir / "cfd" / "postProcessing"
    rows = function_object_rows(post / "probesP", "p")
    tp, p = rows[:, 0], rows[:, 1:]
    z = (np.arange(nz) + 0.5) * lay["dz"]
    layers = p.reshape(len(tp), 2, nx * ny).mean(axis=2)
    dp = (fb.RHO_F * (layers[:, 0] - layers[:, 1]) - fb.RHO_F * fb.G * (z[-1] - z[0])) / fb.weight_per_area()
    pk = function_object_rows(post / "bgkParcelCoupling", "packing.dat")
    alpha = function_object_rows(post / "probesAlpha", "alpha.air")
    ta, theta = alpha[:, 0], 1.0 - alpha[:, 1:]
    out = []
    for a in np.arange(t0, t1 - 1e-9, WINDOW):
        s = (tp > a + 1e-9) & (tp <= a + WINDOW + 1e-9)
        k = (pk[:, 0] > a + 1e-9) & (pk[:, 0] <= a + WINDOW + 1e-9)
        q = (ta > a + 1e-9) & (ta <= a + WINDOW + 1e-9)
        if not (s.any() and k.any()):
            break
        out.append({"from": float(a), "to": float(a + WINDOW), "dp_over_weight_mean": float(dp[s].mean()),
                    "dp_over_weight_std": float(dp[s].std()), "max_cell_theta": float(pk[k, 1].max()),
                    "max_diffusion_number": float(pk[k, 9].max()) if pk.shape[1] > 9 else None,
                    "cells_above_dense": int((theta[q] > DENSE).sum(axis=1).max()) if q.any() else None})
    return out


def _run_fork(folder: Path, stop: threading.Event) -> str | None:
    """Continue a fork to its end; what stopped its codes, if they stopped (a lost bed can end a run, and
    that is a result too), else None."""
    try:
        run_fork(folder, stop)
    except Exception as e:
        return f"{type(e).__name__}: {e}"
    return None


def run(variant_name: str, fork: float, span: float, names: list[str], work: Path) -> dict[str, Any]:
    """The start-up to ``fork``, then each fork to ``fork + span``, two at a time."""
    variant = fb.VARIANTS[variant_name]
    v = dict(variant, startup=fork, checkpoint=fork)
    startup = work / "startup"
    fb._write_variant(CASE, startup, v, fb.U_L3, seed=15485863)
    print(f"[packing-stability] start-up of {variant_name} to {fork:g} s", file=sys.stderr)
    run_coupled(startup, progress=None)
    settings, dirs = {}, {}
    for name in names:
        dirs[name] = work / name.replace("/", "-").replace(",", "+")
        shutil.copytree(startup, dirs[name], symlinks=True)
        settings[name] = apply_fork(dirs[name], variant, FORKS[name])
        set_end(dirs[name], fork + span)
        set_control(dirs[name] / "cfd", {"writeInterval": repr(span)})
    outcomes = run_in_parallel({name: functools.partial(_run_fork, dirs[name]) for name in names}, workers=2)
    failed = {name: why for name, why in outcomes.items() if why is not None}
    return {"startup": windows(startup, variant, max(0.0, fork - 0.5), fork),
            "forks": {name: {**settings[name], "change": FORKS[name], "failed": failed.get(name),
                             "windows": windows(dirs[name], variant, fork, fork + span)} for name in names}}


def lost_at(rows: list[dict[str, float]]) -> float | None:
    """Start of the first analysis window whose mean pressure drop is not the bed's weight (by more than the
    case's start-up tolerance), or None."""
    for r in rows:
        if abs(r["dp_over_weight_mean"] - 1.0) > fb.WEIGHT_TOLERANCE:
            return r["from"]
    return None


def render(results: dict[str, Any], report: Path = REPORT) -> None:
    """The table of ``results`` in the block ``packing-stability`` of ``report``."""
    runs = results["runs"]
    rows = ["| fork | window, coupling | eps | pSolid [Pa] | maxAcceleration [m/s²] | "
            "diffusion number D T / Δx² × (1 + lag): first window / largest | "
            "ΔP / weight, 0.1 s means: lowest – highest | "
            "largest cell θ | most cells above θ = %g | the bed |" % results["dense"],
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, f in runs["forks"].items():
        w = f["windows"]
        if not w:
            rows.append(f"| `{name}` | | | | | | no window ran | | | {f['failed'] or ''} |")
            continue
        means = [r["dp_over_weight_mean"] for r in w]
        lost = lost_at(w)
        verdict = (f"loses its weight from {lost:g} s" if lost is not None
                   else f"carries its weight to {w[-1]['to']:g} s")
        if f["failed"]:
            verdict += f"; the run stopped: {f['failed']}"
        dense = [r["cells_above_dense"] for r in w if r["cells_above_dense"] is not None]
        numbers = [r.get("max_diffusion_number") for r in w]
        delay = 1 + f["lag"]  # a lagged force is one window older
        diffusion = ("–" if None in numbers
                     else f"{numbers[0] * delay:.2f} / {max(numbers) * delay:.2f}")
        rows.append(f"| `{name}` | {f['window'] * 1e3:g} ms, {'lag %d' % f['lag'] if f['lag'] else 'lock step'} | "
                    f"{f['packing']['eps']:g} | {f['packing']['pSolid']:g} | {f['packing']['maxAcceleration']:g} | "
                    f"{diffusion} | {min(means):.2f} – "
                    f"{max(means):.2f} | {max(r['max_cell_theta'] for r in w):.2f} | "
                    f"{max(dense) if dense else '–'} | {verdict} |")
    start = runs["startup"]
    rows += ["", f"Variant `{results['variant']}` ({' × '.join(str(c) for c in results['cells'])} cells), forked at "
             f"{results['fork']:g} s for {results['span']:g} s; before the fork the start-up's ΔP / weight was "
             f"{min(r['dp_over_weight_mean'] for r in start):.2f} – {max(r['dp_over_weight_mean'] for r in start):.2f} "
             f"and its largest cell θ {max(r['max_cell_theta'] for r in start):.2f}. Commit {results['commit'][:10]}"
             f"{' (modified tree)' if results.get('dirty') else ''}; `{results['command']}`; load average before "
             f"{results['load_average'] or 'not recorded'}, after "
             f"{results.get('load_average_after') or 'not recorded'}. "
             "Picture: `validation/benchmarks/packing_stability.png`."]
    replace_block(report, "packing-stability", "\n".join(rows))


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    series = [("start-up", results["runs"]["startup"], "k")] + [
        (name, f["windows"], None) for name, f in results["runs"]["forks"].items()]
    for label, rows, colour in series:
        t = [0.5 * (r["from"] + r["to"]) for r in rows]
        kw = {"color": colour} if colour else {}
        axes[0].plot(t, [r["dp_over_weight_mean"] for r in rows], "o-", ms=3, label=label, **kw)
        axes[1].plot(t, [r["max_cell_theta"] for r in rows], "o-", ms=3, **kw)
        axes[2].plot(t, [r["cells_above_dense"] for r in rows], "o-", ms=3, **kw)
    axes[0].axhline(1.0, color="grey", ls="--", lw=0.8)
    axes[0].set(xlabel="t [s]", ylabel="pressure drop / bed weight (0.1 s means)")
    axes[1].axhline(fb.CLOSEPACK, color="grey", ls="--", lw=0.8)
    axes[1].set(xlabel="t [s]", ylabel="largest cell solid fraction")
    axes[2].set(xlabel="t [s]", ylabel=f"cells above θ = {DENSE:g}", yscale="symlog")
    axes[0].legend(fontsize=7)
    for ax in axes:
        ax.axvline(results["fork"], color="grey", lw=0.8)
    fig.suptitle(f"FCC bed, variant {results['variant']} ({results['cells'][0]} x {results['cells'][1]} x "
                 f"{results['cells'][2]} cells): one start-up forked at {results['fork']:g} s", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", default="medium", choices=sorted(fb.VARIANTS),
                    help="the cases/fluidized-bed variant whose start-up is forked")
    ap.add_argument("--fork", type=float, default=1.0, help="start-up time at which the forks begin [s]")
    ap.add_argument("--span", type=float, default=1.5, help="simulated time of each fork [s]")
    ap.add_argument("--forks", nargs="+", choices=list(FORKS), default=list(FORKS), help="the forks to run")
    add_output_options(ap, "packing_stability")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    if not (args.fork > 0 and args.span >= 2 * WINDOW):
        ap.error(f"--fork {args.fork} / --span {args.span}: expected fork > 0 and span >= {2 * WINDOW:g} s")
    target = results_of(args, "packing_stability")
    command = target.command("packing_stability", given_arguments(argv))
    info = provenance(command)  # the commit and load the runs start from
    with tempfile.TemporaryDirectory(prefix="packing-stability-") as tmp:
        runs = run(args.variant, args.fork, args.span, args.forks, Path(tmp))
    v = fb.VARIANTS[args.variant]
    results = {**info, "load_average_after": provenance(command)["load_average"],
               "variant": args.variant, "cells": list(v["cells"]), "fork": args.fork,
               "span": args.span, "window": WINDOW, "dense": DENSE, "packing": dict(fb.PACKING), "runs": runs}
    target.file(".json").write_text(json.dumps(results, indent=1))
    plot(results, target.file(".png"))
    if target.committed:
        render(results)
    for name, f in runs["forks"].items():
        last = f["windows"][-1] if f["windows"] else None
        print(f"{name}: " + ("no window" if last is None else
                            f"last window dP/W {last['dp_over_weight_mean']:.2f} ± {last['dp_over_weight_std']:.2f}, "
                            f"max theta {last['max_cell_theta']:.2f}, cells > {DENSE:g}: {last['cells_above_dense']}")
              + (f" ({f['failed']})" if f["failed"] else ""))
    print(f"wrote {target.file('.json')} and {target.file('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
