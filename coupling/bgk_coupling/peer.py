"""Python stand-in for either side of the coupling: ``python -m bgk_coupling.peer``.

The Python twin of ``bgk-coupling-peer`` (C++), with the same options for the
common cases; the CFD role can serve several channels in one process, as a
CFD rank that owns several DEM ranks does.  Prints a JSON summary on success;
exits 1 with ``error: ...`` on stderr on any coupling error.

The run's token comes from the environment variable ``BGK_COUPLING_TOKEN``
(PROTOCOL.md section 5); without it, a tcp endpoint is warned about.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Mapping, Sequence

import numpy.typing as npt

from ._access import TOKEN_VARIABLE, check_timeout, exposure, token_from_environment
from ._channel import Channel, serve_cfd, tag_changes
from ._codec import Message
from ._errors import CouplingError
from ._transport import RecordingTransport, ReplayTransport, Transport, ZmqTransport, channel_endpoint
from .testing import cfd_reply, count_mismatches, dem_parcels

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bgk_coupling.peer", description=__doc__)
    p.add_argument("--role", choices=["dem", "cfd"], required=True)
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5600")
    p.add_argument("--channel", type=int, action="append", help="channel(s) served; CFD may repeat it")
    p.add_argument("--dem-ranks", type=int, default=1)
    p.add_argument("--cfd-ranks", type=int, default=1)
    p.add_argument("--cfd-rank", type=int, default=0)
    p.add_argument("--interval", type=int, default=10)
    p.add_argument("--exchanges", type=int, default=5)
    p.add_argument("--dt", type=float, default=1e-5)
    p.add_argument("--timeout", type=float, default=10.0)
    p.add_argument("--handshake-timeout", type=float, default=None)
    p.add_argument("--bind-all-interfaces", action="store_true",
                   help="allow an endpoint that other machines can reach (a wildcard or a network address)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--record", default=None)
    g.add_argument("--replay", default=None)
    p.add_argument("--verify", choices=["none", "header", "exact"], default="header")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the peer; returns the exit code."""
    a = _parser().parse_args(argv)
    channels = a.channel or [0]
    if a.role == "dem" and len(channels) != 1:
        print("error: the DEM role serves exactly one channel", file=sys.stderr)
        return 2
    try:
        check_timeout(a.timeout, "--timeout")
        if a.handshake_timeout is not None:
            check_timeout(a.handshake_timeout, "--handshake-timeout")
        token = token_from_environment()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not a.replay:
        problem = exposure(a.endpoint)
        if problem is not None and not a.bind_all_interfaces:
            print(f"error: --endpoint {a.endpoint}: {problem}: expected a loopback host (127.0.0.1, ::1, localhost) "
                  "or an ipc:// address, or --bind-all-interfaces", file=sys.stderr)
            return 2
        if problem is not None:
            print(f"warning: --endpoint {a.endpoint}: {problem} (--bind-all-interfaces): other machines can reach "
                  "the channel", file=sys.stderr)
        if token is None and a.endpoint.startswith("tcp://"):
            print(f"warning: no {TOKEN_VARIABLE}: the CFD side admits whichever process connects to {a.endpoint} "
                  "first", file=sys.stderr)
    chans: list[Channel] = []
    summary = {"role": a.role, "channels": channels, "exchanges": 0, "parcels": 0, "inserted": 0, "deleted": 0,
               "mismatches": 0}
    try:
        for c in channels:
            t: Transport
            if a.replay:
                t = ReplayTransport(a.replay, channel=c, role=a.role, verify=a.verify)
            else:
                t = ZmqTransport(channel_endpoint(a.endpoint, c), bind=a.role == "cfd",
                                 bind_all_interfaces=a.bind_all_interfaces)
                if a.record:
                    t = RecordingTransport(t, a.record, channel=c, role=a.role)
            chans.append(Channel(t, role=a.role, channel=c, dem_ranks=a.dem_ranks, cfd_ranks=a.cfd_ranks,
                                 cfd_rank=a.cfd_rank, coupling_interval=a.interval, timeout=a.timeout,
                                 handshake_timeout=a.handshake_timeout, software="bgk_coupling.peer (Python)",
                                 token=token, on_refusal=lambda line: print(f"warning: {line}", file=sys.stderr,
                                                                            flush=True)))
        for ch in chans:
            ch.handshake()
        if a.role == "dem":
            ch = chans[0]
            prev = dem_parcels(0, channel=channels[0])["tag"][:0]
            for k in range(a.exchanges):
                req = dem_parcels(k, channel=channels[0])
                ins, dele = tag_changes(prev, req["tag"])
                summary["inserted"] += ins.size
                summary["deleted"] += dele.size
                prev = req["tag"]
                step = (k + 1) * a.interval
                ch.send_parcels(step, step * a.dt, req)
                rep = ch.recv_parcels()
                if rep is None:
                    print(f"CFD side ended the run at step {step}", file=sys.stderr)
                    break
                summary["mismatches"] += count_mismatches(req, rep.arrays)
                summary["exchanges"] += 1
                summary["parcels"] += req["tag"].size
        else:
            def answer(msg: Message) -> Mapping[str, npt.ArrayLike]:
                summary["parcels"] += msg.parcel_count
                return cfd_reply(msg.arrays)

            summary["exchanges"] += serve_cfd(chans, answer)
        for ch in chans:
            ch.close()
    except CouplingError as exc:
        for ch in chans:
            ch.abort(str(exc))
            ch.transport.close()
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(summary))
    if summary["mismatches"]:
        print(f"error: {summary['mismatches']} values in the CFD answers differ from the fake physics", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
