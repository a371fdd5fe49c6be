"""Transports move whole encoded messages; they know nothing of their content
except in replay verification.

* :class:`ZmqTransport` - one ZeroMQ ``PAIR`` socket per channel.
* :class:`RecordingTransport` - wraps another transport and writes every
  message sent or received to the recording directory.
* :class:`ReplayTransport` - plays one side's recorded messages back to the
  other side, checking what that side sends against the recording.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Literal, Protocol

import zmq

from ._codec import peek_header
from ._errors import CouplingError, PeerTimeoutError, ReplayError

__all__ = [
    "Transport",
    "ZmqTransport",
    "RecordingTransport",
    "ReplayTransport",
    "channel_endpoint",
    "message_path",
]

Role = Literal["dem", "cfd"]


class Transport(Protocol):
    """What :class:`~bgk_coupling.Channel` needs from a transport."""

    def send(self, data: bytes, *, timeout: float) -> None:
        """Send one message; raise :class:`PeerTimeoutError` if not possible within ``timeout`` s."""

    def recv(self, *, timeout: float) -> bytes | None:
        """Receive one message; ``None`` if nothing arrived within ``timeout`` s."""

    def close(self) -> None:
        """Release resources; never blocks."""


def channel_endpoint(base: str, channel: int) -> str:
    """Endpoint of ``channel`` (= DEM rank) derived from a base endpoint.

    ``{channel}`` in ``base`` is replaced by the channel number; otherwise a
    ``tcp://host:port`` endpoint gets ``port + channel``.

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
    return f"{m.group(1)}:{int(m.group(2)) + channel}"


CLOSE_LINGER_MS = 1000  # at most this long to flush the last message on close


class ZmqTransport:
    """ZeroMQ ``PAIR`` socket; the CFD side binds, the DEM side connects.

    Parameters
    ----------
    endpoint
        ZeroMQ endpoint of this channel, e.g. ``tcp://127.0.0.1:5600``.
    bind
        ``True`` on the CFD side (server), ``False`` on the DEM side.
    context
        Optional shared :class:`zmq.Context`.
    """

    def __init__(self, endpoint: str, *, bind: bool, context: zmq.Context[zmq.Socket[bytes]] | None = None) -> None:
        self.endpoint = endpoint
        self._own_ctx = context is None
        self._ctx = context if context is not None else zmq.Context()
        self._sock: zmq.Socket[bytes] = self._ctx.socket(zmq.PAIR)
        self._sock.setsockopt(zmq.LINGER, 0)
        try:
            if bind:
                self._sock.bind(endpoint)
            else:
                self._sock.connect(endpoint)
        except zmq.ZMQError as exc:
            self._sock.close(0)
            raise CouplingError(f"cannot {'bind' if bind else 'connect'} {endpoint}: {exc}") from None

    def send(self, data: bytes, *, timeout: float) -> None:
        if not self._sock.poll(int(timeout * 1000), zmq.POLLOUT):
            raise PeerTimeoutError(f"peer timeout after {timeout:g} s: cannot send on {self.endpoint}")
        self._sock.send(data, zmq.NOBLOCK, copy=True)

    def recv(self, *, timeout: float) -> bytes | None:
        if not self._sock.poll(int(timeout * 1000), zmq.POLLIN):
            return None
        return self._sock.recv(zmq.NOBLOCK, copy=True)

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
