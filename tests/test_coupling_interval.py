"""validation/benchmarks/coupling_interval.py on one parcel: the error of v(t) grows with the coupling window.

Real LIGGGHTS + bgkParcelFoam runs (one 150 um parcel, Re ~ 10, Wen-Yu,
0.6 s of fall, CFD dt = window). Within a window the parcel keeps the Ksl of
the last exchange, so a window of ~2 tau_p holds the Ksl of a much slower
parcel for a large part of the transient; the check fails if the window did
not matter or if a short window were not close to the reference.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bgkcfd.benchmarks import coupling_interval as ci

pytestmark = pytest.mark.openfoam


def test_velocity_error_grows_with_the_window(tmp_path: Path) -> None:
    tau = ci.tau_p()
    assert 0.09 < tau < 0.11  # m / Ksl of the drag law at terminal slip, 150 um in air
    runs = {w: ci.run_one(tmp_path / f"w{w:g}", "parcel", w, w, seed=1) for w in (2e-3, 2e-2, 0.2)}
    ref = runs[2e-3]
    # the reference reaches the drag law's terminal velocity
    assert abs(-ref["vz"][-1] / ci.settling.terminal_slip("WenYu", 1.0, 150e-6, 2500.0) - 1.0) < 0.005
    short, long = ci.errors(runs[2e-2], ref), ci.errors(runs[0.2], ref)
    assert short["v_rms"] < 0.01
    assert long["v_max"] > 0.02
    assert long["v_rms"] > 5 * short["v_rms"]
    assert long["v_max"] > 5 * short["v_max"]
    # the DEM spends less time in exchanges with fewer of them
    assert runs[0.2]["exchanges"] < runs[2e-2]["exchanges"] < ref["exchanges"]


def test_lagged_coupling_is_active_and_converges(tmp_path: Path) -> None:
    """fix cfd/coupling ``lag 1``: the DEM integrates window n with the answer to request n-1 while
    the CFD solves window n. The lag must be active (the trajectory differs from lock step at the
    same window by more than the lock-step error), cost what a window about twice as long costs in
    lock step, and leave the terminal velocity alone."""
    ref = ci.run_one(tmp_path / "ref", "parcel", 2e-3, 2e-3, seed=1)
    lock = ci.run_one(tmp_path / "lock", "parcel", 2e-2, 2e-2, seed=1)
    lock2 = ci.run_one(tmp_path / "lock2", "parcel", 4e-2, 4e-2, seed=1)
    lag = ci.run_one(tmp_path / "lag", "parcel", 2e-2, 2e-2, seed=1, lag=1)
    assert lag["lag"] == 1 and lag["exchanges"] == lock["exchanges"]
    e_lock, e_lock2, e_lag = ci.errors(lock, ref), ci.errors(lock2, ref), ci.errors(lag, ref)
    assert e_lag["v_rms"] > 1.5 * e_lock["v_rms"]
    assert 0.3 * e_lock2["v_rms"] < e_lag["v_rms"] < 3.0 * e_lock2["v_rms"]
    assert e_lag["v_terminal"] < 0.005
