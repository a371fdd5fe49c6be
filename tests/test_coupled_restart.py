"""Coupled checkpoint and restart (``run_coupled(restart=True)``, ``bgkcfd run-coupled --restart``).

Real LIGGGHTS parcels + real bgkParcelFoam over real sockets, on the quick grid
of cases/fluidized-bed with its ethanol jet (so that parcels carry films and
are inserted across the restart):

* a run from 0.05 s to 0.15 s in one go and the same run stopped at 0.10 s and
  restarted agree at 0.15 s: the same parcels (ids, types), the same N_p and
  liquid, positions and mean velocity within the perturbation a restart makes
  (not bitwise: see the test);
* the restarted DEM clock continues (first thermo row at 0.10 s), the logs of
  the first part are kept, liquid injected = liquid in the column; the CFD's
  probes read over the restart (``function_object_rows``) have the straight
  run's times, each once;
* a DEM restart file paired with a CFD time of another time is refused by the
  CFD side with both times named; no checkpoint pair, a checkpoint at the end
  time, and a fresh start over old restart files are refused before anything
  runs.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import CoupledRunError, read_dump, read_thermo, run_coupled, run_logs

from bgkcfd.cases import fluidized_bed as fb
from bgkcfd.cases._common import function_object_rows

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "fluidized-bed"
START, MIDDLE, END = 0.05, 0.10, 0.15


def _set_end(run_dir: Path, end: float) -> None:
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(re.sub(r"^endTime .*;", f"endTime {end!r};", control.read_text(), flags=re.M))


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A start-up to 0.05 s; from it the jet run to 0.15 s in one go (A) and in two parts (B)."""
    root = tmp_path_factory.mktemp("restart")
    v = dict(fb.VARIANTS["quick"], startup=START, checkpoint=0.05, snap_every=0.05, liquid_every=0.05)
    startup = root / "startup"
    lay = fb._write_variant(CASE, startup, v, fb.U_L3, seed=15485863)
    run_coupled(startup, progress=None)
    jet = fb.jet_settings("L3", 1000.0, lay["zdist"], START + fb.INTERVAL * fb.DEM_DT)
    a, b = root / "A", root / "B"
    fb._fork(startup, a, end=END, checkpoint=0.05, jet=jet, inlet=None, restart_time="0.05")
    fb._fork(startup, b, end=MIDDLE, checkpoint=0.05, jet=jet, inlet=None, restart_time="0.05")
    run_coupled(a, restart=True, progress=None)
    run_coupled(b, restart=True, progress=None)
    _set_end(b, END)
    run_coupled(b, restart=True, progress=None)
    return {"root": root, "startup": startup, "A": a, "B": b, "jet": jet}


def _final(run_dir: Path, prefix: str) -> dict[str, np.ndarray]:
    step = round(END / fb.DEM_DT)
    return read_dump(run_dir / "dem" / f"{prefix}.{step}.txt")[0][1]


def test_restarted_run_matches_the_straight_one(runs) -> None:
    snap_a, snap_b = _final(runs["A"], "snap"), _final(runs["B"], "snap")
    liq_a, liq_b = _final(runs["A"], "liquid"), _final(runs["B"], "liquid")
    assert np.array_equal(snap_a["id"], snap_b["id"]) and np.array_equal(snap_a["type"], snap_b["type"])
    jet_parcels = int((snap_a["type"] == 2).sum())
    # one per window from the first exchange after START to END, both included
    assert jet_parcels == round((END - START) / (fb.INTERVAL * fb.DEM_DT))
    bed = snap_a["type"] == 1
    dx = np.sqrt(sum((snap_a[k][bed] - snap_b[k][bed]) ** 2 for k in ("x", "y", "z")))
    wa, wb = liq_a["f_pc"] * liq_a["f_mf"], liq_b["f_pc"] * liq_b["f_mf"]
    xa, xb = (wa * liq_a["x"]).sum() / wa.sum(), (wb * liq_b["x"]).sum() / wb.sum()
    print(f"\nrestart vs straight at {END} s: {len(snap_a['id'])} parcels ({jet_parcels} of the jet); bed parcels "
          f"|dx| mean {dx.mean():.2e} max {dx.max():.2e} m, mean vz {snap_a['vz'][bed].mean():.4f} / "
          f"{snap_b['vz'][bed].mean():.4f} m/s; liquid centroid x {xa:.4f} / {xb:.4f} m; wetted "
          f"{len(liq_a['id'])} / {len(liq_b['id'])}")
    # The two runs are neighbouring trajectories of a bubbling bed, not the same one: the last step before
    # the checkpoint collides on the cells of the exchange before (that step's exchange is the restarted
    # run's first), the first half-kick after it uses the restart exchange's drag, and LIGGGHTS seeds the
    # jet's insertion anew. Bounds: a few window-sized perturbations grown over 0.05 s. A restart that lost
    # the velocities would move the bed parcels by |v| x 0.05 s ~ 1 mm on average.
    assert dx.mean() < 2e-4 and dx.max() < 2e-3
    assert abs(snap_a["vz"][bed].mean() - snap_b["vz"][bed].mean()) < 0.005
    assert abs(xa - xb) < 0.005
    # N_p restored exactly (never changed by the dynamics)
    common = np.intersect1d(liq_a["id"], liq_b["id"])
    ia, ib = np.searchsorted(liq_a["id"], common), np.searchsorted(liq_b["id"], common)
    assert np.array_equal(liq_a["f_pc"][ia], liq_b["f_pc"][ib])
    assert wa.sum() == pytest.approx(wb.sum(), rel=1e-12)


def test_restart_continues_the_clock_and_keeps_the_logs(runs) -> None:
    dem = runs["B"] / "dem"
    logs = run_logs(dem / "log.liggghts")
    # the start-up's log (copied with the folder), the first part, the second part
    assert [f.name for f in logs] == ["log.liggghts.1", "log.liggghts.2", "log.liggghts"]
    second = read_thermo(logs[-1])[-1]
    assert second["Time"][0] == pytest.approx(MIDDLE, abs=1e-12) and second["Step"][0] == round(MIDDLE / fb.DEM_DT)
    assert second["Time"][-1] == pytest.approx(END, abs=1e-12)
    assert (runs["B"] / "cfd" / "log.bgkParcelFoam.2").exists()
    injected = second["injected"][-1] * runs["jet"]["npj"] * runs["jet"]["mfilm"]
    assert second["liq"][-1] == pytest.approx(injected, rel=1e-12)


def test_probes_read_over_the_restart(runs) -> None:
    probes_a = runs["A"] / "cfd" / "postProcessing" / "probesP"
    probes_b = runs["B"] / "cfd" / "postProcessing" / "probesP"
    # the start-up's folder (copied with it), then one per run of the stage
    assert sorted(d.name for d in probes_b.iterdir()) == ["0", "0.05", "0.1"]
    rows_a, rows_b = function_object_rows(probes_a, "p"), function_object_rows(probes_b, "p")
    assert np.all(np.diff(rows_b[:, 0]) > 0)
    assert rows_b[0, 0] < START and rows_b[-1, 0] == pytest.approx(END, abs=1e-9)
    np.testing.assert_allclose(rows_b[:, 0], rows_a[:, 0], rtol=0, atol=1e-9)
    assert rows_b.shape == rows_a.shape


def test_mismatched_pair_is_refused_by_the_cfd(runs, tmp_path) -> None:
    run_dir = tmp_path / "mismatch"
    shutil.copytree(runs["B"], run_dir)
    dem = run_dir / "dem"
    # the DEM state of 0.10 s presented as that of 0.15 s; endTime beyond it
    (dem / f"restart.{round(END / fb.DEM_DT)}").unlink()
    shutil.copy(dem / f"restart.{round(MIDDLE / fb.DEM_DT)}", dem / f"restart.{round(END / fb.DEM_DT)}")
    _set_end(run_dir, 0.2)
    with pytest.raises(CoupledRunError) as err:
        run_coupled(run_dir, restart=True, progress=None)
    message = str(err.value)
    assert "OpenFOAM exited" in message and "first exchange at DEM step 400, time 0.1, but the CFD restarts at time 0.15" in message


def test_refusals_before_anything_runs(runs, tmp_path) -> None:
    run_dir = tmp_path / "refusals"
    shutil.copytree(runs["B"], run_dir)
    # the latest checkpoint is at the end time
    with pytest.raises(CoupledRunError, match=r"latest checkpoint is at 0.15 s, not before endTime 0.15 s"):
        run_coupled(run_dir, restart=True, progress=None)
    # a fresh start over the checkpoints of an earlier run
    with pytest.raises(CoupledRunError, match=r"holds restart files of an earlier run \(restart.200, restart.400, "
                                              r"restart.600\)"):
        run_coupled(run_dir, progress=None)
    # no DEM restart file for any CFD time
    for f in (run_dir / "dem").glob("restart.*"):
        f.unlink()
    with pytest.raises(CoupledRunError, match=r"nothing to restart from: CFD times \[0.05, 0.1, 0.15\] s, DEM restart "
                                              r"steps \[\]"):
        run_coupled(run_dir, restart=True, progress=None)
