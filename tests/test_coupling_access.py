"""Who may couple, on the real codes: LIGGGHTS (fix cfd/coupling), bgkParcelFoam (zmqParcelSource) and
``bgkcfd run-coupled`` on cases/settling.

* strangers that connect first (another run's token, no token) are refused by the CFD, which logs each
  once and goes on waiting; the run's DEM, which comes last, then couples to the end;
* the runner gives both codes one token of 256 bits in their environment, never on a command line;
* an endpoint beyond loopback is refused by the CFD without ``bindAllInterfaces`` (and by the fix without
  ``bind_all_interfaces yes``: tests/test_fix_cfd_coupling_errors.py), and runs with it, warned;
* a timeout of 1e20 s is refused by the CFD (the fix: tests/test_fix_cfd_coupling_errors.py; the runner:
  tests/test_coupled_toml.py).

The strangers are ``bgk_coupling.testing.Stranger``; each CFD and DEM here is a process started by the test
and stopped by it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_coupled_toml import edit_toml, free_port
from test_fix_cfd_coupling import Peer, deck, peers, py_peer, read_log, run_deck  # noqa: F401  (fixtures)
from test_runner_faults import variant

import bgk_coupling as bc
from bgk_coupling.testing import Stranger, hello
from bgkcfd import CoupledRunError, load_case
from bgkcfd._config import parse_endpoint
from bgkcfd._coupled import _bash, _kill, cfd_command, dem_command, new_token, prepare_cfd, run_openfoam
from bgkcfd._liggghts import mpi_environment

REFUSED = "handshake refused by the CFD side of channel 0: "


def refusal_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if "refused a connection" in ln]


@pytest.mark.openfoam
def test_strangers_first_are_refused_and_the_real_run_completes(tmp_path: Path) -> None:
    """Another run's DEM (a HELLO right in every entry but the token) and one without a token reach the CFD
    before the run's LIGGGHTS; both are refused without taking the channel, and the run ends normally."""
    run_dir = variant(tmp_path)
    edit_toml(run_dir, "coupling", f'endpoint = "tcp://127.0.0.1:{free_port()}"')
    case = load_case(run_dir)
    ep = parse_endpoint(case.endpoint, dem_ranks=1, bind_all_interfaces=False)
    prepare_cfd(case, ep.bind)
    token, stale = new_token(), new_token()
    cfd_log = case.cfd_case / "log.bgkParcelFoam"
    cfd = _bash(f"exec {cfd_command(case)}", case.cfd_case, cfd_log, {bc.TOKEN_VARIABLE: token})
    other = anonymous = None
    try:
        # connected before the CFD binds: ZeroMQ delivers the HELLO as soon as it does
        other = Stranger(ep.connect, hello(token=stale, coupling_interval=case.interval))
        assert other.answer(timeout=120) == REFUSED + "its HELLO carries another run's token"
        other.send(hello(token=stale, coupling_interval=case.interval))  # dropped, not logged again
        anonymous = Stranger(ep.connect, hello(token=None, coupling_interval=case.interval))
        assert anonymous.answer(timeout=60) == REFUSED + "its HELLO carries no token, this run requires one"
        assert cfd.poll() is None, cfd_log.read_text()[-3000:]  # still waiting for its DEM
        dem = subprocess.run(dem_command(case, ep), cwd=case.dem_input.parent, capture_output=True, text=True,
                             errors="replace", env={**mpi_environment(), bc.TOKEN_VARIABLE: token}, timeout=300)
        assert dem.returncode == 0, dem.stdout[-3000:]
        assert cfd.wait(timeout=120) == 0, cfd_log.read_text()[-3000:]
    finally:
        _kill(cfd)
        for s in (other, anonymous):
            if s is not None:
                s.close()
    assert (run_dir / "dem" / "final.txt").exists()  # the DEM ran to its end
    log = cfd_log.read_text()
    assert refusal_lines(log) == [
        "zmqParcelSource: channel 0: refused a connection (role 'dem', channel '0'): its HELLO carries another "
        "run's token; still waiting for this run's DEM",
        "zmqParcelSource: channel 0: refused a connection (role 'dem', channel '0'): its HELLO carries no token, "
        "this run requires one; still waiting for this run's DEM"], log[-3000:]
    assert "channel 0 connected (LIGGGHTS 3.8 fix cfd/coupling)" in log
    assert "token             from the environment" in log
    for text in (log, dem.stdout, (run_dir / "dem" / "log.liggghts").read_text(),
                 (case.cfd_case / "constant" / "couplingRun").read_text()):
        assert token not in text and stale not in text
    assert "WARNING" not in dem.stdout  # tcp with a token: nothing to warn about


def _environ(pid: str) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes()
    return dict(kv.split("=", 1) for kv in raw.decode(errors="replace").split("\0") if "=" in kv)


@pytest.mark.openfoam
def test_runner_gives_both_codes_one_token_in_their_environment(tmp_path: Path) -> None:
    """While the run goes on, bgkParcelFoam and liggghts-bgk have the same BGK_COUPLING_TOKEN of 64 hex digits
    in their environment, and no process's command line shows it."""
    run_dir = variant(tmp_path, end=0.2)  # long enough to look at the running codes
    proc = subprocess.Popen([sys.executable, "-m", "bgkcfd.cli", "run-coupled", str(run_dir), "--quiet"],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={k: v for k, v in os.environ.items()
                                                                    if k != bc.TOKEN_VARIABLE})
    tokens: dict[str, str] = {}
    leaked: list[str] = []
    try:
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and len(tokens) < 2:
            for pid in filter(str.isdigit, os.listdir("/proc")):
                try:
                    cwd = os.readlink(f"/proc/{pid}/cwd")
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                    env = _environ(pid)
                except OSError:
                    continue
                code = "bgkParcelFoam" if "bgkParcelFoam" in cmd else "liggghts-bgk" if "liggghts-bgk" in cmd \
                    else None
                if code and cwd.startswith(str(run_dir)) and bc.TOKEN_VARIABLE in env:
                    tokens[code] = env[bc.TOKEN_VARIABLE]
            time.sleep(0.05)
        if tokens:
            for pid in filter(str.isdigit, os.listdir("/proc")):  # every command line this user can read
                try:
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
                except OSError:
                    continue
                if any(t in cmd for t in tokens.values()):
                    leaked.append(cmd)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert set(tokens) == {"bgkParcelFoam", "liggghts-bgk"}, tokens.keys()
    assert tokens["bgkParcelFoam"] == tokens["liggghts-bgk"]
    assert re.fullmatch(r"[0-9a-f]{64}", tokens["bgkParcelFoam"])  # 256 bits
    assert not leaked, leaked
    for log in (run_dir / "cfd" / "log.bgkParcelFoam", run_dir / "dem" / "log.liggghts",
                run_dir / "dem" / "screen.liggghts"):
        assert tokens["bgkParcelFoam"] not in log.read_text(errors="replace")


def _prepared(tmp_path: Path, endpoint: str) -> Path:
    """cases/settling with mesh and couplingRun for ``endpoint``, bindAllInterfaces false."""
    run_dir = variant(tmp_path)
    case = load_case(run_dir)
    prepare_cfd(case, endpoint)
    return case.cfd_case


@pytest.mark.openfoam
@pytest.mark.parametrize("host, words", [
    ("*", "host '*' is every network interface"),
    ("0.0.0.0", "host '0.0.0.0' is every network interface"),
    ("192.0.2.7", "host '192.0.2.7' is not a loopback address"),
])
def test_cfd_refuses_an_endpoint_beyond_loopback(tmp_path: Path, host: str, words: str) -> None:
    endpoint = f"tcp://{host}:{free_port()}"
    cfd = _prepared(tmp_path, endpoint)
    with pytest.raises(CoupledRunError) as err:
        run_openfoam("bgkParcelFoam", cfd, timeout=300)
    assert (f"Invalid value for keyword 'endpoint': \"{endpoint}\" ({words}, so other machines could connect; expected "
            "a loopback host (127.0.0.1, ::1, localhost) or an ipc:// address, or 'bindAllInterfaces true')"
            in str(err.value)), str(err.value)


@pytest.mark.openfoam
@pytest.mark.parametrize("port", ["99999999999", "70000"])
def test_cfd_refuses_a_port_outside_its_range(tmp_path: Path, port: str) -> None:
    cfd = _prepared(tmp_path, f"tcp://127.0.0.1:{port}")
    with pytest.raises(CoupledRunError) as err:
        run_openfoam("bgkParcelFoam", cfd, timeout=300)
    assert f"endpoint 'tcp://127.0.0.1:{port}': port {port}: expected 1 to 65535" in str(err.value), str(err.value)
    assert "stoi" not in str(err.value)


@pytest.mark.openfoam
def test_cfd_on_all_interfaces_with_the_option_runs_and_warns(tmp_path: Path) -> None:
    """bindAllInterfaces true: tcp://* is taken, with a warning, and the run's DEM is admitted by its token."""
    port = free_port()
    run_dir = variant(tmp_path)
    edit_toml(run_dir, "coupling", f'endpoint = "tcp://*:{port}"')
    case = load_case(run_dir, bind_all_interfaces=True)
    ep = parse_endpoint(case.endpoint, dem_ranks=1, bind_all_interfaces=True)
    prepare_cfd(case, ep.bind)
    assert "bindAllInterfaces true;" in (case.cfd_case / "constant" / "couplingRun").read_text()
    token = new_token()
    cfd_log = case.cfd_case / "log.bgkParcelFoam"
    cfd = _bash(f"exec {cfd_command(case)}", case.cfd_case, cfd_log, {bc.TOKEN_VARIABLE: token})
    try:
        dem = subprocess.run(dem_command(case, ep), cwd=case.dem_input.parent, capture_output=True, text=True,
                             errors="replace", env={**mpi_environment(), bc.TOKEN_VARIABLE: token}, timeout=300)
        assert dem.returncode == 0, dem.stdout[-3000:]
        assert cfd.wait(timeout=120) == 0, cfd_log.read_text()[-3000:]
    finally:
        _kill(cfd)
    log = cfd_log.read_text()
    assert (f"endpoint \"tcp://*:{port}\": host '*' is every network interface (bindAllInterfaces true): other machines "
            "can connect; only a HELLO with this run's token is admitted") in " ".join(log.split()), log[-3000:]


@pytest.mark.openfoam
@pytest.mark.parametrize("key", ["timeout", "handshakeTimeout"])
def test_cfd_refuses_a_timeout_of_1e20(tmp_path: Path, key: str) -> None:
    cfd = _prepared(tmp_path, "ipc:///tmp/bgkc-never/ch{channel}")
    run = cfd / "constant" / "couplingRun"
    run.write_text(re.sub(rf"^{key}\s+[^;]+;", f"{key} 1e20;", run.read_text(), flags=re.M))
    with pytest.raises(CoupledRunError) as err:
        run_openfoam("bgkParcelFoam", cfd, timeout=300)
    assert f"Invalid value for keyword '{key}': 1e+20 (expected [0.1, 86400])" in str(err.value), str(err.value)


def test_fix_beyond_loopback_with_the_keyword_runs_and_warns(tmp_path: Path, peers: list[Peer]) -> None:
    """endpoint tcp://0.0.0.0 (this machine, through every interface) with bind_all_interfaces yes: allowed,
    and rank 0 warns, also that there is no token."""
    port = free_port()
    peer = py_peer(peers, f"tcp://127.0.0.1:{port}", tmp_path / "peer.jsonl", interval=5, ksl=1e-6)
    run = run_deck(tmp_path, deck(n=2, coupling=f"every 5 endpoint tcp://0.0.0.0:{port} bind_all_interfaces yes "
                                              "timeout 30", steps=10, dt=1e-4, dump_every=0))
    assert peer.wait() == 0, peer.err
    out = " ".join(run.output.split())
    assert (f"WARNING: fix cfd/coupling: endpoint tcp://0.0.0.0:{port}: host '0.0.0.0' is every network interface "
            "(bind_all_interfaces yes): parcel data cross the network unencrypted") in out, run.output[-2000:]
    assert (f"WARNING: fix cfd/coupling: no BGK_COUPLING_TOKEN in the environment: the CFD side admits whichever "
            f"process connects to tcp://0.0.0.0:{port} first") in out
    assert [e["step"] for e in read_log(tmp_path / "peer.jsonl")] == [0, 5]  # coupled (step 10: deferred)
