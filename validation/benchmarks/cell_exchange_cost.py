"""Cost of the coupled cells' exchange on this machine, and a scaling model for 64-1024 ranks built from it.

    python validation/benchmarks/cell_exchange_cost.py [--memory-parcels 100000 400000]
        [--write-results | --out PREFIX]

Measured (``measured`` in the JSON), with ``bgk-cell-exchange-bench`` (liggghts-fix/bench, built beside
``liggghts-bgk``) under ``mpirun -np 2``: the one-way time of a message of N cells' sums between two
ranks (13 doubles a cell, N = 1 ... 65536), fitted as alpha + beta * bytes; the per-cell cost of
packing a cell's sums into a message and adding them back (slots in random order, 1e3 to 1e6
cells), which with alpha and beta is set against the measured complete(); and ``SharedCellExchange`` on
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

Report (`render`): the blocks ``cell-exchange-measured``, ``cell-exchange-assumptions`` and
``cell-exchange-model`` of validation/speed-accuracy.md, rendered from the committed JSON by a
--write-results run, or from a given results file by ``render``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bgkcfd import find_launcher, provenance, run_liggghts
from bgkcfd._liggghts import mpi_environment
from bgkcfd._report import _e, _g, _pct, _table, _tidy, write_blocks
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
FIT_CELLS = (64, 16384)    # the messages beta is fitted over: those of the model, tens to thousands of cells
ALPHA_TERMS = ("rendezvous_messages", "barriers", "latency")  # the parts of exchange_terms proportional to alpha
ALPHA_BETWEEN_NODES = 5.0  # report: an alpha between nodes, as a multiple of the one measured here

REPORT = Path(__file__).resolve().parent.parent / "speed-accuracy.md"
BLOCK_PREFIX = "cell-exchange-"
TERMS = {  # the parts of exchange_terms as the report names them
    "plan_active": "`plan()` over the active cells",
    "plan_shared": "`plan()` over the shared cells",
    "rendezvous_cells": "`plan()` over the changed cells (rendezvous)",
    "rendezvous_messages": "the rendezvous messages",
    "barriers": "the barriers",
    "latency": "the `complete()` messages' latency",
    "complete_cells": "the per-cell `complete()`",
}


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
    mid = [r for r in msg if FIT_CELLS[0] <= r["cells"] <= FIT_CELLS[1]]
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


# ------------------------------------------------------------------------------ the report's blocks


def _sig(value: float, digits: int = 3) -> str:
    """Significant digits, trailing zeros kept: 0.420, 19.0, 141, 2.32e4."""
    text = f"{value:#.{digits}g}"
    return _tidy(text if "e" in text else text.rstrip("."))


def _ns(seconds: float) -> str:
    return _sig(seconds * 1e9)


def _ms(seconds: float) -> str:
    return f"{_sig(seconds * 1e3)} ms"


def _us(seconds: float) -> str:
    return f"{_sig(seconds * 1e6)} µs"


def _s(seconds: float) -> str:
    return f"{_sig(seconds)} s"


def _size(nbytes: float) -> str:
    """A message size in decimal units: 6.7 kB, 1.7 MB."""
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{_g(nbytes / scale, 2)} {unit}"
    return f"{nbytes:.0f} B"


def _and(words: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _span(values: list[float], show: Callable[[float], str] = _ms) -> str:
    """One value, or the least and the largest of several: 0.103–0.143 ms."""
    lo, hi = show(min(values)), show(max(values))
    if lo == hi:
        return lo
    unit = " ".join(lo.split(" ")[1:])
    return f"{lo.split(' ')[0]}–{hi}" if unit and hi.endswith(" " + unit) else f"{lo}–{hi}"


def _measured_block(r: dict[str, Any]) -> str:
    """The measured costs: per message and byte, memory per parcel, the per-cell costs at each measured size,
    α, β and packing against the measured ``complete()``, and the results' provenance."""
    m, ranks = r["measured"]["fit"], r["ranks"]
    messages = sorted((b for b in r["measured"]["bench"] if b["kind"] == "message"), key=lambda b: b["bytes"])
    fitted = [b for b in messages if FIT_CELLS[0] <= b["cells"] <= FIT_CELLS[1]]
    memory = r["measured"]["memory"]
    sums = next(b["values"] for b in r["measured"]["bench"] if b["kind"] == "pack")
    values = r["model"]["assumptions"]["values_per_cell"]
    lines = _table(["measured quantity", "value"], [
        [f"one-way message of {messages[0]['cells']} cell's sums ({messages[0]['bytes']} B): α",
         _us(m["alpha_s"])],
        [f"per byte, least squares over messages of {_size(fitted[0]['bytes'])} … {_size(fitted[-1]['bytes'])}: β",
         f"{_sig(m['beta_s_per_byte'] * 1e9)} ns/B ({_sig(1e-9 / m['beta_s_per_byte'])} GB/s)"],
        [f"per byte between the two largest messages ({_size(messages[-2]['bytes'])} and "
         f"{_size(messages[-1]['bytes'])})",
         f"{_sig(m['beta_s_per_byte_largest'] * 1e9)} ns/B ({_sig(1e-9 / m['beta_s_per_byte_largest'])} GB/s)"],
        [f"memory per parcel (LIGGGHTS' count with the fix, {memory['points'][0]['parcels']:,} → "
         f"{memory['points'][-1]['parcels']:,} parcels)", f"{memory['bytes_per_parcel']:.0f} B"],
    ])
    check = {c["cells"]: c["alpha_beta_pack_s"] / c["measured_s"]
             for c in r["model"]["complete_against_alpha_beta_pack"]}
    quantities = [
        (f"pack a cell's {sums} sums and add them back", m["pack_s_per_cell"]),
        ("`plan()` per active cell (cells of one rank only)", m["plan_s_per_active_cell"]),
        ("`plan()` per shared cell, added", m["plan_s_per_shared_cell"]),
        ("`plan()` per cell that changes its rank set (rendezvous), added", m["rendezvous_s_per_changed_cell"]),
        (f"the pass's two `complete()` calls ({sums} + {values - sums} values), per shared cell, {ranks} ranks",
         m["complete_s_per_shared_cell"]),
    ]
    sizes = sorted({c for _, points in quantities for c, _ in points})
    rows = [[name] + [_ns(dict(points)[c]) if c in dict(points) else "" for c in sizes] for name, points in quantities]
    rows.append(["α + β + packing, as a share of that `complete()`"]
                + [_pct(check[c]) if c in check else "" for c in sizes])
    lines += [""] + _table(["per cell [ns]"] + [f"{_e(c, 0)} cells" for c in sizes], rows)

    under = [c for c in sorted(check) if check[c] < 1]
    over = [c for c in sorted(check) if check[c] >= 1]
    text = f"On {ranks} ranks, α, β and packing (a message each way per call, {values} values packed per cell)"
    if under:
        text += (f" come to {_span([check[c] for c in under], _pct)} of the measured `complete()` at "
                 f"{_and([_e(c, 0) for c in under])} cells; the bench does not break down the rest.")
    if over:
        complete, pack = dict(m["complete_s_per_shared_cell"]), m["pack_s_per_cell"]
        text += ((" At " if under else " ") + f"{_and([_e(c, 0) for c in over])} cells they come to more than the "
                 f"call itself ({_and([_pct(check[c]) for c in over])}): the pack bench alone gives "
                 + _and([f"{_ns(at(pack, c))} ns per cell for {sums} values at {_e(c, 0)} cells, against "
                         f"{_ns(complete[c])} ns per shared cell for the whole `complete()` of {values} values"
                         for c in over]) + ".")
    lines += ["", text]
    machine = r["machine"]
    lines += ["", f"Commit `{str(r['commit'])[:10]}`{' (tree modified)' if r.get('dirty') else ''}; "
              f"`{r['command']}`; {machine['node']}, {machine['cpu']}, {machine.get('cores', '?')} cores; "
              f"{ranks} ranks; load average at the start {', '.join(map(str, r['load_average']))}."]
    return "\n".join(lines)


def _assumptions_block(r: dict[str, Any]) -> str:
    """The model's assumptions, the fix's cost per parcel-step with the results it came from."""
    a, fix = r["model"]["assumptions"], r["measured"]["fix_ns_per_parcel_step"]
    ppc = _g(a["parcels_per_cell"])
    peers = max(row["peers"] for row in r["model"]["rows"])
    share = r["model"]["fewest_parcels_per_rank_exchange_under_share"]["share"]
    return "\n".join([
        f"- each rank holds N parcels at {ppc} parcels per cell (N / {ppc} cells) in a cubic sub-domain;",
        f"- one layer of cells on each face is shared, s = 6 (N/{ppc})^(2/3), with at most {peers} peers;",
        f"- {_pct(a['changing_share_per_pass'])} of the shared cells change their set of ranks in a pass;",
        f"- the fix costs {a['fix_ns_per_parcel_step']:.1f} ns per parcel-step (one species, {fix['parcels']:,} "
        f"parcels, the median in `fix_cost.json` of commit `{str(fix['fix_cost_commit'])[:10]}`: §1);",
        f"- a cluster core has {_g(a['memory_per_core_bytes'] / 1e9)} GB of memory, and the cluster has "
        f"{a['cores']} cores;",
        f"- an exchange under {_pct(share)} of the fix is taken as acceptable.",
    ])


def _integrator_ns(r: dict[str, Any], fix_results: Path | None) -> float | None:
    """The integrator's cost per parcel-step at the fix cost's parcel count: from the results, else from the
    fix_cost results of the commit they name (None if those are not at hand)."""
    fix = r["measured"]["fix_ns_per_parcel_step"]
    if "integrator_ns" in fix:
        return fix["integrator_ns"]
    path = fix_results or COMMITTED / "fix_cost.json"
    if not path.is_file():
        return None
    fix_cost = json.loads(path.read_text())
    if fix_cost.get("commit") != fix["fix_cost_commit"]:
        return None
    run = next((x for x in fix_cost["runs"] if x["parcels"] == fix["parcels"]), None)
    return None if run is None else run["integrator_ns"]["median"]


def _model_block(r: dict[str, Any], integrator_ns: float | None) -> str:
    """The model's rows, and what they say: how P enters, the largest parts, the largest scene on the cluster,
    and an α between nodes."""
    md, m = r["model"], r["measured"]["fit"]
    a, rows = md["assumptions"], md["rows"]
    lines = _table(["*model*: ranks", "parcels per rank", "exchange per pass", "fix per pass", "exchange / fix",
                    "largest part"],
                   [[str(x["ranks"]), _e(x["parcels_per_rank"], 0), _ms(x["exchange_s"]), _ms(x["fix_s"]),
                     _pct(x["exchange_share_of_fix"], 1),
                     f"{TERMS[x['largest_term']]} ({_ms(x['terms_s'][x['largest_term']])})"] for x in rows])
    by = {n: sorted((x for x in rows if x["parcels_per_rank"] == n), key=lambda x: x["ranks"])
          for n in sorted({x["parcels_per_rank"] for x in rows})}
    first, last = min(x["ranks"] for x in rows), max(x["ranks"] for x in rows)
    peers = max(x["peers"] for x in rows)

    # how P enters: the rendezvous messages and the barriers
    growth = " and by ".join(
        f"{_pct(g[-1]['exchange_s'] / g[0]['exchange_s'] - 1)} at {_e(n, 0)} parcels per rank "
        f"({_pct(g[0]['exchange_share_of_fix'], 1)} → {_pct(g[-1]['exchange_share_of_fix'], 1)} of the fix)"
        for n, g in by.items())
    n_big = max(by)
    big = by[n_big]
    changed = a["changing_share_per_pass"] * big[0]["shared_cells_per_rank"]
    saturated = next((x for x in big if x["ranks"] - 1 >= changed), None)
    messages = f"{_ms(big[0]['terms_s']['rendezvous_messages'])} at {big[0]['ranks']} ranks, " + (
        f"{_ms(saturated['terms_s']['rendezvous_messages'])} from {saturated['ranks']} ranks on" if saturated
        else f"{_ms(big[-1]['terms_s']['rendezvous_messages'])} at {big[-1]['ranks']} ranks")
    lines += ["", f"* **The number of ranks enters through the rendezvous and the barriers only.** From {first} to "
              f"{last} ranks the exchange grows by {growth}. The cost of a pass depends on P in two places only "
              f"(every rank has {peers} peers at these sizes): the rendezvous messages go to the directories of "
              f"the changed cells, min(P − 1, changed cells) of them (at {_e(n_big, 0)} parcels per rank, "
              f"{changed:.0f} changed cells: {messages}), and the barriers take ⌈log₂ P⌉ steps "
              f"({_us(big[0]['terms_s']['barriers'])} at {first} ranks, {_us(big[-1]['terms_s']['barriers'])} at "
              f"{last}). The old exchange ran `MPI_Alltoall` and three `MPI_Alltoallv` over all ranks in every pass, "
              "whether or not any cell moved. The counts alone are P integers per rank, and an all-to-all takes at "
              "least log₂ P steps."]

    # the largest parts
    largest = []
    for n, g in by.items():
        terms = {t: [x for x in g if x["largest_term"] == t] for t in dict.fromkeys(x["largest_term"] for x in g)}
        largest.append(f"at {_e(n, 0)} parcels per rank " + _and([
            f"{TERMS[t]} ({_span([x['terms_s'][t] for x in xs])}"
            + ("" if len(terms) == 1 else f", {_and([str(x['ranks']) for x in xs])} ranks") + ")"
            for t, xs in terms.items()]))
    row = big[0]
    steady = sorted((t for t in row["terms_s"] if len({x["terms_s"][t] for x in big}) == 1),
                    key=lambda t: -row["terms_s"][t])  # the parts that do not depend on P
    sizes = sorted(c for c, _ in m["plan_s_per_active_cell"])[-2:]
    rises = [(name, dict(m[key])) for name, key in (
        ("`plan()` per active cell", "plan_s_per_active_cell"), ("`plan()` per shared cell", "plan_s_per_shared_cell"),
        ("rendezvous per changed cell", "rendezvous_s_per_changed_cell"), ("packing", "pack_s_per_cell"),
        ("`complete()` per shared cell", "complete_s_per_shared_cell"))]
    rises = [f"{_sig(p[sizes[1]] / p[sizes[0]], 2)}× ({name})" for name, p in rises
             if sizes[0] in p and sizes[1] in p and p[sizes[0]] > 0]
    scene = md["largest_scene"]
    lines += ["", "* **Which part is largest depends on the parcels per rank:** " + "; ".join(largest) + ". "
              f"At {_e(n_big, 0)} parcels per rank ({row['cells_per_rank']:,.0f} cells, "
              f"{row['shared_cells_per_rank']:,.0f} of them shared) the parts that do not depend on P cost "
              + _and([f"{TERMS[t]} {_ms(row['terms_s'][t])} ({_pct(row['terms_s'][t] / row['fix_s'], 1)}"
                      + (" of the fix)" if i == 0 else ")") for i, t in enumerate(steady)])
              + f". Between {_e(sizes[0], 0)} and {_e(sizes[1], 0)} cells the per-cell costs measured here grow "
              f"{_and(rises)}.",
              "",
              "  For large scenes the share tends to `plan()`'s per-active-cell cost over the fix's work per cell: "
              f"{_pct(md['share_for_large_scenes'], 1)} with the {_e(m['plan_s_per_active_cell'][-1][0], 0)}-cell "
              f"figure ({_ns(m['plan_s_per_active_cell'][-1][1])} ns per cell against {_g(a['parcels_per_cell'])} × "
              f"{a['fix_ns_per_parcel_step']:.1f} ns). In the largest scene below the largest part is "
              f"{TERMS[scene['largest_term']]} ({_ms(scene['terms_s'][scene['largest_term']])} of "
              f"{_ms(scene['exchange_s'])})"
              + (". That pass (finding each active cell's known entry) is what to cut for large scenes. One way is "
                 "for `CoupledCellMap` to keep its cell→slot table from pass to pass and report only the cells that "
                 "came and went." if scene["largest_term"] == "plan_active" else ".")]

    # the largest scene on the cluster
    fewest = md["fewest_parcels_per_rank_exchange_under_share"]
    fits = scene["parcels_per_rank"] >= fewest["parcels_per_rank"]
    measured_cells = max(c for key in ("plan_s_per_active_cell", "rendezvous_s_per_changed_cell") for c, _ in m[key])
    flat = (f"; the rank's {_e(scene['cells_per_rank'])} cells lie beyond the largest measured size, "
            f"{_e(measured_cells, 0)} cells, whose per-cell costs are held flat beyond it"
            if scene["cells_per_rank"] > measured_cells else "")
    integrator = (f", and the integrator adds {integrator_ns:.1f} ns per parcel-step "
                  f"({_s(integrator_ns * 1e-9 * scene['parcels_per_rank'])}; `fix_cost.json`, "
                  f"{r['measured']['fix_ns_per_parcel_step']['parcels']:,} parcels)." if integrator_ns is not None
                  else ". The integrator's cost per parcel-step is not recorded with these results.")
    lines += ["", f"* **Largest scene for a {a['cores']}-core cluster** (*model*): "
              + ("memory, not the exchange, sets it. " if fits else "memory sets it, below the size at which the "
                 "exchange is acceptable. ")
              + f"On {scene['ranks']} ranks the exchange is under {_pct(fewest['share'])} of the fix from "
              f"{_e(fewest['parcels_per_rank'])} parcels per rank on. At "
              f"{r['measured']['memory']['bytes_per_parcel']:.0f} B per parcel (measured) and "
              f"{_g(a['memory_per_core_bytes'] / 1e9)} GB per core (assumed), a core holds "
              f"{_e(scene['parcels_per_rank'])} parcels, which makes **{_e(scene['parcels'])} parcels** on "
              f"{a['cores']} cores. A collision pass then costs {_s(scene['fix_s'])} of fix and "
              f"{_ms(scene['exchange_s'])} of exchange ({_pct(scene['exchange_share_of_fix'], 1)}{flat})"
              + integrator]

    # an alpha between nodes
    far = big[-1]
    terms = {k: v * (ALPHA_BETWEEN_NODES if k in ALPHA_TERMS else 1.0) for k, v in far["terms_s"].items()}
    total = sum(terms.values())
    top = max(terms, key=terms.get)
    lines += ["", "* **Where the model is weakest.** α and β here are those of shared memory on one VM. Between "
              f"nodes, α is 1–2 µs on InfiniBand and tens of µs on Ethernet. With α × {_g(ALPHA_BETWEEN_NODES)} "
              f"({_us(ALPHA_BETWEEN_NODES * m['alpha_s'])}) the rendezvous messages cost "
              f"{_ms(terms['rendezvous_messages'])} at {far['ranks']} ranks and {_e(n_big, 0)} parcels per rank "
              f"({_pct(terms['rendezvous_messages'] / far['fix_s'], 1)} of the fix; the whole exchange {_ms(total)}, "
              f"{_pct(total / far['fix_s'], 1)})"
              + (", and the rendezvous becomes the largest part of the exchange, one that grows with P. "
                 if top == "rendezvous_messages" else f"; the largest part stays {TERMS[top]} ({_ms(terms[top])}). ")
              + "A directory by blocks of ids instead of `id mod nprocs` would keep those messages among neighbours "
              "when the CFD numbers its cells in space order."]
    return "\n".join(lines)


def render(report: Path = REPORT, results: Path | None = None, fix_results: Path | None = None) -> None:
    """The results as the blocks ``cell-exchange-measured``, ``cell-exchange-assumptions`` and
    ``cell-exchange-model`` of ``report``.

    Parameters
    ----------
    report
        The Markdown report; it must hold each block's markers once, and no other ``cell-exchange-`` block.
    results
        The results file (default: the committed ``cell_exchange_cost.json``).
    fix_results
        The ``fix_cost`` results for the integrator's cost per parcel-step beside the fix's, when ``results``
        does not record it (default: the committed ``fix_cost.json``; used only if it is the run of the
        commit that ``results`` names).

    Raises
    ------
    ValueError
        For a report without the blocks' markers, or with a ``cell-exchange-`` block not rendered here.
    """
    r = json.loads((results or COMMITTED / "cell_exchange_cost.json").read_text())
    write_blocks(report, {f"{BLOCK_PREFIX}measured": _measured_block(r),
                          f"{BLOCK_PREFIX}assumptions": _assumptions_block(r),
                          f"{BLOCK_PREFIX}model": _model_block(r, _integrator_ns(r, fix_results))}, BLOCK_PREFIX)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--memory-parcels", type=int, nargs=2, default=[100000, 400000], metavar="N",
                   help="parcels of the two scenes whose memory per parcel is measured")
    add_output_options(p, "cell_exchange_cost", out="prefix of the JSON file",
                       renders="the cell-exchange blocks of validation/speed-accuracy.md")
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
                                                     "parcels": big["parcels"],
                                                     "integrator_ns": big["integrator_ns"]["median"]}}
    result["model"] = model(measured, fix_ns, memory["bytes_per_parcel"])
    target.file(".json").write_text(json.dumps(result, indent=1))
    if target.committed:
        render()
    print(json.dumps({k: v for k, v in result["model"].items() if k != "rows"}, indent=1))
    for r in result["model"]["rows"]:
        print(f"{r['ranks']:5d} ranks {r['parcels_per_rank']:.0e}/rank: exchange {r['exchange_s'] * 1e3:.3f} ms, "
              f"fix {r['fix_s'] * 1e3:.2f} ms, share {r['exchange_share_of_fix']:.3f}, largest {r['largest_term']}")
    print(json.dumps(measured, indent=1))


if __name__ == "__main__":
    main()
