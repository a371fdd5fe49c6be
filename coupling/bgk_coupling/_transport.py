"""Transports move whole encoded messages; they know nothing of their content
except in replay verification, and a gate's verdict.

* :class:`ZmqTransport` - one ZeroMQ socket per channel: ``ROUTER`` on the
  CFD side (it binds; one connection is admitted as the peer, any other is
  refused without taking its place), ``DEALER`` on the DEM side.
* :class:`RecordingTransport` - wraps another transport and writes every
  message sent or received to the recording directory.
* :class:`ReplayTransport` - plays one side's recorded messages back to the
  other side, checking what that side sends against the recording.
"""

from __future__ import annotations

import errno
import os
import re
import time
from pathlib import Path
from typing import Callable, Literal, Protocol

import zmq

from ._access import exposure
from ._codec import peek_header
from ._errors import CouplingError, PeerTimeoutError, ReplayError

__all__ = [
    "Gate",
    "Transport",
    "ZmqTransport",
    "RecordingTransport",
    "ReplayTransport",
    "channel_endpoint",
    "message_path",
]

Role = Literal["dem", "cfd"]

Gate = Callable[[bytes], bytes | None]
"""Judges the first message of each connection to a binding transport: ``None`` admits the connection
as the channel's peer (only while there is none); bytes refuse it: they are sent back to that connection
(an ABORT saying why), and everything else it sends is dropped."""


class Transport(Protocol):
    """What :class:`~bgk_coupling.Channel` needs from a transport.

    A transport whose peer is whoever connects (:class:`ZmqTransport` binding) also has
    ``set_gate(gate: Gate)``; the CFD-side :class:`~bgk_coupling.Channel` installs its admission
    check through it.  Transports without it (replay) have no strangers to refuse.
    """

    def send(self, data: bytes, *, timeout: float) -> None:
        """Send one message; raise :class:`PeerTimeoutError` if not possible within ``timeout`` s."""

    def recv(self, *, timeout: float) -> bytes | None:
        """Receive one message; ``None`` if nothing arrived within ``timeout`` s."""

    def close(self) -> None:
        """Release resources; never blocks."""


def channel_endpoint(base: str, channel: int) -> str:
    """Endpoint of ``channel`` (= DEM rank) derived from a base endpoint.

    ``{channel}`` in ``base`` is replaced by the channel number; otherwise a
    ``tcp://host:port`` endpoint gets ``port + channel`` (both in 1..65535,
    else ValueError).

    Examples
    --------
    >>> channel_endpoint("tcp://127.0.0.1:5600", 3)
    'tcp://127.0.0.1:5603'
    >>> channel_endpoint("ipc:///tmp/bgk-{channel}", 3)
    'ipc:///tmp/bgk-3'
    """
    if channel < 0:
        raise ValueError(f"channel {channel}: expected >= 0")
    if "{channel}" in base:
        return base.replace("{channel}", str(channel))
    m = re.fullmatch(r"(tcp://.*):(\d+)", base)
    if not m:
        raise ValueError(f"endpoint {base!r}: expected tcp://host:port or a '{{channel}}' placeholder")
    digits = m.group(2)
    port = int(digits) if len(digits) <= 5 else 0
    if not 1 <= port <= 65535:
        raise ValueError(f"endpoint {base!r}: port {digits}: expected 1 to 65535")
    if port + channel > 65535:
        raise ValueError(f"endpoint {base!r}: port {digits} + channel {channel} = {port + channel}: "
                         "expected at most 65535")
    return f"{m.group(1)}:{port + channel}"


CLOSE_LINGER_MS = 1000  # at most this long to flush the last message on close
_SEND_RETRY_S = 0.001  # a full peer pipe is retried this often until the send timeout


class ZmqTransport:
    """ZeroMQ socket of one channel; the CFD side binds (``ROUTER``), the DEM side connects (``DEALER``).

    The binding side serves one peer: the first connection whose first message the gate admits
    (``set_gate``; without a gate, the first connection that sends anything).  Connections refused by
    the gate get the gate's answer and are ignored from then on; connections after the admitted one
    are judged the same way, so a stranger neither takes the peer's place nor disturbs it.

    Parameters
    ----------
    endpoint
        ZeroMQ endpoint of this channel, e.g. ``tcp://127.0.0.1:5600``.
    bind
        ``True`` on the CFD side (server), ``False`` on the DEM side.
    context
        Optional shared :class:`zmq.Context`.
    bind_all_interfaces
        Allow an endpoint that reaches other machines (a wildcard, a network address: `exposure`);
        refused otherwise.

    Raises
    ------
    ValueError
        ``endpoint`` reaches other machines and ``bind_all_interfaces`` is false.
    CouplingError
        ZeroMQ cannot bind or connect it.
    """

    def __init__(self, endpoint: str, *, bind: bool, context: zmq.Context[zmq.Socket[bytes]] | None = None,
                 bind_all_interfaces: bool = False) -> None:
        problem = exposure(endpoint)
        if problem is not None and not bind_all_interfaces:
            raise ValueError(f"endpoint {endpoint!r}: {problem}, so other machines could reach the channel: "
                             "expected a loopback host (127.0.0.1, ::1, localhost) or an ipc:// address, "
                             "or bind_all_interfaces=True")
        self.endpoint = endpoint
        self._bind = bind
        self._own_ctx = context is None
        self._ctx = context if context is not None else zmq.Context()
        self._sock: zmq.Socket[bytes] = self._ctx.socket(zmq.ROUTER if bind else zmq.DEALER)
        self._sock.setsockopt(zmq.LINGER, 0)
        if bind:
            # a send to a connection that is gone fails instead of vanishing
            self._sock.setsockopt(zmq.ROUTER_MANDATORY, 1)
        self._gate: Gate | None = None
        self._peer: bytes | None = None  # routing id of the admitted connection
        self._refused: set[bytes] = set()  # routing ids of refused connections
        try:
            if bind:
                self._sock.bind(endpoint)
            else:
                self._sock.connect(endpoint)
        except zmq.ZMQError as exc:
            self._sock.close(0)
            raise CouplingError(f"cannot {'bind' if bind else 'connect'} {endpoint}: {exc}") from None

    def set_gate(self, gate: Gate | None) -> None:
        """Judge the first message of every connection with ``gate`` (binding side; see `Gate`)."""
        self._gate = gate

    def send(self, data: bytes, *, timeout: float) -> None:
        if not self._bind:
            if not self._sock.poll(int(timeout * 1000), zmq.POLLOUT):
                raise PeerTimeoutError(f"peer timeout after {timeout:g} s: cannot send on {self.endpoint}")
            self._sock.send(data, zmq.NOBLOCK, copy=True)
            return
        if self._peer is None:
            raise PeerTimeoutError(f"cannot send on {self.endpoint}: no peer has been admitted")
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._sock.send_multipart([self._peer, data], zmq.NOBLOCK, copy=True)
                return
            except zmq.Again:
                if time.monotonic() >= deadline:
                    raise PeerTimeoutError(f"peer timeout after {timeout:g} s: cannot send on {self.endpoint}") from None
                time.sleep(_SEND_RETRY_S)
            except zmq.ZMQError as exc:
                if exc.errno == errno.EHOSTUNREACH:
                    raise PeerTimeoutError(f"cannot send on {self.endpoint}: the peer has disconnected") from None
                raise CouplingError(f"cannot send on {self.endpoint}: {exc}") from None

    def recv(self, *, timeout: float) -> bytes | None:
        if not self._bind:
            if not self._sock.poll(int(timeout * 1000), zmq.POLLIN):
                return None
            return self._sock.recv(zmq.NOBLOCK, copy=True)
        deadline = time.monotonic() + timeout
        first = True
        while True:
            left = deadline - time.monotonic()
            if not first and left <= 0:  # strangers that keep sending do not prolong the wait
                return None
            first = False
            if not self._sock.poll(max(0, int(left * 1000)), zmq.POLLIN):
                return None
            ident, *frames = self._sock.recv_multipart(zmq.NOBLOCK, copy=True)
            data = frames[0] if len(frames) == 1 else b"".join(frames)
            if ident == self._peer:
                return data
            if ident in self._refused:
                continue
            reply = self._gate(data) if self._gate is not None else None
            if reply is None and self._peer is None:
                self._peer = ident
                return data
            self._refused.add(ident)
            if reply is not None:
                try:  # best effort: a stranger that does not read is not waited for
                    self._sock.send_multipart([ident, reply], zmq.NOBLOCK, copy=True)
                except zmq.ZMQError:
                    pass

    def close(self) -> None:
        # a last ABORT or BYE may still be queued: give it up to CLOSE_LINGER_MS
        # to leave (a dead peer cannot hold the close longer than that)
        self._sock.close(CLOSE_LINGER_MS)
        if self._own_ctx:
            self._ctx.term()  # serves the linger: the message leaves before the process may exit


def message_path(directory: str | os.PathLike[str], channel: int, sender: Role, index: int) -> Path:
    """Path of the ``index``-th message (0-based) sent by ``sender`` on ``channel``.

    Examples
    --------
    >>> message_path("rec", 2, "dem", 7).as_posix()
    'rec/channel-0002/dem/00000007.bgkc'
    """
    return Path(directory) / f"channel-{channel:04d}" / sender / f"{index:08d}.bgkc"


def _peer(role: Role) -> Role:
    if role not in ("dem", "cfd"):
        raise ValueError(f"role {role!r}: expected 'dem' or 'cfd'")
    return "cfd" if role == "dem" else "dem"


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


class RecordingTransport:
    """Forward to ``inner`` and write every message to ``directory``.

    Parameters
    ----------
    inner
        The live transport.
    directory
        Recording root (see PROTOCOL.md, File transport).
    channel
        Channel number (DEM rank).
    role
        Role of the local side, ``"dem"`` or ``"cfd"``.
    """

    def __init__(self, inner: Transport, directory: str | os.PathLike[str], *, channel: int, role: Role) -> None:
        self._inner = inner
        self._dir = Path(directory)
        self._channel = channel
        self._role: Role = role
        self._peer: Role = _peer(role)
        self._n_sent = 0
        self._n_recv = 0
        for who in (role, self._peer):
            d = message_path(self._dir, channel, who, 0).parent
            if d.exists() and any(d.glob("*.bgkc")):
                raise CouplingError(f"recording directory {d} is not empty")

    def send(self, data: bytes, *, timeout: float) -> None:
        _write_atomic(message_path(self._dir, self._channel, self._role, self._n_sent), data)
        self._n_sent += 1
        self._inner.send(data, timeout=timeout)

    def recv(self, *, timeout: float) -> bytes | None:
        data = self._inner.recv(timeout=timeout)
        if data is not None:
            _write_atomic(message_path(self._dir, self._channel, self._peer, self._n_recv), data)
            self._n_recv += 1
        return data

    def set_gate(self, gate: Gate | None) -> None:
        """Forward the gate to the live transport: refused connections are not recorded."""
        set_gate = getattr(self._inner, "set_gate", None)
        if set_gate is not None:
            set_gate(gate)

    def close(self) -> None:
        self._inner.close()


class ReplayTransport:
    """Stand in for the peer using a recording.

    ``recv`` returns the peer's recorded messages in order; ``send`` compares
    the local side's message with the one recorded at the same position.

    Parameters
    ----------
    directory
        Recording root written by :class:`RecordingTransport` (Python or C++).
    channel
        Channel number (DEM rank).
    role
        Role of the *local* side, whose peer is replayed.
    verify
        ``"none"``: only count messages; ``"header"``: message type, step and
        channel must match the recording; ``"exact"``: bytes must be identical.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        *,
        channel: int,
        role: Role,
        verify: Literal["none", "header", "exact"] = "header",
    ) -> None:
        if verify not in ("none", "header", "exact"):
            raise ValueError(f"verify {verify!r}: expected 'none', 'header' or 'exact'")
        self._dir = Path(directory)
        self._channel = channel
        self._role: Role = role
        self._peer: Role = _peer(role)
        self._verify = verify
        self._n_sent = 0
        self._n_recv = 0
        if not message_path(self._dir, channel, self._peer, 0).exists():
            raise ReplayError(
                f"no recording of {self._peer} messages for channel {channel} in {self._dir}"
            )

    def send(self, data: bytes, *, timeout: float) -> None:
        path = message_path(self._dir, self._channel, self._role, self._n_sent)
        self._n_sent += 1
        if self._verify == "none":
            return
        if not path.exists():
            raise ReplayError(f"replay diverges: {self._role} sent message #{self._n_sent - 1}, recording has none ({path})")
        recorded = path.read_bytes()
        if self._verify == "exact":
            if recorded != data:
                h = peek_header(data)
                raise ReplayError(
                    f"replay diverges at {self._role} message #{self._n_sent - 1} (step {h.step}): bytes differ from {path}"
                )
            return
        a, b = peek_header(data), peek_header(recorded)
        if (a.msg_type, a.step, a.channel) != (b.msg_type, b.step, b.channel):
            raise ReplayError(
                f"replay diverges at {self._role} message #{self._n_sent - 1}: sent {a.msg_type.name} "
                f"step {a.step} channel {a.channel}, recording has {b.msg_type.name} step {b.step} "
                f"channel {b.channel} ({path})"
            )

    def recv(self, *, timeout: float) -> bytes | None:
        path = message_path(self._dir, self._channel, self._peer, self._n_recv)
        if not path.exists():
            raise ReplayError(
                f"recording exhausted: no {self._peer} message #{self._n_recv} for channel {self._channel} ({path})"
            )
        self._n_recv += 1
        return path.read_bytes()

    def close(self) -> None:
        pass
