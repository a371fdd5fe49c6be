"""cases/channel-injection interrupted and continued (`--restart`): real LIGGGHTS + bgkParcelFoam.

The smoke-sized Case 1 runs twice side by side: once whole, once interrupted
(SIGINT, as Ctrl-C) after it has passed its third checkpoint, the first after
the jet's start (0.264 s; the jet starts at 0.2 s, so droplets and their liquid
are in the restart files), and continued with ``python -m
bgkcfd.cases.channel_injection ... --restart``. The continued run must start
from that checkpoint with the liquid the whole run had there, count every
chunk's outflow once (its first log cut at the restart step), keep its liquid
balance to round-off, insert the same parcels and the same liquid, and give the
whole run's liquid velocity and droplet liquid share profiles within the noise
of a restart (the insertion fixes are reseeded: not bitwise).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import read_thermo, run_logs
from bgkcfd.cases.channel_injection import GRIDS

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "channel-injection"
SMOKE = GRIDS["smoke"]
CHUNK_STEPS = SMOKE.chunk_windows * SMOKE.interval
CHECKPOINT_STEPS = SMOKE.checkpoint_chunks * CHUNK_STEPS
# the checkpoint the continued run starts from: the first after the jet's first insertion
RESTART_STEP = -(-(round(SMOKE.jet_start / SMOKE.dem_dt) + SMOKE.interval) // CHECKPOINT_STEPS) * CHECKPOINT_STEPS


def _command(case: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "bgkcfd.cases.channel_injection", str(case), "--quick", "--cases", "1", *extra]


def _wait_for(path: Path, proc: subprocess.Popen[bytes], timeout: float = 300.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (status {proc.returncode}) before {path} appeared")
        if time.monotonic() > end:
            raise AssertionError(f"{path} did not appear within {timeout} s")
        time.sleep(0.1)


def _log_tails(run_dir: Path, lines: int = 15) -> str:
    """The last lines of each log of a run folder (its DEM and CFD logs, those it restarted from too)."""
    out = []
    for log in sorted(run_dir.glob("*/log.*")):
        tail = log.read_text(errors="replace").splitlines()[-lines:]
        out.append(f"\n--- {log.relative_to(run_dir)}\n" + "\n".join(tail))
    return "".join(out)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("channel-restart")
    cases = {}
    for name in ("whole", "parts"):
        cases[name] = root / name / "channel-injection"
        shutil.copytree(CASE, cases[name], ignore=shutil.ignore_patterns("output", "results"))
    whole = subprocess.Popen(_command(cases["whole"]), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # SIGINT as a terminal's Ctrl-C delivers it to a foreground job: restored to its default in the child,
    # which a suite started in the background (SIGINT ignored, inherited) would otherwise pass on
    parts = subprocess.Popen(_command(cases["parts"]), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    run_dir = cases["parts"] / "output" / "smoke-case1"
    # past the first checkpoint after the jet's start (and a chunk more, which the continued run computes again)
    _wait_for(run_dir / "dem" / f"restart.{RESTART_STEP}", parts)
    dump = SMOKE.dump_every * SMOKE.interval
    _wait_for(run_dir / "dem" / f"column.{-(-(RESTART_STEP + CHUNK_STEPS) // dump) * dump}.txt", parts)
    os.killpg(parts.pid, signal.SIGINT)
    interrupted = parts.wait(timeout=120)
    assert interrupted != 0, "the interrupted run ended by itself (status 0): the SIGINT did not stop it"
    continued = subprocess.run(_command(cases["parts"], "--restart"), stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, timeout=600)
    # what the run said, when it fails, and the logs of the run folder it continued
    assert continued.returncode == 0, (continued.stderr.decode(errors="replace")[-3000:]
                                       + _log_tails(run_dir))
    assert whole.wait(timeout=600) == 0
    res = {name: json.loads((c / "output" / "results" / "quick" / "smoke-case1.json").read_text())
           for name, c in cases.items()}
    return res, run_dir, interrupted


def test_the_interrupted_run_stopped_early_and_kept_its_logs(runs):
    _res, run_dir, interrupted = runs
    assert interrupted != 0
    assert [f.name for f in run_logs(run_dir / "dem" / "log.liggghts")] == ["log.liggghts.1", "log.liggghts"]
    assert len(run_logs(run_dir / "cfd" / "log.bgkParcelFoam")) == 2
    first = (run_dir / "dem" / "log.liggghts.1").read_text()
    assert "OUTFLOW step" in first and "Total wall time" not in first


def test_the_continued_run_started_after_the_jet_with_the_whole_runs_liquid(runs):
    res, run_dir, _ = runs
    assert SMOKE.end / SMOKE.dem_dt > RESTART_STEP > SMOKE.jet_start / SMOKE.dem_dt
    first = read_thermo(run_dir / "dem" / "log.liggghts")[0]
    assert int(first["Step"][0]) == RESTART_STEP
    # droplets were inserted before the checkpoint and their liquid is in the box it continues from
    assert first["insj[1]"][0] > 0 and first["liq"][0] > 0
    # up to the checkpoint the interrupted run is the whole run: the same liquid, chunk by chunk
    t_restart = RESTART_STEP * SMOKE.dem_dt
    whole, parts = res["whole"]["liquid_balance"], res["parts"]["liquid_balance"]
    before = [i for i, t in enumerate(parts["time"]) if t <= t_restart + 1e-9]
    assert parts["time"][before[-1]] == pytest.approx(t_restart, abs=1e-9)
    assert parts["in_domain"][before[-1]] > 0
    assert parts["in_domain"][before[-1]] == pytest.approx(float(first["liq"][0]), rel=1e-12)
    for key in ("injected", "in_domain", "left"):
        assert np.allclose([parts[key][i] for i in before], [whole[key][i] for i in before], rtol=1e-12, atol=0), key


def test_every_chunk_counted_once_and_liquid_balanced(runs):
    res, _run_dir, _ = runs
    n_chunks = round(SMOKE.end / (CHUNK_STEPS * SMOKE.dem_dt))
    for name in ("whole", "parts"):
        lb = res[name]["liquid_balance"]
        t = np.array(lb["time"])
        assert len(t) == n_chunks, name
        assert np.all(np.diff(t) > 0), name
        assert np.allclose(t, SMOKE.cfd_dt * SMOKE.chunk_windows * np.arange(1, n_chunks + 1), rtol=0, atol=1e-9)
        assert lb["max_relative_error"] < 1e-12, name
        assert np.all(np.diff(res[name]["history"]["time"]) > 0), name


def test_same_parcels_inserted_and_kept(runs):
    res, _, _ = runs
    for key in ("jet_parcels_inserted", "bulk_parcels_inserted", "parcels_final"):
        assert res["parts"][key] == res["whole"][key], key
    assert res["parts"]["liquid_balance"]["final"]["injected"] == pytest.approx(
        res["whole"]["liquid_balance"]["final"]["injected"], rel=1e-12)
    # the continued run's liquid, chunk by chunk after the restart, is the whole run's: the same droplets
    # inserted, and no droplet reaches the outlet in 0.44 s in either run
    whole, parts = res["whole"]["liquid_balance"], res["parts"]["liquid_balance"]
    for key in ("injected", "in_domain", "left"):
        assert np.allclose(parts[key], whole[key], rtol=1e-12, atol=0), key


def _relative_differences(res, q, cells=None):
    """|parts - whole| / whole of profile q over the cells where both have a value (and in cells, if given)."""
    a, b = (np.array([np.nan if v is None else v for v in res[n]["profiles"][q]["mean"]]) for n in ("whole", "parts"))
    both = ~np.isnan(a) & ~np.isnan(b)
    if cells is not None:
        both &= cells
    return both.sum(), np.abs(b[both] - a[both]) / a[both]


def test_jet_velocity_profile_as_the_whole_run(runs):
    res, _, _ = runs
    n, rel = _relative_differences(res, res["whole"]["jet_velocity_profile"])
    assert n >= 10
    assert rel.max() < 0.1, rel
    assert rel.mean() < 0.03, rel
    assert res["parts"]["equilibrium_distance"] == res["whole"]["equilibrium_distance"]


def test_droplet_liquid_share_as_the_whole_run(runs):
    """The share of the liquid still on the droplets, within the jet velocity profile's tolerance, over the
    cells both jets reached (ahead of the jet the share is that of 1e-30 kg films, not of droplets)."""
    res, _, _ = runs

    def reached(r):
        p = r["profiles"]
        return np.array(p["u_jet"]["samples"]) >= 0.9 * len(p["times"])

    n, rel = _relative_differences(res, "jet_liquid_fraction", reached(res["whole"]) & reached(res["parts"]))
    assert n >= 6
    assert rel.max() < 0.1, rel
    assert rel.mean() < 0.03, rel
