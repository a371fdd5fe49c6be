"""`bgkcfd run-coupled`: checks before starting, failures of either code,
Ctrl-C — both codes always stop, nothing hangs."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bgkcfd import CoupledRunError, load_case, run_coupled
from bgkcfd.cases import settling

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "settling"


def variant(tmp_path, name="stokes", **changes):
    v = dict(settling.VARIANTS[name], **changes)
    run_dir = tmp_path / name
    settling._write_variant(CASE, run_dir, v, seed=15485863)
    return run_dir


def processes_in(folder: Path) -> list[str]:
    """Command lines of live processes whose working directory is inside folder."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cwd = os.readlink(f"/proc/{pid}/cwd")
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if cwd.startswith(str(folder)) and ("bgkParcelFoam" in cmd or "liggghts-bgk" in cmd):
            found.append(cmd)
    return found


def test_window_must_be_whole_cfd_steps(tmp_path):
    run_dir = variant(tmp_path, interval=75)  # 75 x 2e-5 = 1.5 ms against deltaT 1 ms
    with pytest.raises(CoupledRunError, match=r"75 x 2e-05 = 0.0015 s is not a whole number of CFD steps "
                                              r"\(deltaT 0.001 s, ratio 1.5\)"):
        load_case(run_dir)


def test_end_time_must_be_whole_windows(tmp_path):
    run_dir = variant(tmp_path, end=0.0105)
    with pytest.raises(CoupledRunError, match="endTime 0.0105 s is not a whole number of coupling windows"):
        load_case(run_dir)


@pytest.mark.parametrize("line,words", [
    ("ranks = 0", "dem.ranks = 0: expected an integer > 0"),
    ("interval = 2.5", "coupling.interval = 2.5: expected an integer > 0"),
    ("timestep = -1e-4", "dem.timestep = -0.0001: expected a number > 0"),
])
def test_bad_settings(tmp_path, line, words):
    run_dir = variant(tmp_path)
    toml = (run_dir / "coupled.toml").read_text()
    key = line.split(" = ")[0]
    toml = re.sub(rf"^{key} = .*$", line, toml, count=1, flags=re.M)
    (run_dir / "coupled.toml").write_text(toml)
    with pytest.raises(CoupledRunError, match=re.escape(words)):
        load_case(run_dir)


def test_failing_dem_stops_the_cfd(tmp_path):
    run_dir = variant(tmp_path)
    dem = run_dir / "dem" / "in.dem"
    dem.write_text(dem.read_text().replace("fix integr all nve/sphere", "fix integr all nve/sphere bogus"))
    start = time.monotonic()
    with pytest.raises(CoupledRunError) as err:
        run_coupled(run_dir, progress=None)
    assert "LIGGGHTS exited with code" in str(err.value)
    assert "ERROR" in str(err.value) and "nve/sphere" in str(err.value)
    assert time.monotonic() - start < 30
    assert processes_in(run_dir) == []


def test_failing_cfd_stops_the_dem(tmp_path):
    run_dir = variant(tmp_path)
    props = run_dir / "cfd" / "constant" / "couplingProperties"
    props.write_text(props.read_text().replace("dragModel           WenYu;", "dragModel           Stokes;"))
    with pytest.raises(CoupledRunError) as err:
        run_coupled(run_dir, progress=None)
    assert "OpenFOAM exited with code" in str(err.value)
    assert "Stokes" in str(err.value)
    assert processes_in(run_dir) == []


def test_ctrl_c_stops_both(tmp_path):
    # a run that cannot end by itself before it is interrupted: a 5 um parcel settling at
    # 2 mm/s for 200 s in a 1 m column (a minute or more of wall time); shorter runs ended
    # on their own (finite-Re: the parcel left its column; 5 s of Stokes: 3.4 s wall)
    run_dir = variant(tmp_path, "stokes", end=200.0, height=1.0)
    # as from a terminal: SIGINT at its default, even when this test runs in a background
    # job of a non-interactive shell (which starts children with SIGINT ignored)
    proc = subprocess.Popen([sys.executable, "-m", "bgkcfd.cli", "run-coupled", str(run_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    log = run_dir / "cfd" / "log.bgkParcelFoam"
    deadline = time.monotonic() + 60
    # interrupt once the CFD has taken a step
    while time.monotonic() < deadline and not (log.exists() and "\nTime = " in log.read_text(errors="replace")):
        time.sleep(0.1)
    assert processes_in(run_dir), "both codes should be running"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted; both codes stopped" in err
    time.sleep(0.5)
    assert processes_in(run_dir) == []
