"""A CFD stand-in whose cells are a regular grid over a box: it answers every
parcel with its grid cell id and cell volume, and with zero drag (ksl = 0,
no explicit force). Used to check `fix bgk/collision cells coupled` against
`grid` on the same cells.

    python grid_cfd_peer.py --endpoint ipc:///tmp/x/ch{channel} --interval 1 \
        --box 0.01 --grid 3 3 2 [--dem-ranks 2]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import bgk_coupling as bc


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--endpoint", required=True)
    p.add_argument("--interval", type=int, required=True)
    p.add_argument("--box", type=float, required=True, help="side of the periodic cube box [m]")
    p.add_argument("--grid", type=int, nargs=3, required=True)
    p.add_argument("--dem-ranks", type=int, default=1)
    p.add_argument("--timeout", type=float, default=20.0)
    a = p.parse_args(argv)
    n = np.array(a.grid)
    volume = a.box**3 / n.prod()
    chans = []
    for c in range(a.dem_ranks):
        t = bc.ZmqTransport(bc.channel_endpoint(a.endpoint, c), bind=True)
        chans.append(bc.Channel(t, role="cfd", channel=c, dem_ranks=a.dem_ranks, cfd_ranks=1, cfd_rank=0,
                                coupling_interval=a.interval, timeout=a.timeout, software="grid_cfd_peer"))
    for ch in chans:
        ch.handshake()
    def answer(request: bc.Message) -> dict[str, np.ndarray]:
        r = request.arrays
        k = r["tag"].size
        # the same cell rule as fix bgk/collision's grid: floor, wrapped into the periodic box
        ijk = np.floor(r["position"] / a.box * n).astype(np.int64) % n
        cell = ijk[:, 0] + n[0] * (ijk[:, 1] + n[1] * ijk[:, 2])
        return {"tag": r["tag"], "ksl": np.zeros(k), "gas_velocity": np.zeros((k, 3)),
                "explicit_force": np.zeros((k, 3)), "cell_id": cell.astype(np.int64),
                "cell_volume": np.full(k, volume)}

    bc.serve_cfd(chans, answer)
    for ch in chans:
        ch.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
