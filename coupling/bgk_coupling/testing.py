"""Deterministic stand-ins for LIGGGHTS parcels and OpenFOAM fields, and a stranger.

The fake physics is identical to ``coupling/cpp/peer/fake_physics.hpp``, so a
Python side and a C++ side can check each other's data without either real
code.  `Stranger` is a connection that is not the run's DEM: it sends a HELLO
with another run's token, none, or any bytes, and stays connected, so that a
test can see the CFD side refuse it without giving it the channel.  Not part
of the coupling itself; used by the test peers and the tests.

Examples
--------
>>> req = dem_parcels(0, channel=0)
>>> req["tag"].tolist()
[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
>>> count_mismatches(req, cfd_reply(req, reverse=False))
0
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import numpy.typing as npt

from ._channel import format_entries
from ._codec import SCHEMA_VERSION, Message, MessageType, decode, default_schema, encode
from ._transport import ZmqTransport

__all__ = ["tags_at", "dem_parcels", "cfd_reply", "count_mismatches", "hello", "Stranger"]

Arrays = dict[str, npt.NDArray[np.generic]]


def tags_at(k: int, channel: int) -> npt.NDArray[np.int64]:
    """Tags alive at exchange ``k``: local tags ``1+2k .. 10+3k`` plus ``10**6 * channel``."""
    return np.arange(1 + 2 * k, 11 + 3 * k, dtype=np.int64) + 1_000_000 * channel


def _frac(a: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return a - np.floor(a)


def dem_parcels(k: int, *, channel: int) -> Arrays:
    """DEM->CFD arrays of exchange ``k`` (see :func:`tags_at` for insertion/deletion)."""
    tags = tags_at(k, channel)
    local = tags % 1_000_000
    t = local.astype(np.float64)
    n = t.size
    pos = np.column_stack([_frac(0.137 * t + 0.01 * k), _frac(0.271 * t), _frac(0.419 * t + 0.5)])
    vel = np.column_stack([0.01 * t, np.full(n, -0.02 * k), np.full(n, 0.3)])
    return {
        "tag": tags,
        "position": pos,
        "velocity": vel,
        "radius": 1e-3 * (1 + local % 3).astype(np.float64),
        "n_p": (1 + local % 5).astype(np.float64),
        "density": np.full(n, 2500.0),
    }


def cfd_reply(request: Mapping[str, npt.NDArray[np.generic]], *, reverse: bool = True) -> Arrays:
    """CFD->DEM arrays answering ``request``; rows reversed unless ``reverse=False``."""
    x = np.asarray(request["position"], dtype=np.float64)
    v = np.asarray(request["velocity"], dtype=np.float64)
    ksl = np.asarray(request["radius"]) * np.asarray(request["density"]) + np.asarray(request["n_p"])
    ug = np.column_stack([x[:, 1], -x[:, 0], 0.5 * x[:, 2]]) if x.size else np.zeros((0, 3))
    out: Arrays = {
        "tag": np.asarray(request["tag"], dtype=np.int64),
        "ksl": ksl.astype(np.float64),
        "gas_velocity": ug,
        "explicit_force": ksl[:, None] * (ug - v),
        "cell_id": (np.floor(x[:, 0] * 10) + 10 * np.floor(x[:, 1] * 10) + 100 * np.floor(x[:, 2] * 10)).astype(np.int64)
        if x.size else np.zeros(0, dtype=np.int64),
        "cell_volume": np.full(x.shape[0], 1e-3),
    }
    if reverse:
        out = {k: a[::-1].copy() for k, a in out.items()}
    return out


def count_mismatches(request: Mapping[str, npt.NDArray[np.generic]], reply: Mapping[str, npt.NDArray[np.generic]]) -> int:
    """Number of values in ``reply`` (rows in request order) that differ from :func:`cfd_reply`."""
    ref = cfd_reply(request, reverse=False)
    bad = 0
    for k, a in ref.items():
        b = np.asarray(reply[k])
        if b.shape != a.shape:
            return max(1, a.size)
        if a.dtype.kind == "i":
            bad += int(np.count_nonzero(a != b))
        else:
            bad += int(np.count_nonzero(np.abs(a - b) > 1e-12 * np.maximum(1.0, np.abs(a))))
    return bad


def hello(*, token: str | None, channel: int = 0, dem_ranks: int = 1, coupling_interval: int = 10,
          software: str = "bgk_coupling.testing.Stranger") -> bytes:
    """An encoded DEM HELLO with the default fields, carrying ``token`` (None: no token entry)."""
    entries = {"schema_version": str(SCHEMA_VERSION), "role": "dem", "channel": str(channel),
               "dem_ranks": str(dem_ranks), "coupling_interval": str(coupling_interval), "timeout": "10",
               **default_schema().texts(), "software": software}
    if token is not None:
        entries["token"] = token
    return encode(Message(MessageType.HELLO, step=0, time=0.0, sender_rank=channel, channel=channel,
                          text=format_entries(entries)))


class Stranger:
    """A connection to a CFD channel that is not the run's DEM; it stays open until `close`.

    Parameters
    ----------
    endpoint
        The channel's endpoint (the CFD side need not be up yet: ZeroMQ connects when it binds).
    message
        What it sends first: `hello` with another run's token or none, a recorded HELLO, any bytes.

    Examples
    --------
    ::

        s = Stranger("tcp://127.0.0.1:5600", hello(token=None))
        assert "carries no token" in s.answer(timeout=30)
    """

    def __init__(self, endpoint: str, message: bytes) -> None:
        self.transport = ZmqTransport(endpoint, bind=False)
        self.send(message)

    def send(self, data: bytes) -> None:
        """Send one more message on the same connection."""
        self.transport.send(data, timeout=5.0)

    def answer(self, *, timeout: float) -> str | None:
        """The text of the ABORT the CFD side answered with (None: no answer within ``timeout`` s).

        Raises
        ------
        AssertionError
            The answer is not an ABORT (the stranger was admitted).
        """
        data = self.transport.recv(timeout=timeout)
        if data is None:
            return None
        msg = decode(data)
        assert msg.msg_type == MessageType.ABORT, f"a stranger got {msg.msg_type.name}: it was admitted"
        return msg.text

    def close(self) -> None:
        self.transport.close()
