"""fix cfd/coupling failure modes: bad input (endpoints beyond loopback, unbounded
timeouts, a bad token in the environment among them), and a CFD peer that dies,
stalls, corrupts, speaks another version or other fields, or ends early.

Every failure must end LIGGGHTS with one clear ERROR line within the
coupling timeout (plus start-up), never a hang: each run has a hard limit.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from test_fix_cfd_coupling import (  # noqa: F401  (fixtures)
    Peer,
    cpp_peer,
    deck,
    ipc_base,
    peers,
    py_peer,
    read_log,
    run_deck,
)

from bgkcfd import LiggghtsError
from bgkcfd._liggghts import find_launcher, mpi_environment

TIMEOUT = 1.5  # s, the fix's coupling timeout in these tests
SLACK = 6.0  # s, start-up and shutdown on a loaded 2-core machine


def wait_bound(peer: Peer, ipc_base: str, channels: int = 1) -> None:
    """Until the Python peer has bound its sockets: it starts slower on a loaded machine than the fix's
    1.5 s handshake timeout."""
    files = [Path(ipc_base.replace("{channel}", str(c))[len("ipc://"):]) for c in range(channels)]
    deadline = time.monotonic() + 30
    while not all(f.exists() for f in files) and time.monotonic() < deadline and peer.p.poll() is None:
        time.sleep(0.01)
    assert all(f.exists() for f in files), f"the peer did not bind {files}"


def run_failing(workdir: Path, text: str, *, limit: float = TIMEOUT + SLACK) -> tuple[str, float]:
    """Run a deck that must fail; returns the ERROR line(s) and the wall time."""
    t0 = time.monotonic()
    with pytest.raises(LiggghtsError) as err:
        run_deck(workdir, text, timeout=limit + 10.0)
    elapsed = time.monotonic() - t0
    assert elapsed < limit, f"took {elapsed:.1f} s to fail: {err.value.message}"
    assert err.value.message.count("ERROR") == 1, err.value.output[-2000:]
    return err.value.message, elapsed


# -- (c) peer killed, stalled, corrupt, other schema -----------------------------------------
def cpp_cfd(peers: list[Peer], exe: Path, endpoint: str, *args: str) -> Peer:
    pr = Peer([str(exe), "--role", "cfd", "--endpoint", endpoint, "--timeout", "10", *args])
    peers.append(pr)
    return pr


@pytest.mark.parametrize(
    "fault, words",
    [
        (["--die-step", "20"], ["exchange failed, the CFD peer is dead or stalled",
                                "peer timeout after 1.5 s at step 20", "waiting for CFD->DEM parcels"]),
        (["--stall-step", "30"], ["the CFD peer is dead or stalled", "at step 30"]),
        (["--corrupt-step", "20"], ["corrupt message from the CFD peer",
                                    "checksum mismatch in CFD_TO_DEM message at step 20"]),
        (["--wire-version", "3"], ["handshake failed, the CFD peer speaks another protocol version",
                                   "schema version mismatch"]),
        (["--drop-field", "density"], ["the CFD peer aborted", "field mismatch in dem_to_cfd at index 5"]),
        (["--interval", "7"], ["the CFD peer aborted", "coupling_interval is 7 here, 10 on the peer"]),
    ],
    ids=["killed", "stalled", "checksum", "schema-version", "fields", "interval"],
)
def test_faulty_cpp_peer_ends_the_run_with_a_clear_error(tmp_path: Path, peers: list[Peer], cpp_peer: Path,
                                                         ipc_base: str, fault: list[str], words: list[str]) -> None:
    args = ["--interval", "10", *fault] if "--interval" not in fault else fault
    peer = cpp_cfd(peers, cpp_peer, ipc_base, *args)
    msg, _ = run_failing(tmp_path, deck(n=3, coupling=f"every 10 endpoint {ipc_base} timeout {TIMEOUT}", steps=50,
                                        dt=1e-4, dump_every=0))
    assert msg.startswith("ERROR on proc 0: fix cfd/coupling (channel 0): ")
    for w in words:
        assert w in msg, msg
    peer.kill()


def test_peer_killed_from_outside_mid_run(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """SIGKILL to the Python peer after its 3rd answer; LIGGGHTS fails within the timeout."""
    log = tmp_path / "peer.jsonl"
    peer = py_peer(peers, ipc_base, log, interval=10, ksl=1e-6)
    wait_bound(peer, ipc_base)
    text = deck(n=3, coupling=f"every 10 endpoint {ipc_base} timeout {TIMEOUT}", steps=100000, dt=1e-4,
                dump_every=0, thermo_every=1000)
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "in.cfd").write_text(text)
    dem = subprocess.Popen([str(find_launcher()), "-in", "in.cfd"], cwd=tmp_path, env=mpi_environment(),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           errors="replace")  # after error->one LIGGGHTS sometimes prints a garbled extra line
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and (not log.exists() or len(log.read_text().splitlines()) < 3):
            time.sleep(0.01)
        assert log.exists() and len(read_log(log)) >= 3, "the peer never answered"
        peer.p.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        out, _ = dem.communicate(timeout=TIMEOUT + SLACK)
        elapsed = time.monotonic() - t_kill
    finally:
        if dem.poll() is None:
            dem.kill()
            dem.communicate()
    assert dem.returncode != 0
    errors = [line for line in out.splitlines() if line.startswith("ERROR")]
    assert len(errors) == 1, out[-2000:]
    assert "the CFD peer is dead or stalled" in errors[0] and "peer timeout after 1.5 s" in errors[0]
    assert TIMEOUT * 0.5 < elapsed < TIMEOUT + SLACK, elapsed


def test_no_peer_at_all(tmp_path: Path, ipc_base: str) -> None:
    msg, elapsed = run_failing(tmp_path, deck(coupling=f"every 10 endpoint {ipc_base} timeout {TIMEOUT}", steps=10,
                                              dt=1e-4, dump_every=0))
    assert "handshake failed, no CFD peer answered" in msg and ipc_base in msg
    assert "waiting for WELCOME" in msg
    assert elapsed > TIMEOUT


def test_peer_ends_early_with_bye(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """The CFD ends first; also: a force fix defined after cfd/coupling is warned about."""
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=10, ksl=1e-6, bye_after=3)
    wait_bound(peer, ipc_base)
    text = deck(coupling=f"every 10 endpoint {ipc_base} timeout {TIMEOUT}", steps=100, dt=1e-4, dump_every=0)
    text = text.replace("fix integr all nve/sphere\n", "fix integr all nve/sphere\nfix grav all gravity 9.81 vector 0 0 -1\n")
    with pytest.raises(LiggghtsError) as err:
        run_deck(tmp_path, text, timeout=TIMEOUT + SLACK)
    assert "the CFD peer ended the coupling (BYE) at step 30" in err.value.message
    assert "fixes defined after it add forces in post_force (grav)" in err.value.output
    assert peer.wait() == 0, peer.err


def test_two_ranks_error_on_rank_1_is_shown(tmp_path: Path, peers: list[Peer], cpp_peer: Path, ipc_base: str) -> None:
    """Rank 1's peer dies; the error names channel 1 although rank 1 has no screen."""
    ok = cpp_cfd(peers, cpp_peer, ipc_base, "--interval", "10", "--dem-ranks", "2", "--channel", "0")
    bad = cpp_cfd(peers, cpp_peer, ipc_base, "--interval", "10", "--dem-ranks", "2", "--channel", "1",
                  "--die-step", "20")
    with pytest.raises(LiggghtsError) as err:
        run_deck(tmp_path, deck(n=8, coupling=f"every 10 endpoint {ipc_base} timeout {TIMEOUT}", steps=50, dt=1e-4,
                                dump_every=0), nprocs=2, timeout=TIMEOUT + SLACK + 10)
    assert "ERROR on proc 1: fix cfd/coupling (channel 1): exchange failed, the CFD peer is dead or stalled" in \
        err.value.message, err.value.output[-3000:]
    assert "at step 20" in err.value.message
    ok.kill()
    bad.kill()


# -- (f) bad input ------------------------------------------------------------------------------
EP = "ipc:///tmp/cfdc-never/ch{channel}"
BAD_INPUT = [
    # (fix arguments after the style name, words the message must contain)
    ("endpoint " + EP, ["keyword 'every N' is required"]),
    ("every 10", ["keyword 'endpoint ADDR' is required"]),
    ("every", ["keyword 'every' needs 1 value (N), got 0"]),
    ("every 0 endpoint " + EP, ["every N = '0': expected an integer >= 1"]),
    ("every -5 endpoint " + EP, ["every N = '-5'"]),
    ("every ten endpoint " + EP, ["every N = 'ten'"]),
    ("every 2.5 endpoint " + EP, ["every N = '2.5'"]),
    ("every 10 endpoint", ["keyword 'endpoint' needs 1 value (ADDR), got 0"]),
    ("every 10 endpoint localhost:5600", ["endpoint 'localhost:5600'", "tcp://host:port", "{channel}"]),
    ("every 10 endpoint tcp://127.0.0.1:99999999999", ["endpoint 'tcp://127.0.0.1:99999999999': port 99999999999: "
                                                       "expected 1 to 65535"]),
    ("every 10 endpoint tcp://127.0.0.1:70000", ["endpoint 'tcp://127.0.0.1:70000': port 70000: expected 1 to 65535"]),
    ("every 10 endpoint " + EP + " timeout", ["keyword 'timeout' needs 1 value (SECONDS), got 0"]),
    ("every 10 endpoint " + EP + " timeout 0", ["timeout SECONDS = '0': expected a real number in [0.1, 86400]"]),
    ("every 10 endpoint " + EP + " timeout 1e20", ["timeout SECONDS = '1e20': expected a real number in [0.1, 86400]"]),
    ("every 10 endpoint " + EP + " timeout 0.05", ["timeout SECONDS = '0.05': expected a real number in [0.1, 86400]"]),
    ("every 10 endpoint " + EP + " timeout -3", ["timeout SECONDS = '-3'"]),
    ("every 10 endpoint " + EP + " timeout soon", ["timeout SECONDS = 'soon'"]),
    ("every 10 endpoint " + EP + " timeout nan", ["timeout SECONDS = 'nan'"]),
    ("every 10 endpoint " + EP + " timeout inf", ["timeout SECONDS = 'inf'"]),
    ("every 10 endpoint " + EP + " transport", ["keyword 'transport' needs 1 value"]),
    ("every 10 endpoint " + EP + " transport pigeon", ["transport = 'pigeon'", "'zmq', 'record DIR' or 'replay DIR'"]),
    ("every 10 endpoint " + EP + " transport record", ["keyword 'transport' needs 2 values (record DIR), got 1"]),
    ("every 10 transport replay", ["keyword 'transport' needs 2 values (replay DIR), got 1"]),
    ("every 10 transport replay /nonexistent/rec", ["transport replay: no recording of cfd messages for channel 0"]),
    ("every 10 endpoint " + EP + " parcel_count", ["keyword 'parcel_count' needs 1 value (yes | no), got 0"]),
    ("every 10 endpoint " + EP + " parcel_count 3", ["parcel_count = '3': expected 'yes' or 'no'"]),
    ("every 10 endpoint " + EP + " colour red", ["unknown keyword 'colour'"]),
    ("every 10 endpoint tcp://*:5600", ["endpoint = 'tcp://*:5600': host '*' is every network interface, so parcel "
                                        "data and the run's token would cross the network", "expected a loopback host "
                                        "(127.0.0.1, ::1, localhost) or an ipc:// address, or the keyword "
                                        "'bind_all_interfaces yes'"]),
    ("every 10 endpoint tcp://0.0.0.0:5600", ["endpoint = 'tcp://0.0.0.0:5600': host '0.0.0.0' is every network "
                                              "interface", "'bind_all_interfaces yes'"]),
    ("every 10 endpoint tcp://192.0.2.7:5600", ["endpoint = 'tcp://192.0.2.7:5600': host '192.0.2.7' is not a "
                                                "loopback address", "'bind_all_interfaces yes'"]),
    ("every 10 endpoint tcp://192.0.2.7:5600 bind_all_interfaces no", ["host '192.0.2.7' is not a loopback address"]),
    ("every 10 endpoint " + EP + " bind_all_interfaces", ["keyword 'bind_all_interfaces' needs 1 value (yes | no), "
                                                          "got 0"]),
    ("every 10 endpoint " + EP + " bind_all_interfaces maybe", ["bind_all_interfaces = 'maybe': expected 'yes' or "
                                                                "'no'"]),
]


@pytest.mark.parametrize("args, words", BAD_INPUT, ids=[a for a, _ in BAD_INPUT])
def test_bad_input(tmp_path: Path, args: str, words: list[str]) -> None:
    msg, _ = run_failing(tmp_path, deck(coupling=args, steps=5, dt=1e-4, parcel_count=None), limit=SLACK)
    assert "fix cfd/coupling: " in msg or "fix cfd/coupling (channel 0): " in msg
    for w in words:
        assert w in msg, msg
    assert "stoi" not in msg
    assert not (tmp_path / "dump.txt").exists() or "TIMESTEP" not in (tmp_path / "dump.txt").read_text()


@pytest.mark.parametrize("token, words", [
    ("", "BGK_COUPLING_TOKEN: 0 characters: expected 32 to 1024 printable ASCII characters without spaces"),
    ("hushhush", "BGK_COUPLING_TOKEN: 8 characters: expected 32 to 1024"),
    ("hush hush " * 4, "BGK_COUPLING_TOKEN: character 5 of 40 is not printable ASCII or is a space"),
], ids=["empty", "short", "space"])
def test_bad_token_in_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, token: str,
                                      words: str) -> None:
    """The message names the variable and what is wrong with it, never its value."""
    monkeypatch.setenv("BGK_COUPLING_TOKEN", token)
    msg, _ = run_failing(tmp_path, deck(coupling=f"every 10 endpoint {EP}", steps=5, dt=1e-4, parcel_count=None),
                         limit=SLACK)
    assert "fix cfd/coupling: environment: " + words in msg, msg
    assert token == "" or "hush" not in msg


def test_parcel_count_yes_needs_the_property(tmp_path: Path) -> None:
    msg, _ = run_failing(tmp_path, deck(coupling=f"every 10 endpoint {EP} parcel_count yes", steps=5, dt=1e-4,
                                        parcel_count=None), limit=SLACK)
    assert "parcel_count yes needs per-atom property 'parcelCount'" in msg


def test_record_refuses_a_used_directory(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    (rec / "channel-0000" / "cfd").mkdir(parents=True)
    (rec / "channel-0000" / "cfd" / "00000000.bgkc").write_bytes(b"x")
    msg, _ = run_failing(tmp_path, deck(coupling=f"every 10 endpoint {EP} transport record {rec}", steps=5, dt=1e-4,
                                        parcel_count=None), limit=SLACK)
    assert "cannot open the channel" in msg and "is not empty" in msg
