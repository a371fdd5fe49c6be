"""cases/relaxation-box: relaxation of k, sigma-hat and tau_coll in a periodic box.

Runs the case's LIGGGHTS input twice, with the collision times of Eq. 13 and
with `tau fixed`, in ``output/``, and writes ``results.json`` and
``relaxation.png`` into ``output/results/`` (``results/``, the committed
results, with ``--write-results``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._liggghts import read_thermo, run_liggghts
from .._machine import provenance
from .._progress import ThermoProgress
from ._common import CaseInfo, CaseOptionError, RunOptions, previous_results, results_dir

TAU_FIXED = (0.02, 0.06)  # tau_u, tau_t [s] of the `tau fixed` variant
VARIANTS = {"model": "model", "fixed": f"fixed {TAU_FIXED[0]} {TAU_FIXED[1]}"}


def _decay_rate(t: np.ndarray, y: np.ndarray) -> float:
    """Least-squares rate of ln y while y > 1e-4 y(0): later, parcels carrying
    their cells' mean velocities into neighbouring cells keep a floor of k."""
    ok = y > 1e-4 * y[0]
    return float(-np.polyfit(t[ok], np.log(y[ok]), 1)[0])


CASE = CaseInfo(
    name="relaxation-box",
    summary="k(t), sigma-hat(t), tau_coll(t) in a periodic box: Eq. 13 and `tau fixed` (LIGGGHTS only, ~20 s)",
    variants=tuple(VARIANTS), default=tuple(VARIANTS), one_variant=False, required=("in.relaxation-box",),
    coupled=False, no_restart="two LIGGGHTS runs of seconds without checkpoints: run them again")


def run(case_dir: Path, *, quick: bool = False, steps: int = 20000, quiet: bool = False,
        variants: list[str] | None = None, dem_ranks: int | None = None, analyse_only: bool = False,
        write_results: bool = False, command: str | None = None) -> dict[str, Any]:
    """Run the variants and write ``results.json`` and ``relaxation.png``; returns the results dict.

    Parameters
    ----------
    case_dir
        The case folder (holds ``in.relaxation-box``); the runs go to ``output/``.
    steps
        Time steps per variant (dt = 1e-5 s).
    quick
        2000 steps instead (a smoke test).
    quiet
        No progress lines.
    variants
        ``model`` and/or ``fixed`` (default: both).
    dem_ranks
        MPI ranks of LIGGGHTS (default 1).
    analyse_only
        Read the logs in ``output/`` again instead of running (wall times from the earlier results).
    write_results
        Write into ``results/`` (the committed results) instead of ``output/results/``.
    command
        The command recorded in the JSON (default: the ``bgkcfd run-case`` line).
    """
    if quick:
        steps = 2000
    names = list(variants or VARIANTS)
    out = case_dir / "output"
    res_dir = results_dir(case_dir, write_results)
    old: dict[str, Any] = {}
    if analyse_only:
        for name in names:
            if not (out / f"log.{name}").exists():
                raise CaseOptionError(f"--analyse-only: {out / f'log.{name}'} does not exist: nothing to analyse "
                                      "(run the case first)")
        previous = previous_results(case_dir, "results.json")
        old = json.loads(previous.read_text()) if previous is not None else {}
    out.mkdir(exist_ok=True)
    res_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {
        "case": "relaxation-box", **provenance(command or "bgkcfd run-case cases/relaxation-box"
                                               + (" --quick" if quick else "")), "steps": steps, "dt": 1e-5, "ranks": dem_ranks or 1, "variants": {}}
    for name in names:
        tau = VARIANTS[name]
        if analyse_only:
            wall = old.get("variants", {}).get(name, {}).get("wall_seconds", float("nan"))
        else:
            progress = None if quiet else ThermoProgress(steps, label=f"[relaxation-box {name}] ")
            start = time.monotonic()
            run_liggghts(case_dir / "in.relaxation-box", workdir=out, log=f"log.{name}", nprocs=dem_ranks or 1,
                         variables={"tau": tau, "steps": str(steps), "out": name,
                                    "cells_every": str(min(5000, max(1, steps // 2)))}, on_line=progress,
                         timeout=3600)
            wall = time.monotonic() - start
        th = read_thermo(out / f"log.{name}")[-1]
        results["steps"] = int(th["Step"][-1] - th["Step"][0])
        results["variants"][name] = analyse(th, tau, wall)
    (res_dir / "results.json").write_text(json.dumps(results, indent=1))
    plot(results, res_dir / "relaxation.png")
    return results


def run_case(case_dir: Path, opts: RunOptions) -> dict[str, Any]:
    """`run` with the options of ``bgkcfd run-case``."""
    return run(case_dir, quick=opts.quick, quiet=opts.quiet, variants=list(opts.variants) or None,
               dem_ranks=opts.dem_ranks, analyse_only=opts.analyse_only, write_results=opts.write_results,
               command=opts.command)


def analyse(th: dict[str, np.ndarray], tau: str, wall: float) -> dict[str, Any]:
    """The numbers of one variant from its thermo columns; ``tau`` is its ``tau`` setting."""
    t, k, sigma, tau_coll = th["Time"], th["k"], th["bgk[7]"], th["tau"]
    mass, momentum = th["bgk[9]"], np.stack([th["bgk[2]"], th["bgk[3]"], th["bgk[4]"]], axis=1)
    entry: dict[str, Any] = {
        "tau": tau,
        "wall_seconds": wall,
        "time": t.tolist(),
        "k": k.tolist(),
        "sigma_hat": sigma.tolist(),
        "tau_coll": tau_coll.tolist(),
        "k_final_over_initial": float(k[-1] / k[0]),
        "sigma_final_over_initial": float(sigma[-1] / sigma[0]),
        "film_mass_drift": float(np.abs(th["bgk[1]"] - th["bgk[1]"][0]).max() / th["bgk[1]"][0]),
        "mass_drift": float(np.abs(mass - mass[0]).max() / mass[0]),
        "momentum_drift": float(np.abs(momentum - momentum[0]).max() / (mass[0] * 1.0)),
    }
    if tau.startswith("fixed"):
        # the scheme's dt -> 0 limit (docs/model.md, section 7): twice Eqs. 33 and 35
        entry["k_rate"] = _decay_rate(t, k)
        entry["k_rate_expected"] = 2 * (1 / TAU_FIXED[0] + 1 / TAU_FIXED[1])
        entry["sigma_rate"] = _decay_rate(t, sigma)
        entry["sigma_rate_expected"] = 1 / TAU_FIXED[1]
    return entry


def main(argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.relaxation_box CASE_DIR [options]`` (``--help``)."""
    from ..cli import case_main

    return case_main(CASE.name, argv)


def plot(results: dict[str, Any], path: Path) -> None:
    """k(t)/k(0), sigma-hat(t) and tau_coll(t) of both variants."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for name, v in results["variants"].items():
        label = "Eq. 13" if name == "model" else f"tau fixed {v['tau'].split(None, 1)[1]} s"
        t = np.array(v["time"])
        k = np.array(v["k"])
        axes[0].semilogy(t, k / k[0], label=label)
        axes[1].semilogy(t, v["sigma_hat"], label=label)
        tau = np.array(v["tau_coll"])
        axes[2].semilogy(t[tau > 0], tau[tau > 0], label=label)
        if name == "fixed":
            axes[0].semilogy(t, np.exp(-v["k_rate_expected"] * t), "k:", lw=1,
                             label="exp(-2t(1/tau_u+1/tau_t))")
            axes[1].semilogy(t, v["sigma_hat"][0] * np.exp(-v["sigma_rate_expected"] * t), "k--", lw=1,
                             label="exp(-t/tau_t)")
    axes[0].set(xlabel="t [s]", ylabel="k / k(0)", title="fluctuation energy")
    axes[1].set(xlabel="t [s]", ylabel="mean sigma-hat (Eq. 62)", title="liquid-mass spread")
    axes[2].set(xlabel="t [s]", ylabel="tau_coll [s] (parcel mean)", title="collision time (Eq. 13)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
