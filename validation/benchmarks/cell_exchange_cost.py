"""Cost of the coupled cells' exchange on this machine, and a scaling model for 64-1024 ranks built from it.

    python validation/benchmarks/cell_exchange_cost.py [--memory-parcels 100000 400000]
        [--write-results | --out PREFIX]

Measured (``measured`` in the JSON), with ``bgk-cell-exchange-bench`` (liggghts-fix/bench, built beside
``liggghts-bgk``) under ``mpirun -np 2``: the one-way time of a message of N cells' sums between two
ranks (13 doubles a cell, N = 1 ... 65536), fitted as alpha + beta * bytes; the per-cell cost of
packing a cell's sums into a message and adding them back (slots in random order, 1e3 to 1e6
cells: the model takes the 1e4 figure, which the measured complete() of 1e5 shared cells agrees with); and ``SharedCellExchange`` on
``CoupledCellMap`` cells in three set-ups: all cells shared by both ranks (plan and the two complete
calls of a pass), cells of one rank only (plan per active cell), and every cell changing its rank set
every pass (the rendezvous per changed cell). Each time is the least of repeated blocks or passes, so
that other load on the machine adds as little as possible. Also the memory per parcel LIGGGHTS
reports (``Memory usage per processor``) with fix bgk/collision, from two lattice scenes of
``fix_cost.py``.

Model (``model`` in the JSON): per collision pass, on P ranks with N parcels and N / ppc cells each,
cubic sub-domains (one layer of shared cells on each face: s = 6 (N / ppc)^(2/3), at most 26 peers),
a share q of the shared cells changing their rank set per pass, and the fix's cost per parcel-step
of the committed fix_cost.json. Writes cell_exchange_cost.json into output/ next to this script
(ignored by git), the committed one next to it with --write-results, or at the --out prefix.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from bgkcfd import find_launcher, provenance, run_liggghts
from bgkcfd._liggghts import mpi_environment
from bgkcfd.benchmarks._outputs import COMMITTED, add_output_options, given_arguments, results_of
from bgkcfd.benchmarks.fix_cost import parcel_lattice

RANKS = [64, 128, 256, 512, 1024]
PARCELS_PER_RANK = [1e5, 1e6]
PPC = 20.0                 # parcels per cell (fix_cost.py's scene)
CHANGING = 0.05            # model: share of a rank's shared cells whose rank set changes per pass
VALUES = (13, 2)           # doubles per cell of the two complete() calls (one species, isothermal, coupled)
MEMORY_PER_CORE = 4e9      # model: bytes of memory per core of the cluster
CORES = 1000
SHARE = 0.25               # model: the exchange's cost against the fix's that is taken as acceptable


def bench() -> list[dict]:
    exe = find_launcher().resolve().parent / "bgk-cell-exchange-bench"
    if not exe.is_file():
        raise SystemExit(f"{exe}: not built (run ./setup.sh)")
    out = subprocess.run(["mpirun", "-np", "2", str(exe), str(VALUES[0])], env=mpi_environment(),
                         capture_output=True, text=True, timeout=1800, check=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def memory_per_parcel(sizes: list[int]) -> dict:
    """Slope of LIGGGHTS' memory per processor over parcels, with the fix on a grid of PPC parcels a cell."""
    points = []
    for n in sizes:
        grid = round((n / PPC) ** (1 / 3))
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "in.mem"
            path.write_text(parcel_lattice(n, steps=10) + "fix mf all property/atom filmMass scalar yes no no 1e-9\n"
                            f"fix bgk all bgk/collision grid {grid} {grid} {grid} solid_density 2500 species 1 "
                            "water 1000\nrun 10\n")
            out = run_liggghts(path, timeout=600).output
        mbytes = float(re.findall(r"Memory usage per processor = ([0-9.eE+-]+) Mbytes", out)[-1])
        natoms = int(re.findall(r"with (\d+) atoms", out)[-1])
        points.append({"parcels": natoms, "mbytes": mbytes})
    (a, b) = points[0], points[-1]
    return {"points": points, "bytes_per_parcel": (b["mbytes"] - a["mbytes"]) * 1048576 / (b["parcels"] - a["parcels"])}


def fit(rows: list[dict]) -> dict:
    """Per-message and per-cell costs from the bench's rows; per-cell costs as (cells, seconds) points, the
    model reading them at its number of cells (they grow once a rank's cells leave the caches)."""
    msg = sorted((r for r in rows if r["kind"] == "message"), key=lambda r: r["bytes"])
    mid = [r for r in msg if 64 <= r["cells"] <= 16384]  # the messages of the model: tens to thousands of cells
    xs, ys = [r["bytes"] for r in mid], [r["seconds"] for r in mid]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    beta = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)

    def per_cell(kind: str, key: str, minus: str | None = None) -> list[list[float]]:
        out = []
        for r in rows:
            if r["kind"] != kind:
                continue
            t = r[key]
            if minus:  # the same set-up with cells of one rank only
                t -= next(x["plan_seconds"] for x in rows if x["kind"] == minus and x["cells"] == r["cells"])
            out.append([r["cells"], max(t, 0.0) / r["cells"]])
        return out

    return {
        "alpha_s": msg[0]["seconds"],  # one-way time of the smallest message (one cell)
        "beta_s_per_byte": beta,       # least squares over 64 ... 16384 cells (6.6 kB ... 1.7 MB)
        "beta_s_per_byte_largest": (msg[-1]["seconds"] - msg[-2]["seconds"]) / (msg[-1]["bytes"] - msg[-2]["bytes"]),
        "pack_s_per_cell": [[r["cells"], r["seconds_per_cell"]] for r in rows if r["kind"] == "pack"],
        "plan_s_per_active_cell": per_cell("local", "plan_seconds"),
        "plan_s_per_shared_cell": per_cell("exchange", "plan_seconds", minus="local"),
        "rendezvous_s_per_changed_cell": per_cell("moving", "plan_seconds", minus="local"),
        "complete_s_per_shared_cell": per_cell("exchange", "complete_seconds"),
    }


def at(points: list[list[float]], cells: float) -> float:
    """A per-cell cost at a number of cells: log-log interpolation between the measured sizes, the end
    values beyond them."""
    pts = sorted(points)
    if cells <= pts[0][0]:
        return pts[0][1]
    for (c0, t0), (c1, t1) in zip(pts, pts[1:]):
        if cells <= c1:
            if t0 <= 0 or t1 <= 0:
                return t0 + (t1 - t0) * (cells - c0) / (c1 - c0)
            w = math.log(cells / c0) / math.log(c1 / c0)
            return math.exp(math.log(t0) + w * (math.log(t1) - math.log(t0)))
    return pts[-1][1]


def exchange_terms(m: dict, ranks: int, per_rank: float) -> dict:
    """Seconds per collision pass of each part of the exchange on one rank (the model)."""
    cells = per_rank / PPC
    shared = min(cells, 6.0 * cells ** (2 / 3))
    peers = min(26, ranks - 1)
    changed = CHANGING * shared
    return {
        "plan_active": at(m["plan_s_per_active_cell"], cells) * cells,
        "plan_shared": at(m["plan_s_per_shared_cell"], shared) * shared,
        "rendezvous_cells": at(m["rendezvous_s_per_changed_cell"], cells) * changed,
        # two rounds: messages to the directories of the changed cells (spread over the ranks) and
        # back, and a non-blocking barrier each (dissemination: log2 P steps)
        "rendezvous_messages": 2 * min(ranks - 1, changed) * m["alpha_s"],
        "barriers": 2 * math.ceil(math.log2(ranks)) * m["alpha_s"],
        # two complete() calls, each a message to and from every peer, not overlapped
        "latency": 2 * 2 * peers * m["alpha_s"],
        # the complete() calls' per-cell part (transfer, packing) as measured between two ranks
        "complete_cells": at(m["complete_s_per_shared_cell"], shared) * shared,
    }


def model_row(m: dict, fix_ns: float, ranks: int, per_rank: float) -> dict:
    terms = exchange_terms(m, ranks, per_rank)
    total, t_fix = sum(terms.values()), fix_ns * 1e-9 * per_rank
    cells = per_rank / PPC
    return {"ranks": ranks, "parcels_per_rank": per_rank, "parcels": per_rank * ranks, "cells_per_rank": cells,
            "shared_cells_per_rank": min(cells, 6.0 * cells ** (2 / 3)), "peers": min(26, ranks - 1),
            "fix_s": t_fix, "exchange_s": total, "exchange_share_of_fix": total / t_fix,
            "largest_term": max(terms, key=terms.get), "terms_s": terms}


def model(m: dict, fix_ns: float, bytes_per_parcel: float) -> dict:
    rows = [model_row(m, fix_ns, ranks, n) for n in PARCELS_PER_RANK for ranks in RANKS]
    # the measured complete() between two ranks against alpha, beta and packing (one message each way
    # per call; packing and adding back once per cell and call, 15 values)
    values = sum(VALUES)
    check = []
    for n, t in m["complete_s_per_shared_cell"]:
        model_t = 2 * 2 * m["alpha_s"] + 2 * n * values * 8 * m["beta_s_per_byte"] + \
            n * at(m["pack_s_per_cell"], n) * values / VALUES[0]
        check.append({"cells": n, "measured_s": t * n, "alpha_beta_pack_s": model_t})
    # fewest parcels per rank with the exchange under SHARE of the fix on CORES ranks (bisection)
    lo, hi = 1e2, 1e10
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if model_row(m, fix_ns, CORES, mid)["exchange_share_of_fix"] < SHARE:
            hi = mid
        else:
            lo = mid
    largest = model_row(m, fix_ns, CORES, MEMORY_PER_CORE / bytes_per_parcel)
    return {"assumptions": {"parcels_per_cell": PPC, "changing_share_per_pass": CHANGING, "values_per_cell": values,
                            "fix_ns_per_parcel_step": fix_ns, "memory_per_core_bytes": MEMORY_PER_CORE,
                            "cores": CORES, "subdomains": "cubes of cells, one layer of shared cells per face, "
                                                          "at most 26 peers"},
            "rows": rows, "complete_against_alpha_beta_pack": check,
            "fewest_parcels_per_rank_exchange_under_share": {"share": SHARE, "parcels_per_rank": hi},
            # what remains as N grows: the per-active-cell part of plan(), against the fix's per-cell work
            "share_for_large_scenes": m["plan_s_per_active_cell"][-1][1] / (PPC * fix_ns * 1e-9),
            "largest_scene": largest}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--memory-parcels", type=int, nargs=2, default=[100000, 400000], metavar="N",
                   help="parcels of the two scenes whose memory per parcel is measured")
    add_output_options(p, "cell_exchange_cost", out="prefix of the JSON file")
    a = p.parse_args()
    target = results_of(a, "cell_exchange_cost")
    result = {**provenance(target.command("cell_exchange_cost", given_arguments(sys.argv[1:]))), "ranks": 2}
    rows = bench()
    memory = memory_per_parcel(a.memory_parcels)
    fix_cost = json.loads((COMMITTED / "fix_cost.json").read_text())
    big = max(fix_cost["runs"], key=lambda r: r["parcels"])
    fix_ns = big["fix_ns"]["one species"]["median"]  # fix_cost.json gives each set-up's median and spread
    measured = fit(rows)
    result["measured"] = {"bench": rows, "fit": measured, "memory": memory,
                          "fix_ns_per_parcel_step": {"value": fix_ns, "from": "fix_cost.json (median)",
                                                     "fix_cost_commit": fix_cost["commit"],
                                                     "parcels": big["parcels"]}}
    result["model"] = model(measured, fix_ns, memory["bytes_per_parcel"])
    target.file(".json").write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result["model"].items() if k != "rows"}, indent=1))
    for r in result["model"]["rows"]:
        print(f"{r['ranks']:5d} ranks {r['parcels_per_rank']:.0e}/rank: exchange {r['exchange_s'] * 1e3:.3f} ms, "
              f"fix {r['fix_s'] * 1e3:.2f} ms, share {r['exchange_share_of_fix']:.3f}, largest {r['largest_term']}")
    print(json.dumps(measured, indent=1))


if __name__ == "__main__":
    main()
