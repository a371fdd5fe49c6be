"""Exception hierarchy of the coupler (mirrors ``bgkcoupling::`` in C++)."""

from __future__ import annotations

__all__ = [
    "CouplingError",
    "ProtocolError",
    "ChecksumError",
    "SchemaVersionError",
    "FieldMismatchError",
    "HandshakeError",
    "PeerTimeoutError",
    "PeerAbortError",
    "ReplayError",
]


class CouplingError(RuntimeError):
    """Base class of every error raised by :mod:`bgk_coupling`."""


class ProtocolError(CouplingError):
    """A message is malformed or arrives out of order (bad magic, length, type, step, tags)."""


class ChecksumError(ProtocolError):
    """The CRC-32 stored in a header does not match the bytes received."""


class SchemaVersionError(ProtocolError):
    """The peer speaks a different schema version."""


class FieldMismatchError(ProtocolError):
    """The field lists of the two sides differ (names, dtypes, components or order)."""


class HandshakeError(ProtocolError):
    """The handshake parameters (roles, ranks, channel, interval) do not agree."""


class PeerTimeoutError(CouplingError):
    """No message could be sent to or received from the peer within the timeout."""


class PeerAbortError(CouplingError):
    """The peer sent an ABORT message; ``reason`` holds its text."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


class ReplayError(CouplingError):
    """A replayed run diverges from its recording, or the recording is exhausted."""
