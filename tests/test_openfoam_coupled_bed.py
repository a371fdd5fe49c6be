"""bgkParcelFoam coupled to a fake DEM over the bgk coupling protocol.

The solver's ``zmqParcelSource`` talks to ``openfoam-solver/tests/coupledBed/
fakeDem.py`` (one process per DEM rank, real ZeroMQ ipc sockets) on the
packedBed case (4 x 4 x 25 cells of 2 mm, 20 CFD steps of 5 ms, DEM dt 1e-4 s,
couplingInterval 100 -> 2 CFD steps per exchange, 10 exchanges).  Checked:

* a static bed sent by the DEM gives the same fields and per-parcel answers as
  the staticParcelFile run (serial: bit-identical pressure; 2 CFD ranks with
  1 or 2 DEM channels: pressure within 1e-6, same undecomposed cell ids);
* record, then replay with ``replayVerify exact`` (no peer) reproduces every
  CFD->DEM message byte for byte; a tampered recording makes replay fail;
* a DEM killed mid-run ends the solver with a clear error (a timeout, or the connection gone);
* parcels inserted/deleted between exchanges and parcels outside the mesh
  (cell_id -1, Ksl 0), serial and 2 CFD ranks, against the cell index
  computed from the block geometry;
* a coupling window that is not a whole number of CFD steps, and a DEM with
  another couplingInterval, are refused.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import bgk_coupling as bc

pytestmark = pytest.mark.openfoam

REPO = Path(__file__).resolve().parents[1]
SOLVER_DIR = REPO / "openfoam-solver"
CASE = SOLVER_DIR / "tests" / "packedBed"
FAKE_DEM = SOLVER_DIR / "tests" / "coupledBed" / "fakeDem.py"
ENV_SH = SOLVER_DIR / "env.sh"

DT_DEM, INTERVAL, EXCHANGES = 1e-4, 100, 10
MPI_ENV = "export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1\n"


def _sh(cmd: str, cwd: Path, log: str, timeout: float = 180) -> subprocess.CompletedProcess:
    script = f'source "{ENV_SH}"\n{MPI_ENV}{cmd} > {log} 2>&1\n'
    return subprocess.run(["bash", "-c", script], cwd=cwd, timeout=timeout)


def _internal(path: Path) -> np.ndarray:
    text = path.read_text()
    m = re.search(r"internalField\s+nonuniform\s+List<(\w+)>\s*(\d+)\s*\(", text)
    assert m, f"no nonuniform internalField in {path}"
    body = text[m.end():]
    return np.array(re.findall(r"[-+0-9.eE]+", body[: body.index("\n)")]), float)


@pytest.fixture(scope="module")
def base_case(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """packedBed with mesh and parcels, voidFractionModel centre."""
    case = tmp_path_factory.mktemp("coupled") / "base"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns(
        "log.*", "postProcessing", "polyMesh", "parcels", "[1-9]*", "0.[0-9]*"))
    props = case / "constant" / "couplingProperties"
    props.write_text(re.sub(r"^voidFractionModel\s+\w+;", "voidFractionModel   centre;",
                            props.read_text(), flags=re.M))
    assert _sh("blockMesh", case, "log.blockMesh").returncode == 0
    r = subprocess.run([sys.executable, "generateParcels.py"], cwd=case, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    (case / "system" / "decomposeParDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
        "numberOfSubdomains 2;\nmethod simple;\ncoeffs { n (1 1 2); }\n")
    return case


@pytest.fixture(scope="module")
def static_ref(base_case: Path) -> Path:
    """The staticParcelFile run (serial): the reference."""
    case = base_case.parent / "static"
    shutil.copytree(base_case, case)
    r = _sh("bgkParcelFoam", case, "log.bgkParcelFoam")
    assert r.returncode == 0, (case / "log.bgkParcelFoam").read_text()[-3000:]
    return case


def _coupled_case(base: Path, name: str, *, dem_ranks: int = 1, transport: str = "zmq",
                  extra: str = "", interval: int = INTERVAL, timeout: float = 20) -> tuple[Path, str]:
    case = base.parent / name
    shutil.copytree(base, case)
    sock = tempfile.mkdtemp(prefix="bgk", dir="/tmp")       # short ipc paths
    endpoint = f"ipc://{sock}/ch{{channel}}"
    coeffs = (f'zmqParcelSourceCoeffs {{ transport {transport}; endpoint "{endpoint}"; '
              f"demRanks {dem_ranks}; couplingInterval {interval}; demTimeStep {DT_DEM:g}; "
              f"timeout {timeout:g}; handshakeTimeout 30; {extra} }}")
    props = case / "constant" / "couplingProperties"
    text = re.sub(r"^parcelSource\s+\w+;", f"parcelSource        zmqParcelSource;\n{coeffs}",
                  props.read_text(), flags=re.M)
    props.write_text(text)
    return case, endpoint


def _start_dem(case: Path, endpoint: str, dem_ranks: int, *args: str) -> list[subprocess.Popen]:
    procs = []
    for ch in range(dem_ranks):
        cmd = [sys.executable, str(FAKE_DEM), "--endpoint", endpoint, "--channel", str(ch),
               "--dem-ranks", str(dem_ranks), "--interval", str(INTERVAL), "--dt", str(DT_DEM),
               "--exchanges", str(EXCHANGES), "--parcels", str(case / "constant" / "parcels"),
               "--out", str(case / f"answers{ch}.npz"), *args]
        procs.append(subprocess.Popen(cmd, stdout=open(case / f"log.dem{ch}", "w"),
                                      stderr=subprocess.STDOUT))
    return procs


def _run_coupled(case: Path, endpoint: str, dem_ranks: int, cfd_ranks: int, *dem_args: str,
                 expect_ok: bool = True) -> tuple[int, float]:
    if cfd_ranks > 1:
        assert _sh("decomposePar", case, "log.decomposePar").returncode == 0
        cmd = f"mpirun -np {cfd_ranks} bgkParcelFoam -parallel"
    else:
        cmd = "bgkParcelFoam"
    dem = _start_dem(case, endpoint, dem_ranks, *dem_args)
    t0 = time.monotonic()
    try:
        r = _sh(cmd, case, "log.bgkParcelFoam")
        elapsed = time.monotonic() - t0
        codes = [p.wait(timeout=30) for p in dem]
    finally:
        for p in dem:
            if p.poll() is None:
                p.kill()
    log = (case / "log.bgkParcelFoam").read_text()
    if expect_ok:
        dem_logs = "".join((case / f"log.dem{c}").read_text() for c in range(dem_ranks))
        assert r.returncode == 0, log[-3000:] + dem_logs
        assert codes == [0] * dem_ranks, dem_logs
        if cfd_ranks > 1:
            assert _sh("reconstructPar -latestTime", case, "log.reconstructPar").returncode == 0
    return r.returncode, elapsed


def _answers(case: Path, ch: int) -> np.lib.npyio.NpzFile:
    return np.load(case / f"answers{ch}.npz")


def _static_rows(static_ref: Path) -> np.ndarray:
    return np.loadtxt(static_ref / "0.1" / "parcelCoupling", comments="#", ndmin=2)


def _check_against_static(case: Path, static_ref: Path, dem_ranks: int, p_rtol: float) -> None:
    p_ref = _internal(static_ref / "0.1" / "p")
    p = _internal(case / "0.1" / "p")
    dp = np.abs(p - p_ref).max() / np.abs(p_ref).max()
    print(f"\n[{case.name}] max |p - p_static| / max|p_static| = {dp:.3e}")
    assert dp <= p_rtol
    ref = _static_rows(static_ref)
    n = ref.shape[0]
    for ch in range(dem_ranks):
        a = _answers(case, ch)
        rows = ref[np.arange(n) % dem_ranks == ch]
        last = EXCHANGES - 1
        assert int(a[f"k{last}_step"]) == (EXCHANGES - 1) * INTERVAL
        assert np.array_equal(a[f"k{last}_tag"], rows[:, 0].astype(np.int64))
        # cell ids of the undecomposed mesh, whatever the decomposition
        assert np.array_equal(a[f"k{last}_cell_id"], rows[:, 1].astype(np.int64))
        np.testing.assert_allclose(a[f"k{last}_cell_volume"], rows[:, 2], rtol=1e-10)
        # staticParcelFile writes 12 digits; parallel adds solver round-off
        tol = 1e-10 if p_rtol == 0 else 1e-6
        np.testing.assert_allclose(a[f"k{last}_ksl"], rows[:, 4], rtol=tol)
        np.testing.assert_allclose(a[f"k{last}_gas_velocity"], rows[:, 5:8], rtol=tol,
                                   atol=tol * np.abs(rows[:, 5:8]).max())
        np.testing.assert_allclose(a[f"k{last}_explicit_force"], rows[:, 11:14], rtol=tol,
                                   atol=tol * np.abs(rows[:, 11:14]).max())


def test_static_bed_serial_record_and_replay(base_case: Path, static_ref: Path) -> None:
    """(a) serial over sockets == staticParcelFile; (b) record -> exact replay."""
    rec = base_case.parent / "recording"
    case, endpoint = _coupled_case(base_case, "serialRecord", transport="record",
                                   extra=f'recordDirectory "{rec}";')
    _, elapsed = _run_coupled(case, endpoint, 1, 1)
    print(f"\n[serial record] solver wall time {elapsed:.1f} s")
    # Same fields as the staticParcelFile run, bit for bit (same parcel order)
    _check_against_static(case, static_ref, 1, p_rtol=0.0)
    cfd_msgs = sorted((rec / "channel-0000" / "cfd").glob("*.bgkc"))
    dem_msgs = sorted((rec / "channel-0000" / "dem").glob("*.bgkc"))
    assert len(dem_msgs) >= 1 + EXCHANGES and len(cfd_msgs) >= 1 + EXCHANGES

    # Replay against the solver alone; exact = every CFD message byte-identical
    rcase, _ = _coupled_case(base_case, "serialReplay", transport="replay",
                             extra=f'replayDirectory "{rec}"; replayVerify exact;')
    r = _sh("bgkParcelFoam", rcase, "log.bgkParcelFoam")
    log = (rcase / "log.bgkParcelFoam").read_text()
    assert r.returncode == 0, log[-3000:]
    assert "replayVerify      exact" in log
    np.testing.assert_array_equal(_internal(rcase / "0.1" / "p"), _internal(case / "0.1" / "p"))

    # The replay really compares: change one Ksl of a recorded answer
    tampered = base_case.parent / "tampered"
    shutil.copytree(rec, tampered)
    f = tampered / "channel-0000" / "cfd" / "00000004.bgkc"
    schema = bc.default_schema()
    m = bc.decode(f.read_bytes(), schema)
    assert m.msg_type == bc.MessageType.CFD_TO_DEM
    m.arrays["ksl"] = m.arrays["ksl"].copy()
    m.arrays["ksl"][17] *= 1 + 1e-12
    f.write_bytes(bc.encode(m, schema))
    tcase, _ = _coupled_case(base_case, "serialReplayTampered", transport="replay",
                             extra=f'replayDirectory "{tampered}"; replayVerify exact;')
    r = _sh("bgkParcelFoam", tcase, "log.bgkParcelFoam")
    log = (tcase / "log.bgkParcelFoam").read_text()
    assert r.returncode != 0
    assert "replay diverges at cfd message #4" in log and "bytes differ" in log, log[-2000:]


@pytest.mark.parametrize("dem_ranks", [1, 2])
def test_static_bed_two_cfd_ranks(base_case: Path, static_ref: Path, dem_ranks: int) -> None:
    """(a) 2 CFD ranks, 1 or 2 DEM channels; parcels routed between CFD ranks."""
    case, endpoint = _coupled_case(base_case, f"par{dem_ranks}", dem_ranks=dem_ranks)
    _, elapsed = _run_coupled(case, endpoint, dem_ranks, 2)
    print(f"\n[2 CFD ranks, {dem_ranks} DEM] solver wall time {elapsed:.1f} s")
    log = (case / "log.bgkParcelFoam").read_text()
    for ch in range(dem_ranks):
        assert f"[{ch % 2}] zmqParcelSource: channel {ch} connected" in log
    # serial vs parallel differ by the linear-solver tolerance (1e-10) only
    _check_against_static(case, static_ref, dem_ranks, p_rtol=1e-6)


def test_peer_killed_mid_run(base_case: Path) -> None:
    """(c) the DEM dies after sending exchange 3: clear error within the timeout."""
    case, endpoint = _coupled_case(base_case, "killed", timeout=3)
    rc, elapsed = _run_coupled(case, endpoint, 1, 1, "--die-after", "3", expect_ok=False)
    log = (case / "log.bgkParcelFoam").read_text()
    print(f"\n[killed] solver exit {rc} after {elapsed:.1f} s")
    assert rc != 0
    # the request sent just before the death is lost (a wait of one timeout) or answered (the send finds
    # the connection gone)
    assert ("peer timeout after 3 s" in log or "the peer has disconnected" in log) and "channel 0" in log, \
        log[-2000:]
    assert "FOAM FATAL ERROR" in log
    assert elapsed < 3 + 15


def test_peer_killed_parallel(base_case: Path) -> None:
    """(c) 2 CFD ranks, DEM rank 1 dies: the whole parallel run stops."""
    case, endpoint = _coupled_case(base_case, "killedPar", dem_ranks=2, timeout=3)
    assert _sh("decomposePar", case, "log.decomposePar").returncode == 0
    procs = []
    for ch, extra in ((0, []), (1, ["--die-after", "2"])):
        cmd = [sys.executable, str(FAKE_DEM), "--endpoint", endpoint, "--channel", str(ch),
               "--dem-ranks", "2", "--interval", str(INTERVAL), "--dt", str(DT_DEM),
               # DEM rank 0 outwaits the solver's start on a loaded machine: the run must end by the
               # CFD's 3 s timeout on channel 1, not by DEM 0 giving up first
               "--exchanges", str(EXCHANGES), "--parcels", str(case / "constant" / "parcels"),
               "--timeout", "30", *extra]
        procs.append(subprocess.Popen(cmd, stdout=open(case / f"log.dem{ch}", "w"),
                                      stderr=subprocess.STDOUT))
    t0 = time.monotonic()
    try:
        r = _sh("mpirun -np 2 bgkParcelFoam -parallel", case, "log.bgkParcelFoam", timeout=60)
        elapsed = time.monotonic() - t0
    finally:
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    log = (case / "log.bgkParcelFoam").read_text()
    print(f"\n[killed, parallel] solver exit {r.returncode} after {elapsed:.1f} s")
    assert r.returncode != 0
    # the request sent just before the death is lost (a wait of one timeout) or answered (the send finds
    # the connection gone)
    assert ("peer timeout after 3 s" in log or "the peer has disconnected" in log) and "channel 1" in log, \
        log[-2000:]
    assert elapsed < 3 + 20


def _geometric_cell(x: np.ndarray) -> np.ndarray:
    """Cell index of blockMesh's 4 x 4 x 25 block of 2 mm cells (x fastest)."""
    i = np.floor(x / 0.002).astype(np.int64)
    return i[:, 0] + 4 * i[:, 1] + 16 * i[:, 2]


@pytest.mark.parametrize("cfd_ranks,dem_ranks", [(1, 1), (2, 2)])
def test_insert_delete_and_outside(base_case: Path, cfd_ranks: int, dem_ranks: int) -> None:
    """(d) parcels deleted/inserted between exchanges, some outside the mesh."""
    case, endpoint = _coupled_case(base_case, f"churn{cfd_ranks}{dem_ranks}", dem_ranks=dem_ranks)
    _run_coupled(case, endpoint, dem_ranks, cfd_ranks, "--mode", "churn", "--drop", "500",
                 "--insert", "300", "--outside", "7")
    bal = np.loadtxt(case / "postProcessing" / "bgkParcelCoupling" / "0" / "coupling.dat",
                     comments="#", ndmin=2)
    assert np.all(bal[:, 2] == 7 * dem_ranks), "outside-mesh count"
    prev: set[int] = set()
    for ch in range(dem_ranks):
        a = _answers(case, ch)
        prev = set()
        for k in range(EXCHANGES):
            tag = a[f"k{k}_tag"]
            x = a[f"k{k}_sent_position"]
            cell = a[f"k{k}_cell_id"]
            ksl = a[f"k{k}_ksl"]
            outside = (x[:, 0] > 0.008)
            assert outside.sum() == 7
            assert np.all(cell[outside] == -1) and np.all(ksl[outside] == 0)
            assert np.all(a[f"k{k}_cell_volume"][outside] == 0)
            assert np.all(a[f"k{k}_gas_velocity"][outside] == 0)
            inside = ~outside
            assert np.array_equal(cell[inside], _geometric_cell(x[inside]))
            np.testing.assert_allclose(a[f"k{k}_cell_volume"][inside], 8e-9, rtol=1e-9)
            assert np.all(ksl[inside] > 0)
            cur = set(tag.tolist())
            if k:
                assert len(prev - cur) >= 500 // dem_ranks - 1 and len(cur - prev) > 0
            prev = cur
    # momentum balance of the gas source over all ranks, every step
    fgas, fdrag = bal[:, 5:8], bal[:, 8:11]
    err = np.linalg.norm(fgas + fdrag, axis=1) / np.linalg.norm(fdrag, axis=1)
    assert err.max() < 1e-8


def test_window_not_whole_cfd_steps(base_case: Path) -> None:
    """couplingInterval*demTimeStep = 7.5 ms with deltaT 5 ms is refused."""
    case, _ = _coupled_case(base_case, "badWindow", interval=75)
    r = _sh("bgkParcelFoam", case, "log.bgkParcelFoam", timeout=60)
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode != 0
    assert "is not a whole number of CFD steps" in log and "75*0.0001" in log, log[-2000:]


def test_dem_with_other_interval_refused(base_case: Path) -> None:
    """The handshake compares couplingInterval; a mismatch stops both sides."""
    case, endpoint = _coupled_case(base_case, "badInterval")
    dem = subprocess.Popen([sys.executable, str(FAKE_DEM), "--endpoint", endpoint,
                            "--interval", "50", "--dt", str(DT_DEM), "--exchanges", "2",
                            "--parcels", str(case / "constant" / "parcels")],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    r = _sh("bgkParcelFoam", case, "log.bgkParcelFoam", timeout=60)
    out, _ = dem.communicate(timeout=30)
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode != 0 and dem.returncode != 0
    assert "coupling_interval is 100 here, 50 on the peer" in log, log[-2000:]
    assert "coupling_interval" in out
