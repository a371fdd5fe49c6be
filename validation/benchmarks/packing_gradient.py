"""The FCC bubbling bed with the packing force's two stress-gradient schemes, forked from one state.

    python validation/benchmarks/packing_gradient.py [--fork 4.0] [--span 2.0] [--write-results | --out PREFIX]

cases/fluidized-bed's `full` start-up (10 x 10 x 32 cells, 20 400 parcels, divided kernel, HarrisCrighton
packing, 1 ms coupling window) is run to ``--fork`` seconds with ``packingGradient compact`` (the
solver's default), then continued from that checkpoint twice for ``--span`` seconds, side by side: with
``compact`` (the stress gradient at the parcel plus its linear variation inside the parcel's cell) and
with ``kernel`` (the kernel-interpolated gradient only). Per window of 0.25 s: the bed's pressure drop over
its buoyant weight (mean and standard deviation of the probe samples, every 2 ms), the lag-1
autocorrelation of those samples (close to -1 when the pressure drop alternates from sample to sample),
and the largest cell solid fraction (packing.dat). A bubbling bed has a spread of about 0.1 bed weights
and no alternation; the oscillation this measures grows to several bed weights.

Writes packing_gradient.json and packing_gradient.png into output/ next to this script (ignored by git),
or PREFIX.json / PREFIX.png with --out; --write-results replaces the committed ones next to this script.
Runs take about 5 minutes on 2 cores.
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

from bgkcfd import provenance, run_coupled
from bgkcfd._procs import run_in_parallel
from bgkcfd.benchmarks._outputs import add_output_options, given_arguments, results_of
from bgkcfd.cases import fluidized_bed as fb
from bgkcfd.cases.gas_fluidized_bed import read_probes

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CASE = ROOT / "cases" / "fluidized-bed"
SCHEMES = ("compact", "kernel")
WINDOW = 0.25  # s, analysis window


def set_packing_gradient(run_dir: Path, scheme: str) -> None:
    """Set ``packingGradient`` in a run folder's couplingProperties."""
    props = run_dir / "cfd" / "constant" / "couplingProperties"
    text, n = re.subn(r"^packingGradient\s+\w+\s*;", f"packingGradient     {scheme};", props.read_text(),
                      flags=re.M)
    props.write_text(text if n else text + f"packingGradient     {scheme};\n")


def set_end(run_dir: Path, end: float) -> None:
    """endTime of a run folder's controlDict."""
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(re.sub(r"^endTime\s+[^;]+;", f"endTime {end!r};", control.read_text(), flags=re.M))


def windows(run_dir: Path, t0: float, t1: float) -> list[dict[str, float]]:
    """Per analysis window from t0 to t1: pressure drop over weight (mean, std, lag-1), largest cell theta."""
    v = fb.VARIANTS["full"]
    lay = fb.layout(v["cells"], v["per_cell"])
    nx, ny, nz = v["cells"]
    post = run_dir / "cfd" / "postProcessing"
    start = min((d for d in (post / "probesP").iterdir()), key=lambda d: abs(float(d.name) - t0))
    tp, p = read_probes(start / "p")
    n = min(len(tp), p.shape[0])
    tp, p = tp[:n], p[:n]
    z = (np.arange(nz) + 0.5) * lay["dz"]
    layers = p.reshape(n, 2, nx * ny).mean(axis=2)
    dp = (fb.RHO_F * (layers[:, 0] - layers[:, 1]) - fb.RHO_F * fb.G * (z[-1] - z[0])) / fb.weight_per_area()
    pk = np.loadtxt(post / "bgkParcelCoupling" / start.name / "packing.dat", ndmin=2)
    out = []
    for a in np.arange(t0, t1 - 1e-9, WINDOW):
        s = (tp > a + 1e-9) & (tp <= a + WINDOW + 1e-9)
        k = (pk[:, 0] > a + 1e-9) & (pk[:, 0] <= a + WINDOW + 1e-9)
        x = dp[s] - dp[s].mean()
        out.append({"from": float(a), "to": float(a + WINDOW), "dp_over_weight_mean": float(dp[s].mean()),
                    "dp_over_weight_std": float(dp[s].std()),
                    "lag1_autocorrelation": float(np.corrcoef(x[:-1], x[1:])[0, 1]),
                    "max_cell_theta": float(pk[k, 1].max())})
    return out


def run(fork: float, span: float, work: Path) -> dict[str, Any]:
    """The start-up to ``fork`` with compact, then both schemes to ``fork + span``."""
    v = dict(fb.VARIANTS["full"], startup=fork, checkpoint=fork)
    startup = work / "startup"
    fb._write_variant(CASE, startup, v, fb.U_L3, seed=15485863)
    set_packing_gradient(startup, "compact")
    run_coupled(startup, progress=None)
    forks = {}
    for scheme in SCHEMES:
        forks[scheme] = work / scheme
        shutil.copytree(startup, forks[scheme], symlinks=True)
        set_packing_gradient(forks[scheme], scheme)
        set_end(forks[scheme], fork + span)
    run_in_parallel({s: functools.partial(run_fork, forks[s]) for s in SCHEMES})
    return {"startup_before_fork": windows(startup, fork - 1.0, fork),
            **{scheme: windows(forks[scheme], fork, fork + span) for scheme in SCHEMES}}



def run_fork(folder: Path, stop: threading.Event) -> None:
    """Continue a forked start-up to its end; ``stop`` set (the benchmark interrupted) stops it."""
    run_coupled(folder, restart=True, progress=None, stop=stop)


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    series = [("start-up (compact)", results["runs"]["startup_before_fork"], "k")] + [
        (f"packingGradient {s}", results["runs"][s], c) for s, c in zip(SCHEMES, ("tab:red", "tab:blue"))]
    for label, rows, colour in series:
        t = [0.5 * (r["from"] + r["to"]) for r in rows]
        axes[0].plot(t, [r["dp_over_weight_std"] for r in rows], "o-", color=colour, label=label)
        axes[1].plot(t, [r["lag1_autocorrelation"] for r in rows], "o-", color=colour)
        axes[2].plot(t, [r["max_cell_theta"] for r in rows], "o-", color=colour)
    axes[0].set(yscale="log", xlabel="t [s]", ylabel="std of pressure drop / weight")
    axes[1].set(xlabel="t [s]", ylabel="lag-1 autocorrelation (2 ms samples)", ylim=(-1.05, 1.05))
    axes[2].axhline(fb.CLOSEPACK, color="grey", ls="--", lw=0.8)
    axes[2].set(xlabel="t [s]", ylabel="largest cell solid fraction")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.axvline(results["fork"], color="grey", lw=0.8)
    fig.suptitle("FCC bed, 2 cm cells, 1 ms window: the packing force's stress gradient, forked at "
                 f"{results['fork']:g} s", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fork", type=float, default=4.0, help="start-up time at which both runs fork [s]")
    ap.add_argument("--span", type=float, default=2.0, help="simulated time of each fork [s]")
    add_output_options(ap, "packing_gradient")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    if not (args.fork >= 1.0 and args.span >= 2 * WINDOW):
        ap.error(f"--fork {args.fork} / --span {args.span}: expected fork >= 1 s and span >= {2 * WINDOW} s")
    target = results_of(args, "packing_gradient")
    command = target.command("packing_gradient", given_arguments(argv))
    info = provenance(command)  # the commit and load the runs start from
    with tempfile.TemporaryDirectory(prefix="packing-gradient-") as tmp:
        runs = run(args.fork, args.span, Path(tmp))
    results = {**info, "load_average_after": provenance(command)["load_average"],
               "fork": args.fork, "span": args.span, "window": WINDOW,
               "case": "cases/fluidized-bed, variant full (10 x 10 x 32 cells, 20 400 parcels)",
               "packing": dict(fb.PACKING), "runs": runs}
    target.file(".json").write_text(json.dumps(results, indent=1))
    plot(results, target.file(".png"))
    for scheme in SCHEMES:
        last = runs[scheme][-1]
        print(f"{scheme}: last window std {last['dp_over_weight_std']:.3f} x weight, lag-1 "
              f"{last['lag1_autocorrelation']:+.2f}, max theta {last['max_cell_theta']:.3f}")
    print(f"wrote {target.file('.json')} and {target.file('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
