#!/usr/bin/env python3
"""A fake DEM rank for bgkParcelFoam's zmqParcelSource (one channel).

Sends the parcels of a ``constant/parcels`` file (``id x y z vx vy vz radius
Np density``) over the bgk coupling protocol, as DEM rank ``--channel`` of
``--dem-ranks``: that rank owns the rows with ``row % dem_ranks == channel``
(spatially mixed, so a 2-rank CFD has to route parcels between its ranks).
Every answer is stored, in request order, in ``--out`` (``.npz``: per
exchange ``k`` the arrays ``k<k>_<field>`` and ``k<k>_step``).

Modes
-----
static
    the same parcels at every exchange (a fixed bed);
churn
    at exchange k the rows ``k*drop .. `` are deleted and ``insert`` new
    parcels with fresh tags (copies of other rows moved by half a cell) are
    inserted; every parcel also moves by ``k*1e-5`` m in z.  A second copy
    of the parcels, ``--outside`` of them, lies outside the mesh.

Fault injection: ``--die-after K`` kills this process (SIGKILL) right after
the request of exchange K was sent, so the CFD waits for a peer that is gone.

Needs ``bgk_coupling`` (coupling/) and numpy.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys

import numpy as np

import bgk_coupling as bc


def _parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--endpoint", required=True, help="base endpoint (port + channel, or {channel})")
    ap.add_argument("--channel", type=int, default=0)
    ap.add_argument("--dem-ranks", type=int, default=1)
    ap.add_argument("--interval", type=int, required=True, help="DEM steps per exchange")
    ap.add_argument("--dt", type=float, required=True, help="DEM time step [s]")
    ap.add_argument("--exchanges", type=int, required=True)
    ap.add_argument("--parcels", required=True, help="parcel file (constant/parcels format)")
    ap.add_argument("--mode", choices=("static", "churn"), default="static")
    ap.add_argument("--drop", type=int, default=50, help="churn: parcels deleted per exchange")
    ap.add_argument("--insert", type=int, default=30, help="churn: parcels inserted per exchange")
    ap.add_argument("--outside", type=int, default=0, help="churn: parcels placed outside the mesh")
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--die-after", type=int, default=-1)
    ap.add_argument("--record", default="", help="record this side's messages into DIR")
    ap.add_argument("--out", default="", help="answers (.npz)")
    return ap.parse_args()


def _snapshot(base: np.ndarray, k: int, a: argparse.Namespace) -> dict[str, np.ndarray]:
    rows = base
    if a.mode == "churn":
        n = base.shape[0]
        keep = np.ones(n, bool)
        keep[(np.arange(k * a.drop, (k + 1) * a.drop)) % n] = False
        new = base[(np.arange(a.insert) * 7 + 3 * k) % n].copy()
        new[:, 0] = 10_000_000 + 1000 * k + np.arange(a.insert)     # fresh tags
        new[:, 3] += 0.001                                            # half a cell in z
        out = base[: a.outside].copy()
        out[:, 0] += 20_000_000
        out[:, 1] += 1.0                                              # x far outside
        rows = np.concatenate([base[keep], new, out])
        rows[:, 3] += k * 1e-5
    return {
        "tag": rows[:, 0].astype(np.int64),
        "position": np.ascontiguousarray(rows[:, 1:4]),
        "velocity": np.ascontiguousarray(rows[:, 4:7]),
        "radius": rows[:, 7].copy(),
        "n_p": rows[:, 8].copy(),
        "density": rows[:, 9].copy(),
    }


def main() -> int:
    a = _parse()
    allrows = np.loadtxt(a.parcels, comments="#", ndmin=2)
    base = allrows[np.arange(allrows.shape[0]) % a.dem_ranks == a.channel]
    t: bc.Transport = bc.ZmqTransport(bc.channel_endpoint(a.endpoint, a.channel), bind=False)
    if a.record:
        t = bc.RecordingTransport(t, a.record, channel=a.channel, role="dem")
    answers: dict[str, np.ndarray] = {}
    with bc.Channel(t, role="dem", channel=a.channel, dem_ranks=a.dem_ranks,
                    coupling_interval=a.interval, timeout=a.timeout,
                    software="fakeDem.py") as ch:
        ch.handshake()
        print(f"fakeDem {a.channel}: connected to {ch.peer_entries.get('software')}", flush=True)
        for k in range(a.exchanges):
            step = k * a.interval   # as fix cfd/coupling: the first exchange at the run's first step
            snap = _snapshot(base, k, a)
            ch.send_parcels(step, step * a.dt, snap)
            if k == a.die_after:
                print(f"fakeDem {a.channel}: --die-after {k}: SIGKILL", flush=True)
                os.kill(os.getpid(), signal.SIGKILL)
            rep = ch.recv_parcels()
            if rep is None:
                print(f"fakeDem {a.channel}: CFD ended at exchange {k}", flush=True)
                break
            answers[f"k{k}_step"] = np.array(rep.step)
            for name, arr in rep.arrays.items():
                answers[f"k{k}_{name}"] = np.asarray(arr)
            for name in ("position", "velocity", "n_p", "radius"):
                answers[f"k{k}_sent_{name}"] = snap[name]
    if a.out:
        np.savez(a.out, **answers)
    print(f"fakeDem {a.channel}: done, {len([x for x in answers if x.endswith('_step')])} exchanges",
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
