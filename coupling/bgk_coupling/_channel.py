"""One coupling channel = one DEM rank and the CFD rank that owns it.

A :class:`Channel` does the handshake, enforces the lock-step order
(DEM sends parcels for step N, CFD answers for the same tags at step N),
matches replies to requests by LIGGGHTS tag, and turns every failure into a
specific exception, after telling the peer with an ABORT message.

On the CFD side it also decides who the peer is: the first connection whose
HELLO carries this run's token (PROTOCOL.md section 5).  Any other
connection is refused, told why in an ABORT, logged once, and ignored; the
CFD goes on waiting for its DEM until the handshake timeout.
"""

from __future__ import annotations

import logging
import os
import platform
from types import TracebackType
from typing import Callable, Literal, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from ._access import MAX_TIMEOUT, TOKEN_VARIABLE, check_token, same_token
from ._codec import SCHEMA_VERSION, Message, MessageType, Schema, decode, default_schema, encode, peek_header
from ._errors import (
    CouplingError,
    HandshakeError,
    PeerAbortError,
    PeerTimeoutError,
    ProtocolError,
    SchemaVersionError,
)
from ._transport import Transport

_log = logging.getLogger("bgk_coupling")

MAX_LOGGED_REFUSALS = 10
"""Refused connections logged per channel; later ones are only counted (a flood cannot fill the log)."""

__all__ = ["Channel", "tag_changes", "parse_entries", "format_entries"]

Role = Literal["dem", "cfd"]


def format_entries(entries: Mapping[str, str]) -> str:
    """Handshake payload: ``key=value`` lines, each ended by ``\\n``."""
    for k, v in entries.items():
        if "=" in k or "\n" in k or "\n" in v:
            raise ValueError(f"handshake entry {k!r}={v!r}: no '=' in keys, no newlines")
    return "".join(f"{k}={v}\n" for k, v in entries.items())


def parse_entries(text: str) -> dict[str, str]:
    """Inverse of :func:`format_entries`."""
    out: dict[str, str] = {}
    for line in text.splitlines():
        if not line:
            continue
        key, sep, value = line.partition("=")
        if not sep:
            raise ProtocolError(f"handshake line {line!r}: expected key=value")
        out[key] = value
    return out


def tag_changes(
    previous: npt.ArrayLike, current: npt.ArrayLike
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Tags inserted and deleted between two exchanges.

    Examples
    --------
    >>> ins, dele = tag_changes([1, 2, 3], [2, 3, 7])
    >>> ins.tolist(), dele.tolist()
    ([7], [1])
    """
    a = np.asarray(previous, dtype=np.int64)
    b = np.asarray(current, dtype=np.int64)
    return np.setdiff1d(b, a), np.setdiff1d(a, b)


def _check_unique(tags: npt.NDArray[np.int64], what: str) -> None:
    if tags.size and np.unique(tags).size != tags.size:
        vals, counts = np.unique(tags, return_counts=True)
        raise ProtocolError(f"{what}: duplicate tags {vals[counts > 1][:10].tolist()}")


def _shown(value: object, limit: int = 40) -> str:
    """A peer's claim as it may be logged: repr, at most ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _int_entry(entries: Mapping[str, str], key: str) -> int:
    try:
        return int(entries[key])
    except KeyError:
        raise HandshakeError(f"handshake lacks entry {key!r}") from None
    except ValueError:
        raise HandshakeError(f"handshake entry {key}={entries[key]!r}: expected an integer") from None


class Channel:
    """Protocol endpoint of one channel.

    Parameters
    ----------
    transport
        :class:`~bgk_coupling.ZmqTransport`, or a recording/replay transport.
    role
        ``"dem"`` (LIGGGHTS rank) or ``"cfd"`` (OpenFOAM rank owning the channel).
    channel
        Channel number = DEM rank.
    dem_ranks
        Number of DEM ranks (= channels).
    coupling_interval
        DEM steps between exchanges; both sides must agree.
    cfd_ranks, cfd_rank
        CFD side only: rank count and own rank; the owner of channel ``c`` is
        ``c % cfd_ranks``.
    schema
        Field lists; :func:`~bgk_coupling.default_schema` if omitted.
    timeout
        Seconds to wait for any message after the handshake (> 0, at most 86400).
    handshake_timeout
        Seconds to wait for the handshake (peer start-up); ``timeout`` if omitted.
    token
        The run's token (`check_token`; usually `token_from_environment`). DEM side: sent in the
        HELLO. CFD side: a HELLO is admitted only if it carries the same token, or neither has one.
    on_refusal
        CFD side: called with one line for each refused connection (claimed role and channel, why;
        never a token); default: a warning on the ``bgk_coupling`` logger.

    Examples
    --------
    DEM side of a run with one exchange::

        with Channel(ZmqTransport(ep, bind=False), role="dem", channel=0,
                     dem_ranks=1, coupling_interval=10) as ch:
            ch.handshake()
            ch.send_parcels(10, 1e-4, arrays)
            reply = ch.recv_parcels()
    """

    def __init__(
        self,
        transport: Transport,
        *,
        role: Role,
        channel: int,
        dem_ranks: int,
        coupling_interval: int,
        cfd_ranks: int = 1,
        cfd_rank: int = 0,
        schema: Schema | None = None,
        timeout: float = 30.0,
        handshake_timeout: float | None = None,
        software: str = "",
        token: str | None = None,
        on_refusal: Callable[[str], None] | None = None,
    ) -> None:
        if role not in ("dem", "cfd"):
            raise ValueError(f"role {role!r}: expected 'dem' or 'cfd'")
        if not 0 <= channel < dem_ranks:
            raise ValueError(f"channel {channel}: expected 0 <= channel < dem_ranks={dem_ranks}")
        if coupling_interval < 1:
            raise ValueError(f"coupling_interval {coupling_interval}: expected >= 1")
        if role == "cfd" and not (cfd_ranks >= 1 and channel % cfd_ranks == cfd_rank):
            raise ValueError(f"channel {channel} is owned by CFD rank {channel % cfd_ranks}, not {cfd_rank}")
        for name, value in (("timeout", timeout), ("handshake_timeout", handshake_timeout)):
            if value is not None and not 0 < value <= MAX_TIMEOUT:
                raise ValueError(f"{name} {value}: expected > 0 and <= {MAX_TIMEOUT:g} s")
        if token is not None:
            check_token(token, "token")
        self.transport = transport
        self.role: Role = role
        self.channel = channel
        self.dem_ranks = dem_ranks
        self.cfd_ranks = cfd_ranks
        self.coupling_interval = coupling_interval
        self.schema = schema or default_schema()
        self.timeout = float(timeout)
        self.handshake_timeout = float(handshake_timeout if handshake_timeout is not None else timeout)
        self.rank = channel if role == "dem" else cfd_rank
        self.software = software or f"bgk_coupling-python {platform.python_version()} pid {os.getpid()}"
        self.token = token
        self.peer_entries: dict[str, str] = {}
        self._on_refusal = on_refusal or _log.warning
        self._admitted = False  # CFD: a connection was admitted as the peer
        self._refusals: list[str] = []  # CFD: one line per refused connection
        if role == "cfd":
            set_gate = getattr(transport, "set_gate", None)
            if set_gate is not None:
                set_gate(self._judge)
        self._seq = 0
        self._step = -(2**62)  # last step sent (dem) or received (cfd)
        self._pending_tags: npt.NDArray[np.int64] | None = None
        self._handshaken = False
        self._closed = False

    # -- low level ---------------------------------------------------------
    def _send(self, msg: Message, *, timeout: float | None = None) -> None:
        msg.seq = self._seq
        data = encode(msg, self.schema)
        self.transport.send(data, timeout=self.timeout if timeout is None else timeout)
        self._seq += 1

    def _recv(self, waiting_for: str, step_label: str, timeout: float) -> Message:
        data = self.transport.recv(timeout=timeout)
        if data is None:
            raise PeerTimeoutError(
                f"peer timeout after {timeout:g} s at step {step_label} "
                f"(channel {self.channel}, {self.role} side waiting for {waiting_for})"
            )
        try:
            msg = decode(data, self.schema)
        except ProtocolError as exc:
            self.abort(str(exc))
            raise
        if msg.msg_type == MessageType.ABORT:
            self._closed = True
            raise PeerAbortError(
                f"peer aborted at step {msg.step} (channel {msg.channel}, peer rank {msg.sender_rank}): {msg.text}",
                msg.text,
            )
        if msg.channel != self.channel:
            self._fail(f"message for channel {msg.channel} arrived on channel {self.channel}")
        return msg

    def _fail(self, text: str, cls: type[ProtocolError] = ProtocolError) -> None:
        self.abort(text)
        raise cls(text)

    def _simple(self, mt: MessageType, step: int, text: str = "") -> Message:
        return Message(mt, step=step, time=0.0, sender_rank=self.rank, channel=self.channel, text=text)

    # -- handshake ---------------------------------------------------------
    def _entries(self) -> dict[str, str]:
        e = {
            "schema_version": str(SCHEMA_VERSION),
            "role": self.role,
            "channel": str(self.channel),
            "dem_ranks": str(self.dem_ranks),
            "coupling_interval": str(self.coupling_interval),
            "timeout": f"{self.timeout:g}",
        }
        if self.role == "cfd":
            e["cfd_ranks"] = str(self.cfd_ranks)
            e["cfd_rank"] = str(self.rank)
        e.update(self.schema.texts())
        e["software"] = self.software
        if self.role == "dem" and self.token is not None:
            e["token"] = self.token
        return e

    # -- admission (CFD side) ------------------------------------------------
    def _admission_problem(self, data: bytes) -> tuple[str | None, str]:
        """Why the first message of a connection is refused (None: admitted), and what it claims to be."""
        claim = "no readable header"
        try:
            header = peek_header(data)
            claim = f"channel {header.channel} in its header"
            msg = decode(data, self.schema)
        except SchemaVersionError as exc:
            return str(exc), claim
        except ProtocolError as exc:
            return f"not a message of this protocol: {exc}", claim
        if self._admitted:
            return f"channel {self.channel} already has its DEM", claim
        if msg.msg_type != MessageType.HELLO:
            return f"its first message is {msg.msg_type.name}, expected HELLO", claim
        try:
            entries = parse_entries(msg.text)
        except ProtocolError as exc:
            return f"its HELLO is not key=value lines: {exc}", claim
        claim = f"role {_shown(entries.get('role'))}, channel {_shown(entries.get('channel'))}"
        given = entries.get("token")
        if self.token is None:
            if given is not None:
                return (f"its HELLO carries a token and this CFD has none (give {TOKEN_VARIABLE} to both codes or "
                        "to neither)"), claim
            return None, claim
        if given is None:
            return "its HELLO carries no token, this run requires one", claim
        if not same_token(given, self.token):
            return "its HELLO carries another run's token", claim
        return None, claim

    def _judge(self, data: bytes) -> bytes | None:
        """The gate of the CFD-side transport (see `bgk_coupling.Gate`)."""
        problem, claim = self._admission_problem(data)
        if problem is None:
            self._admitted = True
            return None
        line = f"channel {self.channel}: refused a connection ({claim}): {problem}"
        self._refusals.append(line)
        if len(self._refusals) <= MAX_LOGGED_REFUSALS:
            self._on_refusal(line + ("; still waiting for this run's DEM" if not self._admitted else ""))
        elif len(self._refusals) == MAX_LOGGED_REFUSALS + 1:
            self._on_refusal(f"channel {self.channel}: more connections refused, no longer logged one by one")
        reason = f"handshake refused by the CFD side of channel {self.channel}: {problem}"
        return encode(self._simple(MessageType.ABORT, 0, reason[:4000]), self.schema)

    def _refusal_summary(self) -> str:
        if not self._refusals:
            return ""
        return f"; {len(self._refusals)} connection(s) refused, the first: {self._refusals[0]}"

    def _check_peer(self, peer: dict[str, str]) -> None:
        want_role = "cfd" if self.role == "dem" else "dem"
        try:
            if peer.get("role") != want_role:
                raise HandshakeError(f"handshake: peer role {peer.get('role')!r}, expected {want_role!r}")
            if _int_entry(peer, "schema_version") != SCHEMA_VERSION:
                raise HandshakeError(
                    f"schema version mismatch: peer announces {peer['schema_version']}, this side speaks {SCHEMA_VERSION}"
                )
            for key, mine in (("channel", self.channel), ("dem_ranks", self.dem_ranks),
                              ("coupling_interval", self.coupling_interval)):
                theirs = _int_entry(peer, key)
                if theirs != mine:
                    raise HandshakeError(f"handshake mismatch: {key} is {mine} here, {theirs} on the peer")
            if self.role == "dem":
                self.cfd_ranks = _int_entry(peer, "cfd_ranks")
                owner = _int_entry(peer, "cfd_rank")
                if self.cfd_ranks < 1 or owner != self.channel % self.cfd_ranks:
                    raise HandshakeError(
                        f"handshake: channel {self.channel} answered by CFD rank {owner} of {self.cfd_ranks}, "
                        f"expected rank {self.channel % max(self.cfd_ranks, 1)}"
                    )
            self.schema.check_same(Schema.from_texts(peer))
        except ProtocolError as exc:
            self.abort(str(exc))
            raise

    def handshake(self) -> dict[str, str]:
        """Exchange HELLO (DEM) and WELCOME (CFD) and check that both sides agree.

        Returns
        -------
        dict
            The peer's handshake entries.

        Raises
        ------
        SchemaVersionError, FieldMismatchError, HandshakeError
            The sides disagree; the peer is sent an ABORT naming the difference.
        PeerTimeoutError
            The peer did not answer within ``handshake_timeout``.
        """
        if self._handshaken:
            raise ProtocolError("handshake already done")
        text = format_entries(self._entries())
        t = self.handshake_timeout
        if self.role == "dem":
            self._send(self._simple(MessageType.HELLO, 0, text), timeout=t)
            msg = self._recv("WELCOME", "0 (handshake)", t)
            if msg.msg_type != MessageType.WELCOME:
                self._fail(f"handshake: expected WELCOME, got {msg.msg_type.name}")
            self._check_peer(parse_entries(msg.text))
        else:
            try:
                msg = self._recv("HELLO", "0 (handshake)", t)
            except PeerTimeoutError as exc:
                raise PeerTimeoutError(str(exc) + self._refusal_summary()) from None
            if msg.msg_type != MessageType.HELLO:
                self._fail(f"handshake: expected HELLO, got {msg.msg_type.name}")
            self._check_peer(parse_entries(msg.text))
            self._send(self._simple(MessageType.WELCOME, 0, text), timeout=t)
        self.peer_entries = {k: v for k, v in parse_entries(msg.text).items() if k != "token"}
        self._handshaken = True
        return self.peer_entries

    # -- exchange ------------------------------------------------------------
    def send_parcels(self, step: int, time: float, arrays: Mapping[str, npt.ArrayLike]) -> None:
        """Send the parcels of this exchange.

        DEM side: all parcels the rank owns now (a full snapshot; parcels
        missing compared to the previous exchange are deleted, new tags are
        inserted).  CFD side: the answer to the last received message, same
        ``step`` and the same set of tags (any order).
        """
        if not self._handshaken or self._closed:
            raise ProtocolError("send_parcels before handshake or after close")
        tags = np.asarray(arrays["tag"])
        if tags.dtype.kind not in "iu":
            raise ProtocolError(f"tag array has dtype {tags.dtype}, expected int64")
        tags = tags.astype(np.int64)
        _check_unique(tags, f"send at step {step}")
        if self.role == "dem":
            if self._pending_tags is not None:
                raise ProtocolError(f"send_parcels at step {step}: reply to step {self._step} not received yet")
            if step <= self._step:
                raise ProtocolError(f"send_parcels: step {step} not after previous step {self._step}")
            mt = MessageType.DEM_TO_CFD
        else:
            if self._pending_tags is None or step != self._step:
                raise ProtocolError(f"send_parcels at step {step}: no request for that step is pending (last {self._step})")
            if tags.size != self._pending_tags.size or not np.array_equal(np.sort(tags), np.sort(self._pending_tags)):
                extra, missing = tag_changes(self._pending_tags, tags)
                raise ProtocolError(
                    f"reply at step {step} must carry the request's tags: missing {missing[:10].tolist()}, "
                    f"unknown {extra[:10].tolist()}"
                )
            mt = MessageType.CFD_TO_DEM
        msg = Message(mt, step=step, time=time, sender_rank=self.rank, channel=self.channel, arrays={k: np.asarray(v) for k, v in arrays.items()})
        self._send(msg)
        if self.role == "dem":
            self._step = step
            self._pending_tags = tags
        else:
            self._pending_tags = None

    def recv_parcels(self) -> Message | None:
        """Receive the next parcel message, or ``None`` if the peer said BYE.

        DEM side: the reply's arrays are reordered to the order of the tags
        sent, so row ``i`` belongs to the ``i``-th parcel sent.
        """
        if not self._handshaken or self._closed:
            raise ProtocolError("recv_parcels before handshake or after close")
        if self.role == "dem":
            if self._pending_tags is None:
                raise ProtocolError("recv_parcels: nothing sent since the last reply")
            msg = self._recv("CFD->DEM parcels", str(self._step), self.timeout)
            if msg.msg_type == MessageType.BYE:
                self._closed = True
                return None
            if msg.msg_type != MessageType.CFD_TO_DEM or msg.step != self._step:
                self._fail(f"expected CFD_TO_DEM at step {self._step}, got {msg.msg_type.name} at step {msg.step}")
            self._reorder(msg, self._pending_tags)
            self._pending_tags = None
            return msg
        if self._pending_tags is not None:
            raise ProtocolError(f"recv_parcels: reply to step {self._step} not sent yet")
        label = f"> {self._step}" if self._step > -(2**62) else "(first exchange)"
        msg = self._recv("DEM->CFD parcels", label, self.timeout)
        if msg.msg_type == MessageType.BYE:
            self._closed = True
            return None
        if msg.msg_type != MessageType.DEM_TO_CFD:
            self._fail(f"expected DEM_TO_CFD after step {self._step}, got {msg.msg_type.name} at step {msg.step}")
        if msg.step <= self._step:
            self._fail(f"DEM_TO_CFD step {msg.step} not after previous step {self._step}")
        tags = np.asarray(msg.arrays["tag"], dtype=np.int64)
        try:
            _check_unique(tags, f"DEM_TO_CFD at step {msg.step}")
        except ProtocolError as exc:
            self._fail(str(exc))
        self._step = msg.step
        self._pending_tags = tags.copy()
        return msg

    def _reorder(self, msg: Message, request: npt.NDArray[np.int64]) -> None:
        rep = msg.arrays["tag"]
        ok = rep.size == request.size and np.unique(rep).size == rep.size
        if ok:
            order = np.argsort(rep, kind="stable")
            pos = np.searchsorted(rep[order], request)
            pos = np.minimum(pos, max(rep.size - 1, 0))
            perm = order[pos] if rep.size else order
            ok = bool(np.array_equal(rep[perm], request))
        if not ok:
            extra, missing = tag_changes(request, rep)
            self._fail(
                f"CFD_TO_DEM at step {msg.step} does not answer the tags sent: missing {missing[:10].tolist()}, "
                f"unknown {extra[:10].tolist()}, {rep.size} rows for {request.size} parcels"
            )
        for k, v in msg.arrays.items():
            msg.arrays[k] = v[perm]

    # -- termination ---------------------------------------------------------
    def abort(self, reason: str) -> None:
        """Tell the peer that this side gives up (best effort, never blocks long)."""
        if self._closed:
            return
        self._closed = True
        try:
            step = self._step if self._step > -(2**62) else 0
            self._send(self._simple(MessageType.ABORT, step, reason[:4000]), timeout=min(self.timeout, 1.0))
        except CouplingError:
            pass
        # closing flushes the ABORT (bounded linger): a process that exits right
        # after aborting would otherwise lose it and leave the peer waiting
        self.transport.close()

    def close(self) -> None:
        """Send BYE (best effort, once) and close the transport."""
        if not self._closed and self._handshaken:
            self._closed = True
            try:
                step = self._step if self._step > -(2**62) else 0
                self._send(self._simple(MessageType.BYE, step), timeout=min(self.timeout, 1.0))
            except CouplingError:
                pass
        self._closed = True
        self.transport.close()

    def __enter__(self) -> Channel:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc is not None and not isinstance(exc, CouplingError):
            self.abort(f"{exc_type.__name__ if exc_type else 'error'}: {exc}")
        self.close()


def serve_cfd(channels: Sequence[Channel], answer: Callable[[Message], Mapping[str, npt.ArrayLike]]) -> int:
    """Answer every request on the CFD-side ``channels`` until each DEM says BYE.

    Parameters
    ----------
    channels
        Hand-shaken CFD-side channels (one per DEM rank served).
    answer
        Maps a DEM_TO_CFD message to the CFD_TO_DEM arrays (tag first).

    Returns
    -------
    int
        The number of requests answered.
    """
    served = 0
    open_channels = list(channels)
    while open_channels:
        for ch in list(open_channels):
            request = ch.recv_parcels()
            if request is None:
                open_channels.remove(ch)
                continue
            ch.send_parcels(request.step, request.time, answer(request))
            served += 1
    return served
