"""Coupler between LIGGGHTS (DEM) and OpenFOAM (CFD): protocol codec, ZeroMQ
and file transports, and the per-channel protocol logic.

The wire format is specified in ``coupling/PROTOCOL.md`` and implemented
byte-identically by the C++ headers in ``coupling/cpp/include/bgkcoupling``.

Examples
--------
>>> from bgk_coupling import Message, MessageType, encode, decode
>>> m = decode(encode(Message(MessageType.BYE, step=5, time=0.1, sender_rank=0, channel=0)))
>>> m.msg_type.name, m.step
('BYE', 5)
"""

from ._access import (
    MAX_TIMEOUT,
    MIN_TIMEOUT,
    TOKEN_VARIABLE,
    check_timeout,
    check_token,
    exposure,
    same_token,
    token_from_environment,
)
from ._channel import Channel, serve_cfd, tag_changes
from ._codec import (
    HEADER_SIZE,
    SCHEMA_VERSION,
    FieldSpec,
    Header,
    Message,
    MessageType,
    Schema,
    crc32,
    decode,
    default_schema,
    encode,
    peek_header,
)
from ._errors import (
    ChecksumError,
    CouplingError,
    FieldMismatchError,
    HandshakeError,
    PeerAbortError,
    PeerTimeoutError,
    ProtocolError,
    ReplayError,
    SchemaVersionError,
)
from ._transport import (
    Gate,
    RecordingTransport,
    ReplayTransport,
    Transport,
    ZmqTransport,
    channel_endpoint,
    message_path,
)

__version__ = "0.1.0"

__all__ = [
    "HEADER_SIZE",
    "MAX_TIMEOUT",
    "MIN_TIMEOUT",
    "SCHEMA_VERSION",
    "TOKEN_VARIABLE",
    "Channel",
    "serve_cfd",
    "ChecksumError",
    "CouplingError",
    "FieldMismatchError",
    "FieldSpec",
    "Gate",
    "HandshakeError",
    "Header",
    "Message",
    "MessageType",
    "PeerAbortError",
    "PeerTimeoutError",
    "ProtocolError",
    "RecordingTransport",
    "ReplayError",
    "ReplayTransport",
    "Schema",
    "SchemaVersionError",
    "Transport",
    "ZmqTransport",
    "channel_endpoint",
    "check_timeout",
    "check_token",
    "crc32",
    "decode",
    "default_schema",
    "encode",
    "exposure",
    "message_path",
    "peek_header",
    "same_token",
    "tag_changes",
    "token_from_environment",
]
