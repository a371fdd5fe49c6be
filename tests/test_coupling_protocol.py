"""Tests of the CFD-DEM coupler (coupling/): Python <-> C++ over real ZeroMQ
sockets between real processes, file record/replay, the failure modes
(checksum, schema version, fields, tags, dead or stalled peer), and admission:
strangers and stale runs refused by the run's token without taking the
channel, endpoints beyond loopback and unbounded timeouts refused.

The C++ peer is built with coupling/build.sh if needed.  Every subprocess has
a timeout, so a hang fails the test instead of blocking the run.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

import bgk_coupling as bc
from bgk_coupling._channel import parse_entries
from bgk_coupling.testing import Stranger, cfd_reply, count_mismatches, dem_parcels, hello

COUPLING = Path(__file__).resolve().parents[1] / "coupling"

PROC_TIMEOUT = 20.0  # seconds; no subprocess may live longer


# -- fixtures -------------------------------------------------------------------
@pytest.fixture(scope="session")
def build_dir() -> Path:
    out = subprocess.run(["bash", str(COUPLING / "build.sh")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, f"coupling/build.sh failed:\n{out.stderr[-3000:]}"
    return Path(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def peer_exe(build_dir: Path) -> Path:
    exe = build_dir / "bgk-coupling-peer"
    assert exe.is_file()
    return exe


@pytest.fixture
def ipc_base() -> Iterator[str]:
    d = tempfile.mkdtemp(prefix="bgkc-")  # short path: ipc endpoints are limited to ~100 chars
    yield f"ipc://{d}/ch{{channel}}"
    shutil.rmtree(d, ignore_errors=True)


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    """A peer subprocess that is always reaped."""

    def __init__(self, args: list[str], token: str | None = None) -> None:
        env = dict(os.environ)
        env.pop(bc.TOKEN_VARIABLE, None)
        if token is not None:
            env[bc.TOKEN_VARIABLE] = token
        self.p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.out = self.err = ""

    def wait(self, timeout: float = PROC_TIMEOUT) -> int:
        try:
            self.out, self.err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"peer {self.p.args} still running after {timeout} s (hang)")
        return self.p.returncode

    def summary(self) -> dict[str, object]:
        return json.loads(self.out.strip().splitlines()[-1])

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.out, self.err = self.p.communicate(timeout=5)


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for pr in started:
        if pr.p.poll() is None:
            pr.kill()


def cpp(procs: list[Proc], exe: Path, *args: str, token: str | None = None) -> Proc:
    pr = Proc([str(exe), *args], token)
    procs.append(pr)
    return pr


def py_peer(procs: list[Proc], *args: str, token: str | None = None) -> Proc:
    pr = Proc([sys.executable, "-m", "bgk_coupling.peer", *args], token)
    procs.append(pr)
    return pr


def dem_channel(transport: bc.Transport, **kw: object) -> bc.Channel:
    args: dict[str, object] = dict(role="dem", channel=0, dem_ranks=1, coupling_interval=10, timeout=5.0)
    args.update(kw)
    return bc.Channel(transport, **args)  # type: ignore[arg-type]


def cfd_channel(transport: bc.Transport, **kw: object) -> bc.Channel:
    args: dict[str, object] = dict(role="cfd", channel=0, dem_ranks=1, coupling_interval=10, timeout=5.0)
    args.update(kw)
    return bc.Channel(transport, **args)  # type: ignore[arg-type]


def run_dem(ch: bc.Channel, exchanges: int, *, k0: int = 0) -> int:
    """Drive a DEM channel with the fake parcels; returns mismatching values."""
    bad = 0
    for k in range(k0, k0 + exchanges):
        req = dem_parcels(k, channel=ch.channel)
        ch.send_parcels(10 * (k + 1), 1e-4 * (k + 1), req)
        rep = ch.recv_parcels()
        assert rep is not None
        assert rep.arrays["tag"].tolist() == req["tag"].tolist()  # request order restored
        bad += count_mismatches(req, rep.arrays)
    return bad


# -- codec (pure Python) --------------------------------------------------------
def test_crc32_matches_reference_vector() -> None:
    assert bc.crc32(b"123456789") == 0xCBF43926
    assert bc.crc32(b"56789", bc.crc32(b"1234")) == 0xCBF43926


def test_codec_round_trip_and_every_corruption_detected() -> None:
    schema = bc.default_schema()
    m = bc.Message(bc.MessageType.DEM_TO_CFD, step=30, time=3e-4, sender_rank=1, channel=1, seq=7,
                   arrays=dem_parcels(2, channel=1))
    data = bc.encode(m, schema)
    assert len(data) == 64 + 12 * 8 * 10
    d = bc.decode(data, schema)
    assert (d.step, d.seq, d.channel, d.parcel_count) == (30, 7, 1, 12)
    np.testing.assert_array_equal(d.arrays["position"], m.arrays["position"])
    assert bc.encode(d, schema) == data
    for i in range(0, len(data), 5):
        bad = bytearray(data)
        bad[i] ^= 0x04
        with pytest.raises(bc.ProtocolError):
            bc.decode(bytes(bad), schema)
    bad = bytearray(data)
    bad[300] ^= 0x01
    with pytest.raises(bc.ChecksumError, match=r"checksum mismatch in DEM_TO_CFD message at step 30 \(channel 1\)"):
        bc.decode(bytes(bad), schema)
    with pytest.raises(bc.ProtocolError, match="truncated"):
        bc.decode(data[:40], schema)
    with pytest.raises(bc.ProtocolError, match="length mismatch"):
        bc.decode(data[:-8], schema)


def test_channel_endpoint_and_owner_rule() -> None:
    assert bc.channel_endpoint("tcp://10.0.0.1:5600", 2) == "tcp://10.0.0.1:5602"
    assert bc.channel_endpoint("ipc:///tmp/x-{channel}", 5) == "ipc:///tmp/x-5"
    assert bc.channel_endpoint("tcp://127.0.0.1:65534", 1) == "tcp://127.0.0.1:65535"
    for base, channel, words in [("tcp://127.0.0.1:99999999999", 0, "port 99999999999: expected 1 to 65535"),
                                 ("tcp://127.0.0.1:0", 0, "port 0: expected 1 to 65535"),
                                 ("tcp://127.0.0.1:65535", 2, "port 65535 + channel 2 = 65537: expected at most")]:
        with pytest.raises(ValueError, match=re.escape(words)):
            bc.channel_endpoint(base, channel)
    with pytest.raises(ValueError, match="owned by CFD rank 1"):
        cfd_channel(bc.ReplayTransport.__new__(bc.ReplayTransport), channel=1, dem_ranks=2, cfd_ranks=2, cfd_rank=0)


# -- C++ unit tests -------------------------------------------------------------
def test_cpp_unit_tests(build_dir: Path) -> None:
    exe = build_dir / "bgk-coupling-unittests"
    # libgtest-dev is in coupling/DEBIAN-PACKAGES: a missing test binary is a failed set-up
    assert exe.exists(), f"{exe} was not built (GoogleTest, libgtest-dev, missing at configure time?)"
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=PROC_TIMEOUT)
    assert out.returncode == 0, out.stdout[-3000:]
    assert "[  PASSED  ]" in out.stdout


# -- Python <-> C++ over real sockets --------------------------------------------
def test_python_dem_against_cpp_cfd_over_tcp(peer_exe: Path, procs: list[Proc]) -> None:
    port = free_tcp_port()
    ep = f"tcp://127.0.0.1:{port}"
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ep, "--timeout", "5")
    with dem_channel(bc.ZmqTransport(ep, bind=False)) as ch:
        peer = ch.handshake()
        assert peer["role"] == "cfd" and peer["software"].startswith("bgk-coupling-peer")
        assert ch.cfd_ranks == 1
        assert run_dem(ch, 5) == 0
    assert cfd.wait() == 0, cfd.err
    s = cfd.summary()
    assert s["exchanges"] == 5 and s["parcels"] == sum(10 + k for k in range(5))


def test_two_cpp_dem_ranks_against_one_python_cfd_rank(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    """Each DEM rank has its own channel; one CFD rank owns both (owner = channel % cfd_ranks)."""
    cfd = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, "--channel", "0", "--channel", "1",
                  "--dem-ranks", "2", "--timeout", "5")
    dems = [cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--channel", str(c), "--dem-ranks", "2",
                "--exchanges", "4", "--timeout", "5") for c in (0, 1)]
    for d in dems:
        assert d.wait() == 0, d.err
        s = d.summary()
        # exchange 0 inserts 10 tags; 3 more exchanges insert 3 and delete 2 each
        assert (s["exchanges"], s["inserted"], s["deleted"], s["mismatches"]) == (4, 19, 6, 0)
    assert cfd.wait() == 0, cfd.err
    s = cfd.summary()
    assert s["exchanges"] == 8 and s["channels"] == [0, 1]


def test_two_cfd_ranks_route_channels_by_owner(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    cfds = [cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--channel", str(c), "--dem-ranks", "2",
                "--cfd-ranks", "2", "--cfd-rank", str(c), "--timeout", "5") for c in (0, 1)]
    for c in (0, 1):
        with dem_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, c), bind=False), channel=c, dem_ranks=2) as ch:
            assert ch.handshake()["cfd_rank"] == str(c)
            assert ch.cfd_ranks == 2
            assert run_dem(ch, 2) == 0
    for pr in cfds:
        assert pr.wait() == 0, pr.err


# -- insertion / deletion / tag errors -------------------------------------------
def test_reply_must_answer_exactly_the_tags_sent(ipc_base: str) -> None:
    ep = bc.channel_endpoint(ipc_base, 0)
    errors: list[BaseException] = []

    def cfd_side() -> None:
        t = bc.ZmqTransport(ep, bind=True)
        ch = cfd_channel(t)
        try:
            ch.handshake()
            req = ch.recv_parcels()
            assert req is not None
            rep = cfd_reply(req.arrays)
            bad = {k: v[1:] for k, v in rep.items()}  # one parcel missing
            with pytest.raises(bc.ProtocolError, match="must carry the request's tags"):
                ch.send_parcels(req.step, req.time, bad)
            # bypass the check to see that the DEM side detects it too
            t.send(bc.encode(bc.Message(bc.MessageType.CFD_TO_DEM, req.step, req.time, 0, 0, 2, arrays=bad),
                             ch.schema), timeout=2)
            data = t.recv(timeout=5)
            assert data is not None
            answer = bc.decode(data)
            assert answer.msg_type == bc.MessageType.ABORT
            raise bc.PeerAbortError("aborted", answer.text)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            errors.append(exc)
        finally:
            t.close()

    th = threading.Thread(target=cfd_side)
    th.start()
    ch = dem_channel(bc.ZmqTransport(ep, bind=False))
    ch.handshake()
    with pytest.raises(bc.ProtocolError, match="duplicate tags"):
        ch.send_parcels(5, 0.0, {**dem_parcels(0, channel=0), "tag": np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 9])})
    req = dem_parcels(0, channel=0)
    ch.send_parcels(10, 1e-4, req)
    with pytest.raises(bc.ProtocolError, match=r"does not answer the tags sent: missing \[10\]"):
        ch.recv_parcels()
    ch.close()
    th.join(10)
    assert not th.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], bc.PeerAbortError), errors
    assert "does not answer the tags sent" in errors[0].reason


def test_tag_changes() -> None:
    ins, dele = bc.tag_changes(dem_parcels(0, channel=0)["tag"], dem_parcels(1, channel=0)["tag"])
    assert ins.tolist() == [11, 12, 13] and dele.tolist() == [1, 2]


# -- record / replay ---------------------------------------------------------------
def test_record_then_replay_each_side_alone(peer_exe: Path, procs: list[Proc], ipc_base: str, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--record", str(rec))
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--exchanges", "4")
    assert dem.wait() == 0, dem.err
    assert cfd.wait() == 0, cfd.err
    dem_files = sorted((rec / "channel-0000" / "dem").glob("*.bgkc"))
    cfd_files = sorted((rec / "channel-0000" / "cfd").glob("*.bgkc"))
    assert [f.name for f in dem_files] == [f"{i:08d}.bgkc" for i in range(6)]  # HELLO, 4 parcels, BYE
    assert len(cfd_files) == 5  # WELCOME, 4 answers

    # byte compatibility: Python decodes every C++ message and re-encodes it identically
    schema = bc.default_schema()
    for f in dem_files + cfd_files:
        data = f.read_bytes()
        assert bc.encode(bc.decode(data, schema), schema) == data, f
    assert bc.decode(dem_files[0].read_bytes()).msg_type == bc.MessageType.HELLO

    # the DEM side alone (as the LIGGGHTS fix would be tested): Python DEM vs recorded C++ CFD
    with dem_channel(bc.ReplayTransport(rec, channel=0, role="dem", verify="header")) as ch:
        ch.handshake()
        assert run_dem(ch, 4) == 0
    # the CFD side alone (as the OpenFOAM solver would be tested): C++ CFD must reproduce its answers
    again = cpp(procs, peer_exe, "--role", "cfd", "--replay", str(rec), "--verify", "exact", "--timeout", "5")
    assert again.wait() == 0, again.err
    assert again.summary()["exchanges"] == 4
    # the Python CFD against the same recording
    pyc = py_peer(procs, "--role", "cfd", "--replay", str(rec), "--verify", "header", "--timeout", "2")
    assert pyc.wait() == 0, pyc.err

    # a DEM that diverges from the recording is told where
    with dem_channel(bc.ReplayTransport(rec, channel=0, role="dem")) as ch:
        ch.handshake()
        run_dem(ch, 1)
        with pytest.raises(bc.ReplayError, match="replay diverges at dem message #2: sent DEM_TO_CFD step 30"):
            ch.send_parcels(30, 0.0, dem_parcels(2, channel=0))
    # and one that runs past the end is told the recording is exhausted
    ch = dem_channel(bc.ReplayTransport(rec, channel=0, role="dem", verify="none"))
    ch.handshake()
    run_dem(ch, 4)
    ch.send_parcels(50, 0.0, dem_parcels(4, channel=0))
    with pytest.raises(bc.ReplayError, match="recording exhausted: no cfd message #5"):
        ch.recv_parcels()


def test_python_recording_replays_into_cpp_dem(peer_exe: Path, procs: list[Proc], ipc_base: str, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    cfd = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--record", str(rec))
    with dem_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=False)) as ch:
        ch.handshake()
        assert run_dem(ch, 3) == 0
    assert cfd.wait() == 0, cfd.err
    dem = cpp(procs, peer_exe, "--role", "dem", "--replay", str(rec), "--exchanges", "3", "--timeout", "2")
    assert dem.wait() == 0, dem.err
    assert dem.summary()["mismatches"] == 0


# -- failures ----------------------------------------------------------------------
def test_corrupted_message_from_cpp_detected_by_python(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--corrupt-step", "20")
    ch = cfd_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=True))
    ch.handshake()
    first = ch.recv_parcels()
    assert first is not None and first.step == 10
    ch.send_parcels(first.step, first.time, cfd_reply(first.arrays))
    with pytest.raises(bc.ChecksumError, match="checksum mismatch in DEM_TO_CFD message at step 20"):
        ch.recv_parcels()
    ch.close()
    assert dem.wait() == 1
    assert "peer aborted at step 10" in dem.err and "checksum mismatch" in dem.err, dem.err


class _Tamper:
    """Transport wrapper that rewrites outgoing bytes (to forge faults from Python)."""

    def __init__(self, inner: bc.Transport, *, version: int | None = None, flip_step: int | None = None) -> None:
        self.inner, self.version, self.flip_step = inner, version, flip_step

    def send(self, data: bytes, *, timeout: float) -> None:
        b = bytearray(data)
        if self.version is not None:
            b[4:6] = struct.pack("<H", self.version)
            b[60:64] = struct.pack("<I", bc.crc32(b[64:], bc.crc32(b[:60])))
        if self.flip_step is not None and struct.unpack_from("<q", b, 8)[0] == self.flip_step and len(b) > 100:
            b[100] ^= 0x80
        self.inner.send(bytes(b), timeout=timeout)

    def recv(self, *, timeout: float) -> bytes | None:
        return self.inner.recv(timeout=timeout)

    def close(self) -> None:
        self.inner.close()


def test_corrupted_message_from_python_detected_by_cpp(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5")
    ch = dem_channel(_Tamper(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=False), flip_step=10))
    ch.handshake()
    ch.send_parcels(10, 1e-4, dem_parcels(0, channel=0))
    with pytest.raises(bc.PeerAbortError, match="checksum mismatch in DEM_TO_CFD message at step 10"):
        ch.recv_parcels()
    ch.close()
    assert cfd.wait() == 1
    assert "error: checksum mismatch in DEM_TO_CFD message at step 10" in cfd.err, cfd.err


def test_schema_version_mismatch_rejected_both_ways(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    """A HELLO of another version is refused like a stranger's: the DEM is told at once, the CFD goes on
    waiting and names the refusal when its handshake times out."""
    other = str(bc.SCHEMA_VERSION + 1)
    words = f"schema version mismatch: message has version {other}, this side speaks {bc.SCHEMA_VERSION}"
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--wire-version", other)
    ch = cfd_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=True), handshake_timeout=3.0)
    with pytest.raises(bc.PeerTimeoutError, match="1 connection\\(s\\) refused, the first: channel 0: refused a "
                       f"connection \\(no readable header\\): {words}"):
        ch.handshake()
    ch.close()
    assert dem.wait() == 1
    assert "handshake refused by the CFD side of channel 0: " + words in dem.err, dem.err

    base2 = ipc_base.replace("/ch{channel}", "/v{channel}")
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", base2, "--timeout", "5", "--handshake-timeout", "3")
    ch = dem_channel(_Tamper(bc.ZmqTransport(bc.channel_endpoint(base2, 0), bind=False), version=int(other)))
    with pytest.raises(bc.PeerAbortError, match=words):
        ch.handshake()
    ch.close()
    assert cfd.wait() == 1
    assert "error: peer timeout after 3 s at step 0 (handshake)" in cfd.err and words in cfd.err, cfd.err


def test_field_mismatch_rejected_with_names(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--drop-field", "density")
    ch = cfd_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=True))
    with pytest.raises(bc.FieldMismatchError,
                       match=r"field mismatch in dem_to_cfd at index 5: this side has density:f64:1, peer has \(none\)"):
        ch.handshake()
    ch.close()
    assert dem.wait() == 1
    assert "peer aborted" in dem.err and "field mismatch in dem_to_cfd" in dem.err, dem.err


def test_interval_mismatch_rejected(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--interval", "20")
    ch = dem_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=False))
    with pytest.raises(bc.PeerAbortError, match="coupling_interval is 20 here, 10 on the peer"):
        ch.handshake()
    assert cfd.wait() == 1


def test_cpp_peer_killed_mid_run_python_times_out(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--die-step", "30")
    ch = dem_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=False), timeout=1.5)
    ch.handshake()
    assert run_dem(ch, 2) == 0
    ch.send_parcels(30, 3e-4, dem_parcels(2, channel=0))
    t0 = time.monotonic()
    with pytest.raises(bc.PeerTimeoutError, match=r"peer timeout after 1.5 s at step 30 \(channel 0, dem side waiting"):
        ch.recv_parcels()
    assert time.monotonic() - t0 < 3.0
    ch.close()
    assert cfd.wait() == -signal.SIGKILL


def test_python_peer_killed_mid_run_cpp_times_out(peer_exe: Path, procs: list[Proc], ipc_base: str,
                                                   tmp_path: Path) -> None:
    rec = tmp_path / "rec"  # the CFD's recording shows when the exchanges run
    cfd = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--record", str(rec))
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "1", "--handshake-timeout", "10",
              "--exchanges", "100000000")
    second_answer = bc.message_path(rec, 0, "cfd", 2)  # WELCOME, then two answers
    deadline = time.monotonic() + PROC_TIMEOUT
    while not second_answer.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert second_answer.exists(), "the exchanges did not start"
    assert dem.p.poll() is None and cfd.p.poll() is None  # 100000000 exchanges would take hours
    cfd.p.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    rc = dem.wait(timeout=5)
    assert time.monotonic() - t0 < 3.0
    assert rc == 1
    assert "error: peer timeout after 1 s at step" in dem.err and "dem side waiting for CFD->DEM parcels" in dem.err, dem.err


def test_stalled_cfd_and_absent_peer_time_out(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--stall-step", "20")
    ch = dem_channel(bc.ZmqTransport(bc.channel_endpoint(ipc_base, 0), bind=False), timeout=1.0)
    ch.handshake()
    run_dem(ch, 1)
    ch.send_parcels(20, 2e-4, dem_parcels(1, channel=0))
    with pytest.raises(bc.PeerTimeoutError, match="at step 20"):
        ch.recv_parcels()
    ch.close()
    cfd.kill()
    # nobody listening at all: the handshake times out
    nobody = bc.channel_endpoint(ipc_base.replace("/ch{channel}", "/none{channel}"), 0)
    t0 = time.monotonic()
    with pytest.raises(bc.PeerTimeoutError, match=r"at step 0 \(handshake\).*waiting for WELCOME"):
        dem_channel(bc.ZmqTransport(nobody, bind=False), handshake_timeout=0.5).handshake()
    assert time.monotonic() - t0 < 2.0


# -- admission: the run's token, endpoints, timeouts -------------------------------------
def refusal_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if "refused a connection" in ln]


@pytest.mark.parametrize("cfd_side", ["cpp", "python"])
def test_strangers_first_are_refused_and_the_run_then_completes(peer_exe: Path, procs: list[Proc],
                                                                 cfd_side: str) -> None:
    """A connection that says nothing, one with another run's token, one without any and one that sends no
    message of this protocol come first; the CFD refuses each that speaks (an ABORT to it, one log line, its
    later messages ignored), and its DEM, which comes last, runs the whole exchange."""
    token, stale = secrets.token_hex(32), secrets.token_hex(32)
    ep = f"tcp://127.0.0.1:{free_tcp_port()}"
    args = ("--role", "cfd", "--endpoint", ep, "--timeout", "10")
    cfd = cpp(procs, peer_exe, *args, token=token) if cfd_side == "cpp" else py_peer(procs, *args, token=token)
    silent = bc.ZmqTransport(ep, bind=False)  # connected first, never speaks: holds no place either
    other = Stranger(ep, hello(token=stale))
    assert other.answer(timeout=10) == "handshake refused by the CFD side of channel 0: its HELLO carries another " \
                                       "run's token"
    other.send(hello(token=stale))  # ignored from now on: neither answered nor logged again
    anonymous = Stranger(ep, hello(token=None))
    assert anonymous.answer(timeout=10) == "handshake refused by the CFD side of channel 0: its HELLO carries no " \
                                           "token, this run requires one"
    garbage = Stranger(ep, b"GET / HTTP/1.1\r\n\r\n")
    assert (garbage.answer(timeout=10) or "").startswith("handshake refused by the CFD side of channel 0: not a "
                                                         "message of this protocol: bad magic")
    assert cfd.p.poll() is None  # still waiting for its DEM
    dem_args = ("--role", "dem", "--endpoint", ep, "--timeout", "10", "--exchanges", "5")
    dem = py_peer(procs, *dem_args, token=token) if cfd_side == "cpp" else cpp(procs, peer_exe, *dem_args, token=token)
    assert dem.wait() == 0, dem.err
    assert dem.summary()["exchanges"] == 5 and dem.summary()["mismatches"] == 0
    assert cfd.wait() == 0, cfd.err
    assert cfd.summary()["exchanges"] == 5
    assert other.answer(timeout=0.2) is None and anonymous.answer(timeout=0.2) is None
    for s in (other, anonymous, garbage, silent):
        s.close()
    lines = refusal_lines(cfd.err)
    assert len(lines) == 3, cfd.err
    assert "channel 0: refused a connection (role 'dem', channel '0'): its HELLO carries another run's token; " \
           "still waiting for this run's DEM" in lines[0]
    assert "its HELLO carries no token, this run requires one" in lines[1]
    assert "channel 0: refused a connection (no readable header): not a message of this protocol: bad magic" \
        in lines[2]
    for text in (cfd.err, cfd.out, dem.err, dem.out):
        assert token not in text and stale not in text


def test_a_stale_runs_recorded_hello_is_refused(peer_exe: Path, procs: list[Proc], ipc_base: str,
                                                tmp_path: Path) -> None:
    """The HELLO of an earlier run, byte for byte (as its recording holds it, token included), is refused by the
    next run, whose DEM then couples."""
    first, second = secrets.token_hex(32), secrets.token_hex(32)
    rec = tmp_path / "rec"
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", "--record", str(rec),
              token=first)
    dem = py_peer(procs, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--exchanges", "2", token=first)
    assert dem.wait() == 0, dem.err
    assert cfd.wait() == 0, cfd.err
    recorded = (rec / "channel-0000" / "dem" / "00000000.bgkc").read_bytes()
    assert parse_entries(bc.decode(recorded).text)["token"] == first  # a recording holds the run's token

    cfd = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5", token=second)
    stale = Stranger(bc.channel_endpoint(ipc_base, 0), recorded)
    assert stale.answer(timeout=10) == "handshake refused by the CFD side of channel 0: its HELLO carries another " \
                                       "run's token"
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5", "--exchanges", "3",
              token=second)
    assert dem.wait() == 0, dem.err
    assert cfd.wait() == 0, cfd.err
    assert cfd.summary()["exchanges"] == 3
    stale.close()
    assert refusal_lines(cfd.err) == ["warning: channel 0: refused a connection (role 'dem', channel '0'): its HELLO "
                                      "carries another run's token; still waiting for this run's DEM"]


def test_token_on_one_side_only_is_refused(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    """By hand, the token is optional only if neither code has one: a DEM with a token is refused by a CFD
    without, and the other way round; each CFD goes on waiting (until it is stopped here)."""
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "20")
    dem = py_peer(procs, "--role", "dem", "--endpoint", ipc_base, "--timeout", "20", token=secrets.token_hex(16))
    assert dem.wait() == 1
    assert "its HELLO carries a token and this CFD has none (give BGK_COUPLING_TOKEN to both codes or to neither)" \
        in dem.err, dem.err
    assert cfd.p.poll() is None
    cfd.kill()
    assert len(refusal_lines(cfd.err)) == 1, cfd.err

    base2 = ipc_base.replace("/ch{channel}", "/t{channel}")
    cfd = py_peer(procs, "--role", "cfd", "--endpoint", base2, "--timeout", "20", token=secrets.token_hex(16))
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", base2, "--timeout", "20")
    assert dem.wait() == 1
    assert "its HELLO carries no token, this run requires one" in dem.err, dem.err
    assert cfd.p.poll() is None
    cfd.kill()
    assert len(refusal_lines(cfd.err)) == 1, cfd.err


def test_without_tokens_tcp_is_warned_and_ipc_is_not(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    ep = f"tcp://127.0.0.1:{free_tcp_port()}"
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ep, "--timeout", "5")
    dem = py_peer(procs, "--role", "dem", "--endpoint", ep, "--timeout", "5")
    assert dem.wait() == 0 and cfd.wait() == 0, cfd.err + dem.err
    for pr in (cfd, dem):
        assert f"warning: no BGK_COUPLING_TOKEN: the CFD side admits whichever process connects to {ep} first" \
            in pr.err, pr.err
    cfd = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, "--timeout", "5")
    dem = cpp(procs, peer_exe, "--role", "dem", "--endpoint", ipc_base, "--timeout", "5")
    assert dem.wait() == 0 and cfd.wait() == 0, cfd.err + dem.err
    assert "warning" not in cfd.err + dem.err


def test_bad_token_in_the_environment_is_named_not_shown(peer_exe: Path, procs: list[Proc], ipc_base: str) -> None:
    for pr in (cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, token="hushhush"),
               py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, token="hushhush")):
        assert pr.wait() != 0
        assert "BGK_COUPLING_TOKEN: 8 characters: expected 32 to 1024 printable ASCII characters" in pr.err, pr.err
        assert "hushhush" not in pr.err


@pytest.mark.parametrize("endpoint", ["tcp://*:{port}", "tcp://0.0.0.0:{port}", "tcp://192.0.2.7:{port}"])
def test_endpoint_beyond_loopback_needs_the_option(peer_exe: Path, procs: list[Proc], endpoint: str) -> None:
    ep = endpoint.format(port=free_tcp_port())
    for pr in (cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ep),
               py_peer(procs, "--role", "cfd", "--endpoint", ep)):
        assert pr.wait() == 2
        assert f"--endpoint {ep}: host '{ep[6:].rsplit(':', 1)[0]}' is" in pr.err and "--bind-all-interfaces" in pr.err
    with pytest.raises(ValueError, match="so other machines could reach the channel"):
        bc.ZmqTransport(ep, bind=True)


def test_all_interfaces_with_the_option_run_and_warn(peer_exe: Path, procs: list[Proc]) -> None:
    port = free_tcp_port()
    token = secrets.token_hex(32)
    cfd = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", f"tcp://*:{port}", "--bind-all-interfaces",
              "--timeout", "5", token=token)
    dem = py_peer(procs, "--role", "dem", "--endpoint", f"tcp://127.0.0.1:{port}", "--timeout", "5", token=token)
    assert dem.wait() == 0 and cfd.wait() == 0, cfd.err + dem.err
    assert f"warning: --endpoint tcp://*:{port}: host '*' is every network interface (--bind-all-interfaces): " \
           "other machines can reach the channel" in cfd.err, cfd.err


@pytest.mark.parametrize("option", ["--timeout", "--handshake-timeout"])
@pytest.mark.parametrize("value", ["1e20", "0", "0.05", "nan"])
def test_unbounded_timeouts_refused(peer_exe: Path, procs: list[Proc], ipc_base: str, option: str,
                                    value: str) -> None:
    cpp_peer_run = cpp(procs, peer_exe, "--role", "cfd", "--endpoint", ipc_base, option, value)
    assert cpp_peer_run.wait() == 2
    assert f"option {option}: '" in cpp_peer_run.err and "expected seconds in [0.1, 86400]" in cpp_peer_run.err
    py_peer_run = py_peer(procs, "--role", "cfd", "--endpoint", ipc_base, option, value)
    assert py_peer_run.wait() == 2
    assert f"{option} = {float(value)!r}: expected a number of seconds in [0.1, 86400]" in py_peer_run.err
    with pytest.raises(ValueError, match="expected > 0 and <= 86400 s"):
        cfd_channel(bc.ReplayTransport.__new__(bc.ReplayTransport), timeout=1e20)
