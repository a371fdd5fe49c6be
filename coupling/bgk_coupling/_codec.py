"""Byte layout of coupler messages: header, CRC-32, column payload.

The layout is specified in ``coupling/PROTOCOL.md``; the C++ twin is
``coupling/cpp/include/bgkcoupling/codec.hpp``.  Everything is little-endian.
"""

from __future__ import annotations

import enum
import struct
import zlib
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import numpy.typing as npt

from ._errors import ChecksumError, FieldMismatchError, ProtocolError, SchemaVersionError

__all__ = [
    "SCHEMA_VERSION",
    "MAGIC",
    "HEADER_SIZE",
    "MessageType",
    "FieldSpec",
    "Schema",
    "Header",
    "Message",
    "crc32",
    "default_schema",
    "encode",
    "decode",
    "peek_header",
]

SCHEMA_VERSION: int = 2
"""Schema version spoken by this implementation."""

MAGIC: bytes = b"BGKC"
"""First four bytes of every message."""

# magic, version, type, step, time, sender_rank, channel, parcel_count,
# payload_bytes, seq, reserved, crc32  -> 64 bytes
_HEADER = struct.Struct("<4sHHqdiiqQQII")
HEADER_SIZE: int = _HEADER.size
_CRC_OFFSET = HEADER_SIZE - 4
assert HEADER_SIZE == 64

_DTYPES: dict[str, np.dtype[np.generic]] = {"f64": np.dtype("<f8"), "i64": np.dtype("<i8")}


class MessageType(enum.IntEnum):
    """Value of the header's ``msg_type`` field."""

    HELLO = 1
    WELCOME = 2
    DEM_TO_CFD = 3
    CFD_TO_DEM = 4
    ABORT = 5
    BYE = 6


def crc32(data: bytes | bytearray | memoryview, value: int = 0) -> int:
    """CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as zlib).

    Parameters
    ----------
    data
        Bytes to checksum.
    value
        Running checksum of preceding bytes (0 to start).

    Examples
    --------
    >>> hex(crc32(b"123456789"))
    '0xcbf43926'
    """
    return zlib.crc32(data, value) & 0xFFFFFFFF


@dataclass(frozen=True)
class FieldSpec:
    """One exchanged per-parcel quantity.

    Parameters
    ----------
    name
        Identifier, ``[a-z0-9_]+``.
    dtype
        ``"f64"`` or ``"i64"``.
    components
        Values per parcel (1 for scalars, 3 for vectors).
    """

    name: str
    dtype: str
    components: int = 1

    def __post_init__(self) -> None:
        if not self.name or not all(c.islower() or c.isdigit() or c == "_" for c in self.name):
            raise ValueError(f"field name {self.name!r}: expected [a-z0-9_]+")
        if self.dtype not in _DTYPES:
            raise ValueError(f"field {self.name!r}: dtype {self.dtype!r}, expected 'f64' or 'i64'")
        if not 1 <= self.components <= 64:
            raise ValueError(f"field {self.name!r}: components {self.components}, expected 1..64")

    @property
    def numpy_dtype(self) -> np.dtype[np.generic]:
        """The little-endian numpy dtype."""
        return _DTYPES[self.dtype]

    def text(self) -> str:
        """``name:dtype:components`` as written in the handshake."""
        return f"{self.name}:{self.dtype}:{self.components}"

    @classmethod
    def parse(cls, text: str) -> FieldSpec:
        """Inverse of :meth:`text`."""
        parts = text.strip().split(":")
        if len(parts) != 3 or not parts[2].isdigit():
            raise ProtocolError(f"field spec {text!r}: expected name:dtype:components")
        return cls(parts[0], parts[1], int(parts[2]))


def _fields_text(fields: tuple[FieldSpec, ...]) -> str:
    return ",".join(f.text() for f in fields)


def _parse_fields(text: str) -> tuple[FieldSpec, ...]:
    return tuple(FieldSpec.parse(t) for t in text.split(",") if t.strip())


@dataclass(frozen=True)
class Schema:
    """Field lists of both directions, agreed at the handshake.

    The first field of each direction must be ``tag:i64:1``.
    """

    dem_to_cfd: tuple[FieldSpec, ...]
    cfd_to_dem: tuple[FieldSpec, ...]

    def __post_init__(self) -> None:
        for label, fields in (("dem_to_cfd", self.dem_to_cfd), ("cfd_to_dem", self.cfd_to_dem)):
            if not fields or fields[0] != FieldSpec("tag", "i64", 1):
                raise ValueError(f"schema {label}: first field must be tag:i64:1")
            names = [f.name for f in fields]
            if len(set(names)) != len(names):
                raise ValueError(f"schema {label}: duplicate field names in {names}")

    def fields(self, msg_type: MessageType) -> tuple[FieldSpec, ...]:
        """Field list of a parcel message type."""
        if msg_type == MessageType.DEM_TO_CFD:
            return self.dem_to_cfd
        if msg_type == MessageType.CFD_TO_DEM:
            return self.cfd_to_dem
        raise ValueError(f"{msg_type!r} carries no parcel fields")

    def texts(self) -> dict[str, str]:
        """Handshake entries ``fields.dem_to_cfd`` and ``fields.cfd_to_dem``."""
        return {
            "fields.dem_to_cfd": _fields_text(self.dem_to_cfd),
            "fields.cfd_to_dem": _fields_text(self.cfd_to_dem),
        }

    @classmethod
    def from_texts(cls, entries: Mapping[str, str]) -> Schema:
        """Inverse of :meth:`texts`."""
        try:
            return cls(
                _parse_fields(entries["fields.dem_to_cfd"]),
                _parse_fields(entries["fields.cfd_to_dem"]),
            )
        except KeyError as exc:
            raise ProtocolError(f"handshake lacks entry {exc.args[0]!r}") from None
        except ValueError as exc:
            raise FieldMismatchError(f"peer schema invalid: {exc}") from None

    def check_same(self, peer: Schema) -> None:
        """Raise :class:`FieldMismatchError` naming the first difference to ``peer``."""
        for label, mine, theirs in (
            ("dem_to_cfd", self.dem_to_cfd, peer.dem_to_cfd),
            ("cfd_to_dem", self.cfd_to_dem, peer.cfd_to_dem),
        ):
            for i in range(max(len(mine), len(theirs))):
                a = mine[i].text() if i < len(mine) else "(none)"
                b = theirs[i].text() if i < len(theirs) else "(none)"
                if a != b:
                    raise FieldMismatchError(
                        f"field mismatch in {label} at index {i}: this side has {a}, peer has {b} "
                        f"(this side: {_fields_text(mine)}; peer: {_fields_text(theirs)})"
                    )


def default_schema() -> Schema:
    """The schema of the BGK CFD-DEM coupling (see PROTOCOL.md, section Fields)."""
    f, i = "f64", "i64"
    return Schema(
        dem_to_cfd=(
            FieldSpec("tag", i), FieldSpec("position", f, 3), FieldSpec("velocity", f, 3),
            FieldSpec("radius", f), FieldSpec("n_p", f), FieldSpec("density", f),
        ),
        cfd_to_dem=(
            FieldSpec("tag", i), FieldSpec("ksl", f), FieldSpec("gas_velocity", f, 3),
            FieldSpec("explicit_force", f, 3), FieldSpec("cell_id", i), FieldSpec("cell_volume", f),
        ),
    )


@dataclass(frozen=True)
class Header:
    """The fixed 64-byte message header (without magic and CRC)."""

    version: int
    msg_type: MessageType
    step: int
    time: float
    sender_rank: int
    channel: int
    parcel_count: int
    payload_bytes: int
    seq: int
    crc: int


@dataclass
class Message:
    """A decoded message.

    ``arrays`` maps field names to arrays of shape ``(n,)`` (one component)
    or ``(n, components)``; ``text`` holds the payload of HELLO, WELCOME and
    ABORT messages.
    """

    msg_type: MessageType
    step: int
    time: float
    sender_rank: int
    channel: int
    seq: int = 0
    arrays: dict[str, npt.NDArray[np.generic]] = field(default_factory=dict)
    text: str = ""

    @property
    def parcel_count(self) -> int:
        """Number of parcels (length of the tag array; 0 for non-parcel messages)."""
        tag = self.arrays.get("tag")
        return 0 if tag is None else int(tag.shape[0])


def _column(spec: FieldSpec, values: npt.ArrayLike, n: int) -> bytes:
    arr = np.asarray(values)
    if spec.dtype == "i64" and arr.dtype.kind == "f":
        raise FieldMismatchError(f"field {spec.name!r}: float data for an i64 field")
    arr = np.ascontiguousarray(arr, dtype=spec.numpy_dtype)
    expected = (n,) if spec.components == 1 else (n, spec.components)
    if arr.shape != expected and not (spec.components == 1 and arr.shape == (n, 1)):
        raise FieldMismatchError(f"field {spec.name!r}: shape {arr.shape}, expected {expected}")
    return arr.tobytes()


def encode(message: Message, schema: Schema | None = None) -> bytes:
    """Encode ``message`` to bytes with header and CRC-32.

    Parameters
    ----------
    message
        The message; for parcel types every field of the schema must be present
        in ``message.arrays``.
    schema
        Required for DEM_TO_CFD and CFD_TO_DEM.

    Examples
    --------
    >>> m = Message(MessageType.BYE, step=10, time=0.5, sender_rank=0, channel=0)
    >>> len(encode(m))
    64
    """
    mt = MessageType(message.msg_type)
    n = 0
    if mt in (MessageType.DEM_TO_CFD, MessageType.CFD_TO_DEM):
        if schema is None:
            raise ValueError("encode: a schema is needed for parcel messages")
        fields = schema.fields(mt)
        missing = [f.name for f in fields if f.name not in message.arrays]
        extra = sorted(set(message.arrays) - {f.name for f in fields})
        if missing or extra:
            raise FieldMismatchError(f"encode {mt.name}: missing fields {missing}, unknown fields {extra}")
        n = int(np.asarray(message.arrays["tag"]).shape[0])
        payload = b"".join(_column(f, message.arrays[f.name], n) for f in fields)
    elif mt == MessageType.BYE:
        payload = b""
    else:
        payload = message.text.encode("utf-8")
    head = _HEADER.pack(
        MAGIC, SCHEMA_VERSION, int(mt), int(message.step), float(message.time),
        int(message.sender_rank), int(message.channel), n, len(payload), int(message.seq), 0, 0,
    )
    crc = crc32(payload, crc32(head[:_CRC_OFFSET]))
    return head[:_CRC_OFFSET] + struct.pack("<I", crc) + payload


def peek_header(data: bytes | bytearray | memoryview) -> Header:
    """Read and check magic, version and CRC-32; the payload is not interpreted.

    Raises
    ------
    ProtocolError
        Truncated message, bad magic, bad length or unknown type.
    SchemaVersionError
        The message was written with another schema version.
    ChecksumError
        The CRC-32 does not match.
    """
    buf = memoryview(data)
    if len(buf) < 8:
        raise ProtocolError(f"truncated message: {len(buf)} bytes, header needs {HEADER_SIZE}")
    if bytes(buf[:4]) != MAGIC:
        raise ProtocolError(f"bad magic {bytes(buf[:4])!r}, expected {MAGIC!r}")
    (version,) = struct.unpack_from("<H", buf, 4)
    if version != SCHEMA_VERSION:
        raise SchemaVersionError(
            f"schema version mismatch: message has version {version}, this side speaks {SCHEMA_VERSION}"
        )
    if len(buf) < HEADER_SIZE:
        raise ProtocolError(f"truncated message: {len(buf)} bytes, header needs {HEADER_SIZE}")
    (_, _, mt, step, time, rank, channel, n, nbytes, seq, _, crc) = _HEADER.unpack_from(buf)
    try:
        mtype = MessageType(mt)
    except ValueError:
        raise ProtocolError(f"unknown message type {mt} at step {step}") from None
    if nbytes != len(buf) - HEADER_SIZE:
        raise ProtocolError(
            f"length mismatch in {mtype.name} message at step {step}: header says {nbytes} payload "
            f"bytes, received {len(buf) - HEADER_SIZE}"
        )
    computed = crc32(buf[HEADER_SIZE:], crc32(buf[:_CRC_OFFSET]))
    if computed != crc:
        raise ChecksumError(
            f"checksum mismatch in {mtype.name} message at step {step} (channel {channel}): "
            f"header CRC-32 0x{crc:08x}, computed 0x{computed:08x}"
        )
    return Header(version, mtype, step, time, rank, channel, n, nbytes, seq, crc)


def decode(data: bytes | bytearray | memoryview, schema: Schema | None = None) -> Message:
    """Decode and validate bytes produced by :func:`encode` (Python or C++).

    Parcel arrays are copies, so ``data`` may be reused afterwards.
    """
    h = peek_header(data)
    buf = memoryview(data)[HEADER_SIZE:]
    msg = Message(h.msg_type, h.step, h.time, h.sender_rank, h.channel, h.seq)
    if h.msg_type in (MessageType.DEM_TO_CFD, MessageType.CFD_TO_DEM):
        if schema is None:
            raise ValueError("decode: a schema is needed for parcel messages")
        fields = schema.fields(h.msg_type)
        n = h.parcel_count
        expected = n * 8 * sum(f.components for f in fields)
        if n < 0 or expected != h.payload_bytes:
            raise FieldMismatchError(
                f"{h.msg_type.name} message at step {h.step}: {h.payload_bytes} payload bytes do not "
                f"fit {n} parcels of fields {_fields_text(fields)} ({expected} bytes)"
            )
        off = 0
        for f in fields:
            count = n * f.components
            arr = np.frombuffer(buf, dtype=f.numpy_dtype, count=count, offset=off).copy()
            off += count * 8
            msg.arrays[f.name] = arr if f.components == 1 else arr.reshape(n, f.components)
    elif h.msg_type != MessageType.BYE:
        try:
            msg.text = bytes(buf).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProtocolError(f"{h.msg_type.name} payload is not UTF-8: {exc}") from None
    return msg
