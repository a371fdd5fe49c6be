"""The dense feed of channel Case 3 alone: when does the force of the parcels on the gas start to oscillate?

    python validation/benchmarks/dense_feed.py [--end 0.48] [--write-results | --out PREFIX]

cases/channel-injection, coarse grid (20 x 9 x 5 cells, divided kernel, lock step, 2 ms window), the
feed of Case 3 (theta_p = 0.4, 50 um, HarrisCrighton particle stress) without its jet, from the empty duct
to ``--end``; and variants that each change one thing: no particle stress, a 1 ms and a 4 ms window (the DEM
step kept, so 5 and 20 steps per window), lagged coupling, twice the kernel radius; and the dilute feed of
Case 1 as control. Per window of 0.04 s: the mean and standard deviation of the streamwise force of the
parcels on the gas (one value per CFD step, ``coupling.dat``) and its lag-1 autocorrelation (close to -1
when it alternates from step to step). The dilute feed keeps a spread below 1 N; the dense feed's grows.
A variant that stops (e.g. a parcel thrown through a side wall) is recorded with what stopped it and when.

Writes dense_feed.json and dense_feed.png into output/ next to this script (ignored by git), or
PREFIX.json / PREFIX.png with --out; --write-results replaces the committed ones next to this script.
About 10 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import tempfile
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from bgkcfd import CoupledRunError, provenance, run_coupled
from bgkcfd._procs import run_in_parallel
from bgkcfd.benchmarks._outputs import add_output_options, given_arguments, results_of
from bgkcfd.cases import channel_injection as ch

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "channel-injection"
WINDOW = 0.04  # s, analysis window
NO_JET = 1.0e3  # s: a jet start beyond any run's end
# variant: (Table 1 case, changes to the coarse grid, particle stress of the case or off)
VARIANTS: dict[str, tuple[int, dict[str, Any], bool]] = {
    "dense": (3, {}, True),
    "dense, no particle stress": (3, {}, False),
    "dense, window 1 ms": (3, {"interval": 5}, True),
    "dense, window 4 ms": (3, {"interval": 20}, True),
    "dense, lagged coupling": (3, {"lag": 1}, True),
    "dense, kernel radius x 2": (3, {"smoothing": 1.8}, True),
    "dilute (Case 1 feed)": (1, {}, False),
}


def grid_of(changes: dict[str, Any], end: float) -> ch.Grid:
    """The coarse grid with ``changes``, no jet, ending at ``end`` with one checkpoint there."""
    g = replace(ch.GRIDS["coarse"], **changes, jet_start=NO_JET, end=end, average_from=0.0)
    chunks = end / (g.chunk_windows * g.cfd_dt)
    if abs(chunks - round(chunks)) > 1e-9 * chunks:
        raise ValueError(f"--end {end}: {chunks:.6g} chunks of {g.chunk_windows} windows of {g.cfd_dt} s "
                         f"(grid changes {changes}): expected a whole number")
    return replace(g, checkpoint_chunks=round(chunks))


def windows(t: np.ndarray, fx: np.ndarray, end: float) -> list[dict[str, float]]:
    """Per analysis window up to ``end``: mean, standard deviation and lag-1 autocorrelation of the force on
    the gas."""
    return [{**ch.force_steadiness(t, fx, t_from=float(a), t_to=float(a + WINDOW)), "to": float(a + WINDOW)}
            for a in np.arange(0.0, end - 1e-9, WINDOW)]


def run_variant(name: str, work: Path, end: float, stop: threading.Event | None = None) -> dict[str, Any]:
    number, changes, packing = VARIANTS[name]
    grid, case = grid_of(changes, end), replace(ch.CASES[number], packing=packing)
    run_dir = work / f"v{list(VARIANTS).index(name)}"
    ch.write_run(CASE, run_dir, case, grid)
    try:
        run_coupled(run_dir, progress=None, stop=stop)
        failed = None
    except CoupledRunError as e:  # a run that blows up is a result: what stopped it, and when
        failed = " ".join(line.strip() for line in str(e).splitlines()[:3])
    t, fx = ch.gas_force_series(run_dir / "cfd")
    reached = end if failed is None else float(t[-1])
    return {"case": number, "changes": changes, "particle_stress": packing, "window": grid.cfd_dt,
            "failed": failed, "reached": reached,
            "windows": windows(t, fx, WINDOW * math.floor(reached / WINDOW + 1e-9))}


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for name, run in results["runs"].items():
        t = [0.5 * (w["from"] + w["to"]) for w in run["windows"]]
        style = "k--" if run["case"] == 1 else "o-"
        label = name if run["failed"] is None else f"{name} (stopped at {run['reached']:.3f} s)"
        axes[0].plot(t, [w["std_x"] for w in run["windows"]], style, label=label, ms=3)
        axes[1].plot(t, [w["lag1_autocorrelation"] for w in run["windows"]], style, ms=3)
    axes[0].set(yscale="log", xlabel="t [s]", ylabel="std of the force on the gas per CFD step [N]",
                title="spread over 0.04 s windows")
    axes[1].set(xlabel="t [s]", ylabel="lag-1 autocorrelation (one value per CFD step)", ylim=(-1.05, 1.05),
                title="-1: alternates from step to step")
    axes[0].legend(fontsize=7)
    fig.suptitle("Channel coarse grid, the feed alone from the empty duct: Case 3 (theta_p 0.4) and variants, "
                 "Case 1 (theta_p 0.2) as control", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--end", type=float, default=0.48, help="simulated time of each run [s], a multiple of 16 ms")
    add_output_options(ap, "dense_feed")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    if not (args.end >= 2 * WINDOW and abs(args.end / 0.016 - round(args.end / 0.016)) < 1e-9):
        ap.error(f"--end {args.end}: expected a multiple of 0.016 s and at least {2 * WINDOW} s")
    target = results_of(args, "dense_feed")
    command = target.command("dense_feed", given_arguments(argv))
    info = provenance(command)  # the commit and load the runs start from
    with tempfile.TemporaryDirectory(prefix="dense-feed-") as tmp:
        done = run_in_parallel({name: functools.partial(run_variant, name, Path(tmp), args.end) for name in VARIANTS},
                               workers=2)
        runs = {name: done[name] for name in VARIANTS}
    results = {**info, "load_average_after": provenance(command)["load_average"],
               "end": args.end, "analysis_window": WINDOW,
               "case": "cases/channel-injection, coarse grid, the feed alone (no jet)", "runs": runs}
    target.file(".json").write_text(json.dumps(results, indent=1))
    plot(results, target.file(".png"))
    for name, run in runs.items():
        last = run["windows"][-1]
        print(f"{name}: last window mean {last['mean_x']:+.2f} N, std {last['std_x']:.2f} N, lag-1 "
              f"{last['lag1_autocorrelation']:+.2f}" + ("" if run["failed"] is None else
                                                        f"; stopped at {run['reached']:.3f} s: {run['failed']}"))
    print(f"wrote {target.file('.json')} and {target.file('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
