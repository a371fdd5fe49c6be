"""The coupled runner under faults, on real LIGGGHTS + bgkParcelFoam runs of cases/settling:

* SIGTERM and SIGHUP of ``bgkcfd run-coupled`` (and ``bgkcfd run-case``) stop both codes;
* SIGTERM stops runs made side by side in threads (`run_in_parallel`), which signals do not reach;
* SIGKILL of the runner: both codes stop by themselves (parent-death signal), the watcher removes the
  socket folder and the lock file;
* the lock file refuses a second runner on a folder and is taken over from a dead one;
* the socket folder is removed after a normal run, a failed run and a failed preparation;
* a truncated DEM restart file is skipped for the checkpoint before it, with a warning (LIGGGHTS itself
  reads it without noticing), and so is a cut CFD time directory;
* a coupling error shows the ERROR line of LIGGGHTS (in its screen output, not in log.liggghts) and the
  FOAM FATAL ERROR block of OpenFOAM;
* a parallel rerun of a folder that ran serially leaves the parallel result in ``cfd/<time>``.

Faults are injected only into processes these tests start, by PID.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from bgkcfd import CoupledRunError, read_thermo, run_coupled
from bgkcfd._coupled import CoupledRunWarning, read_control
from bgkcfd._procs import LOCK_NAME
from bgkcfd._restart import restart_problem
from bgkcfd.cases import settling
from test_coupled_runner import processes_in

pytestmark = pytest.mark.openfoam
REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "cases" / "settling"


def variant(tmp_path: Path, name: str = "stokes", **changes: object) -> Path:
    v = dict(settling.VARIANTS[name], **changes)
    run_dir = tmp_path / name
    settling._write_variant(CASE, run_dir, v, seed=15485863)
    return run_dir


def long_variant(tmp_path: Path) -> Path:
    """A run that cannot end by itself within the test: 200 s of a 5 um parcel in a 1 m column."""
    return variant(tmp_path, end=200.0, height=1.0)


@pytest.fixture
def sock_tmp(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A short private TMPDIR for the runner's socket folders (ipc paths are limited to 107 bytes)."""
    d = Path(tempfile.mkdtemp(prefix="t12-", dir="/tmp"))
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    monkeypatch.setenv("TMPDIR", str(d))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def start_cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "bgkcfd.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_running(run_dir: Path, proc: subprocess.Popen[str], timeout: float = 90) -> None:
    """Until the CFD has taken a step and both codes are up."""
    log = run_dir / "cfd" / "log.bgkParcelFoam"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if log.exists() and "\nTime = " in log.read_text(errors="replace") and len(processes_in(run_dir)) >= 2:
            return
        time.sleep(0.1)
    raise AssertionError(f"the run in {run_dir} did not start within {timeout} s")


def socket_folder(run_dir: Path) -> Path:
    run = (run_dir / "cfd" / "constant" / "couplingRun").read_text()
    endpoint = re.search(r'endpoint\s+"ipc://([^"]+)"', run)
    assert endpoint, run
    return Path(endpoint.group(1)).parent


def wait_gone(run_dir: Path, timeout: float) -> float:
    """Seconds until no code process runs in run_dir (AssertionError after timeout)."""
    t0 = time.monotonic()
    while processes_in(run_dir):
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"still running after {timeout} s: {processes_in(run_dir)}")
        time.sleep(0.05)
    return time.monotonic() - t0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_signal_stops_both_codes(tmp_path: Path, sock_tmp: Path, sig: signal.Signals) -> None:
    run_dir = long_variant(tmp_path)
    proc = start_cli("run-coupled", str(run_dir))
    wait_running(run_dir, proc)
    sockets = socket_folder(run_dir)
    assert sockets.is_dir() and (run_dir / LOCK_NAME).exists()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig, err
    assert f"{sig.name} received; both codes stopped" in err
    assert processes_in(run_dir) == []
    assert not sockets.exists() and not (run_dir / LOCK_NAME).exists()


def test_signal_stops_run_case(tmp_path: Path, sock_tmp: Path) -> None:
    case = tmp_path / "settling"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    proc = start_cli("run-case", str(case))
    run_dir = case / "output" / "finite-re"  # the second variant, 400 windows: signalled while it runs
    wait_running(run_dir, proc, timeout=180)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM and "SIGTERM received; both codes stopped" in err, err
    assert processes_in(case) == [] and list(sock_tmp.glob("bgkcfd-*")) == []


PARALLEL_RUNS = """
import sys
from bgkcfd import run_coupled
from bgkcfd._procs import RunnerSignal, run_in_parallel, stop_signals

pass_stop, folders = sys.argv[1] == "stop", sys.argv[2:]
try:
    with stop_signals():
        run_in_parallel({f: (lambda stop, f=f: run_coupled(f, progress=None, stop=stop if pass_stop else None))
                         for f in folders})
except RunnerSignal as e:
    sys.exit(128 + e.signum)
"""


@pytest.mark.parametrize("stop", ["stop", "control"])
def test_signal_stops_runs_made_in_parallel_threads(tmp_path: Path, sock_tmp: Path, stop: str) -> None:
    """Two runs in threads of one runner; SIGTERM to it. The control does not hand the runs the stop event:
    its codes run on after the signal (the runner waits for them), as they did before the event existed."""
    run_dirs = [variant(tmp_path / name, end=200.0, height=1.0) for name in ("a", "b")]
    proc = subprocess.Popen([sys.executable, "-c", PARALLEL_RUNS, stop, *map(str, run_dirs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for run_dir in run_dirs:
        wait_running(run_dir, proc)
    proc.send_signal(signal.SIGTERM)
    if stop == "stop":
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert [processes_in(d) for d in run_dirs] == [[], []]
        assert list(sock_tmp.glob("bgkcfd-*")) == [] and not any((d / LOCK_NAME).exists() for d in run_dirs)
        return
    time.sleep(5.0)
    still = [processes_in(d) for d in run_dirs]
    os.kill(proc.pid, signal.SIGKILL)  # the codes then get their parent-death signal
    proc.communicate(timeout=10)
    for run_dir in run_dirs:
        wait_gone(run_dir, timeout=10)
    assert proc.returncode == -signal.SIGKILL and all(len(s) >= 2 for s in still), still


@pytest.mark.parametrize("ranks", [1, 2])
def test_sigkill_of_the_runner_stops_both_codes(tmp_path: Path, sock_tmp: Path, ranks: int) -> None:
    run_dir = long_variant(tmp_path)
    proc = start_cli("run-coupled", str(run_dir), "--dem-ranks", str(ranks), "--cfd-ranks", str(ranks))
    wait_running(run_dir, proc)
    assert len(processes_in(run_dir)) >= 2 * ranks
    sockets = socket_folder(run_dir)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=10)
    gone = wait_gone(run_dir, timeout=10)
    print(f"\nboth codes ({ranks} rank(s) each) gone {gone:.2f} s after the runner's SIGKILL")
    deadline = time.monotonic() + 10
    while (sockets.exists() or (run_dir / LOCK_NAME).exists()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not sockets.exists(), "socket folder left behind"
    assert not (run_dir / LOCK_NAME).exists(), "lock file left behind"


def test_second_runner_on_a_folder_is_refused(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = long_variant(tmp_path)
    proc = start_cli("run-coupled", str(run_dir))
    try:
        wait_running(run_dir, proc)
        control = (run_dir / "cfd" / "system" / "controlDict").read_text()
        with pytest.raises(CoupledRunError) as err:
            run_coupled(run_dir, progress=None)
        assert f"{run_dir} is in use by another bgkcfd runner, PID {proc.pid}" in str(err.value)
        second = subprocess.run([sys.executable, "-m", "bgkcfd.cli", "run-coupled", str(run_dir)],
                                capture_output=True, text=True, timeout=60)
        assert second.returncode == 1 and f"PID {proc.pid}" in second.stderr
        assert (run_dir / "cfd" / "system" / "controlDict").read_text() == control  # nothing touched
        assert len(processes_in(run_dir)) == 2 and proc.poll() is None  # the first run goes on
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=30)
    assert processes_in(run_dir) == []


def test_stale_lock_of_a_dead_runner_is_taken_over(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = variant(tmp_path)
    dead = subprocess.Popen(["true"])
    dead.wait()
    (run_dir / LOCK_NAME).write_text(f"{dead.pid}\n")
    with pytest.warns(CoupledRunWarning, match=rf"taking over the lock file .* left by PID {dead.pid}, which has "
                                               "ended"):
        run_coupled(run_dir, progress=None)
    assert (run_dir / "dem" / "final.txt").exists() and not (run_dir / LOCK_NAME).exists()


def test_socket_folder_removed_on_every_exit(tmp_path: Path, sock_tmp: Path) -> None:
    ok = variant(tmp_path / "ok")
    run_coupled(ok, progress=None)
    assert list(sock_tmp.glob("bgkcfd-*")) == []
    failing = variant(tmp_path / "failing")
    dem = failing / "dem" / "in.dem"
    dem.write_text(dem.read_text().replace("fix integr all nve/sphere", "fix integr all nve/sphere bogus"))
    with pytest.raises(CoupledRunError):
        run_coupled(failing, progress=None)
    assert list(sock_tmp.glob("bgkcfd-*")) == []
    no_mesh = variant(tmp_path / "no-mesh")
    (no_mesh / "cfd" / "system" / "blockMeshDict").write_text("FoamFile { version 2.0; format ascii; "
                                                            "class dictionary; object blockMeshDict; }\nbroken\n")
    with pytest.raises(CoupledRunError, match="'blockMesh' failed"):
        run_coupled(no_mesh, progress=None)
    assert list(sock_tmp.glob("bgkcfd-*")) == [] and not (no_mesh / LOCK_NAME).exists()


# -- restart files ----------------------------------------------------------------------------------------------

CHECKPOINT_DEM = """\
# settling with checkpoints (restart ${checkpoint} restart.*) and --restart
atom_style     granular
atom_modify    map array sort 1000 ${width}
boundary       f f f
newton         off
communicate    single vel yes
units          si
if "${restart} == 1" then "jump SELF restarted"
region         box block 0 ${width} 0 ${width} 0 ${height} units box
create_box     1 box
include        parcels.in
set            group all diameter ${d} density ${rho}
jump           SELF setup
label          restarted
read_restart   ${restartfile}
label          setup
neighbor       ${d} bin
neigh_modify   delay 0
pair_style     none
fix pc all property/atom parcelCount scalar yes no no ${np}
fix grav all gravity 9.81 vector 0 0 -1
fix cfd all cfd/coupling every ${interval} endpoint ${endpoint} timeout ${timeout}
fix integr all nve/sphere
timestep ${dt}
thermo_style custom step time
thermo ${interval}
restart ${checkpoint} restart.*
run ${steps}
"""


def checkpointing_variant(tmp_path: Path, end: float, every: float) -> Path:
    run_dir = variant(tmp_path, end=end)
    (run_dir / "dem" / "in.dem").write_text(CHECKPOINT_DEM)
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(re.sub(r"^writeInterval .*;", f"writeInterval {every!r};", control.read_text(), flags=re.M))
    return run_dir


def set_end(run_dir: Path, end: float) -> None:
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(re.sub(r"^endTime .*;", f"endTime {end!r};", control.read_text(), flags=re.M))


def test_restart_check_flags_every_cut_of_a_real_file(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = checkpointing_variant(tmp_path, end=0.004, every=0.002)
    run_coupled(run_dir, progress=None)
    good = run_dir / "dem" / "restart.100"
    data = good.read_bytes()
    assert restart_problem(good) is None
    cut = tmp_path / "cut"
    accepted = []
    for k in range(len(data)):
        cut.write_bytes(data[:k])
        if restart_problem(cut) is None:
            accepted.append(k)
    assert accepted == [], f"cuts of {len(data)} bytes taken for complete: {accepted}"


def test_truncated_restart_falls_back_to_the_previous_checkpoint(tmp_path: Path, sock_tmp: Path) -> None:
    # the first part: checkpoints at 0.004 s and 0.008 s (DEM steps 200, 400)
    run_dir = checkpointing_variant(tmp_path, end=0.008, every=0.004)
    run_coupled(run_dir, progress=None)
    latest = run_dir / "dem" / "restart.400"
    data = latest.read_bytes()
    latest.write_bytes(data[: len(data) // 2])  # a kill during the write: LIGGGHTS writes in place
    set_end(run_dir, 0.012)
    # with the earlier one cut too, nothing is left to restart from: refused, both named, nothing changed
    none_left = tmp_path / "none-left"
    shutil.copytree(run_dir, none_left)
    earlier = none_left / "dem" / "restart.200"
    earlier.write_bytes(earlier.read_bytes()[:-8])
    control = (none_left / "cfd" / "system" / "controlDict").read_text()
    with pytest.raises(CoupledRunError, match=r"no complete checkpoint to restart from: the checkpoint at 0.008 s is "
                                              r"skipped: dem/restart.400 truncated.*; the checkpoint at 0.004 s is "
                                              r"skipped: dem/restart.200 truncated"):
        run_coupled(none_left, restart=True, progress=None)
    assert (none_left / "cfd" / "system" / "controlDict").read_text() == control
    with pytest.warns(CoupledRunWarning) as record:
        run_coupled(run_dir, restart=True, progress=None)
    messages = [str(w.message) for w in record]
    assert any("the checkpoint at 0.008 s is skipped: dem/restart.400 truncated: ends inside" in m
               and "restarting from 0.004 s" in m for m in messages), messages
    assert any("removed the time directories 0.008" in m for m in messages), messages
    thermo = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    assert thermo["Step"][0] == 200 and thermo["Step"][-1] == 600  # continued from step 200 to the end
    assert "Starting time loop" in (run_dir / "cfd" / "log.bgkParcelFoam").read_text()
    assert float(read_control(run_dir / "cfd")["startTime"]) == 0.004    # as OpenFOAM reads it
    assert (run_dir / "cfd" / "0.012" / "U").exists() and (run_dir / "cfd" / "0.008" / "U").exists()


def test_cut_cfd_time_is_skipped(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = checkpointing_variant(tmp_path, end=0.008, every=0.004)
    run_coupled(run_dir, progress=None)
    u = run_dir / "cfd" / "0.008" / "U"
    u.write_bytes(u.read_bytes()[:200])
    set_end(run_dir, 0.012)
    with pytest.warns(CoupledRunWarning) as record:
        run_coupled(run_dir, restart=True, progress=None)
    assert any("the checkpoint at 0.008 s is skipped: CFD time 0.008 file cfd/0.008/U is incomplete (no closing "
               "line); restarting from 0.004 s" in str(w.message) for w in record), [str(w.message) for w in record]
    assert read_thermo(run_dir / "dem" / "log.liggghts")[-1]["Step"][0] == 200


# -- error messages --------------------------------------------------------------------------------------------

def test_coupling_error_shows_the_error_lines_of_both_codes(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = variant(tmp_path)
    dem = run_dir / "dem" / "in.dem"
    dem.write_text(dem.read_text().replace("cfd/coupling every ${interval}", "cfd/coupling every 25"))
    with pytest.raises(CoupledRunError) as err:
        run_coupled(run_dir, progress=None)
    message = str(err.value)
    screen = (run_dir / "dem" / "screen.liggghts").read_text(errors="replace")
    log = (run_dir / "dem" / "log.liggghts").read_text(errors="replace")
    dem_errors = [ln for ln in screen.splitlines() if ln.startswith("ERROR")]
    assert dem_errors and all(ln in message for ln in dem_errors), (message, screen)
    assert any(ln not in log for ln in dem_errors), "the DEM's error should be one log.liggghts lacks"
    assert "FOAM FATAL" in message and "coupling_interval" in message, message
    assert "LIGGGHTS (dem/screen.liggghts):" in message and "OpenFOAM (cfd/log.bgkParcelFoam):" in message
    assert processes_in(run_dir) == []


# -- parallel rerun --------------------------------------------------------------------------------------------

def test_parallel_rerun_of_a_serial_folder(tmp_path: Path, sock_tmp: Path) -> None:
    run_dir = variant(tmp_path)
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(re.sub(r"^writeInterval .*;", "writeInterval 0.005;", control.read_text(), flags=re.M))
    run_coupled(run_dir, progress=None)
    serial = run_dir / "cfd" / "0.01" / "U"
    assert serial.exists() and (run_dir / "cfd" / "0.005" / "U").exists()
    # mark the serial results: a rerun must replace or remove every one of them
    serial.write_text(serial.read_text().replace("internalField", "stale 1;\ninternalField", 1))
    control.write_text(re.sub(r"^writeInterval .*;", "writeInterval 0.01;", control.read_text(), flags=re.M))
    with pytest.warns(CoupledRunWarning, match=r"removed the time directories 0.005, 0.01 of an earlier run"):
        run_coupled(run_dir, cfd_ranks=2, progress=None)
    assert "nProcs : 2" in (run_dir / "cfd" / "log.bgkParcelFoam").read_text()
    assert (run_dir / "cfd" / "processor1" / "0.01" / "U").exists()
    # cfd/0.01 is the parallel run's, reconstructed; the serial run's 0.005 (not written again) is gone
    assert "stale" not in serial.read_text() and not (run_dir / "cfd" / "0.005").exists()
    assert re.search(r"^Time = 0.01$", (run_dir / "cfd" / "log.reconstructPar").read_text(), re.M)
