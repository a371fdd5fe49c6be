"""Report sections rendered from results files, so that the numbers in a report are those of the JSON."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any


def replace_block(report: str | Path, name: str, markdown: str) -> None:
    """Replace the block ``<!-- begin NAME -->`` ... ``<!-- end NAME -->`` of a Markdown report.

    Parameters
    ----------
    report
        The Markdown file; it must already hold both markers (a report says where its generated
        parts go).
    name
        Block name, e.g. ``coupled-speed``.
    markdown
        The new content between the markers.
    """
    path = Path(report)
    text = path.read_text()
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{path}: expected one block '{begin}' ... '{end}', found {len(pattern.findall(text))}")
    body = markdown.strip("\n")
    path.write_text(pattern.sub(lambda _: f"{begin}\n{body}\n{end}", text))

# -------------------------------------------------------------------------- formatting shared by the reports

NOT_RECORDED = "not recorded"
DASH = "–"
ROUND_OFF = 1e-12      # relative liquid balance error, or u_eq difference in m/s, still called round-off


def _tidy(number: str) -> str:
    """An exponent without sign padding or leading zeros: 5e-05 -> 5e-5, 1e+04 -> 1e4."""
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m[1] == "-" else "") + m[2], number)


def _e(value: float | None, digits: int = 1) -> str:
    """Scientific notation: 2.2e-4."""
    return DASH if value is None else _tidy(f"{value:.{digits}e}")


def _f(value: float | None, decimals: int = 2) -> str:
    return DASH if value is None else f"{value:.{decimals}f}"


def _g(value: float | None, digits: int = 3) -> str:
    return DASH if value is None else _tidy(f"{value:.{digits}g}")


def _pct(value: float | None, decimals: int = 0) -> str:
    return DASH if value is None else f"{100 * value:.{decimals}f} %"


def _sig(value: float | None, digits: int = 2) -> str:
    """``digits`` significant digits with their trailing zeros, whole numbers from 10**(digits - 1) on and
    scientific notation below 1e-3.

    Examples
    --------
    >>> [_sig(v) for v in (0.003, 6.78, 12.5, 0.000133, 0.000498, 9.96, None)]
    ['0.0030', '6.8', '12', '1.3e-4', '5e-4', '10', '–']
    """
    if value is None or not math.isfinite(value):
        return DASH
    if value == 0:
        return "0"
    if abs(value) < 1e-3:
        return re.sub(r"\.0+e", "e", _tidy(f"{value:.{digits - 1}e}"))
    if abs(value) >= 10 ** (digits - 1):
        return f"{value:.0f}"
    return f"{value:#.{digits}g}".rstrip(".")


def _pc(value: float | None, digits: int = 2) -> str:
    """A fraction as a percentage with ``digits`` significant digits: 0.0486 -> 4.9 %, 0.127 -> 13 %."""
    return DASH if value is None else f"{_sig(100 * value, digits)} %"


def _pc_span(low: float, high: float, digits: int = 2) -> str:
    """Two fractions as a range of percentages: 0.065, 0.109 -> 6.5–11 % (one value if they print alike)."""
    a, b = _sig(100 * low, digits), _sig(100 * high, digits)
    return f"{a} %" if a == b else f"{a}{DASH}{b} %"


def _link(png: Path, report: Path) -> str:
    """Markdown path of a picture as seen from the report; ValueError if the picture is missing."""
    if not png.is_file():
        raise ValueError(f"{png}: missing (the report shows it)")
    return Path(os.path.relpath(png, report.parent)).as_posix()


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


# ------------------------------------------------------------------ provenance of a results file


def _commit(record: dict[str, Any]) -> str:
    commit = record.get("commit")
    return NOT_RECORDED if not commit else commit if commit == "unknown" else f"`{commit[:10]}`"


def _tree(record: dict[str, Any]) -> str:
    dirty = record.get("dirty")
    return NOT_RECORDED if dirty is None else "modified" if dirty else "clean"


def _machine(record: dict[str, Any]) -> str:
    """Host, CPU, cores and platform; older files keep machine (or node), cpu and platform at the top."""
    machine = record.get("machine")
    if isinstance(machine, dict):
        parts = [machine.get("node"), machine.get("cpu"),
                 f"{machine['cores']} cores" if machine.get("cores") else None, machine.get("platform")]
    else:
        parts = [machine or record.get("node"), record.get("cpu"),
                 f"{record['cores']} cores" if record.get("cores") else None, record.get("platform")]
    text = ", ".join(str(p) for p in parts if p)
    return text or NOT_RECORDED


def _load(record: dict[str, Any]) -> str:
    load = record.get("load_average")
    return ", ".join(f"{v:.2f}" for v in load) if load else NOT_RECORDED


def _analysed_by(record: dict[str, Any]) -> str:
    again = record.get("analysed_by")
    if again is None:
        return DASH
    if isinstance(again, str):
        return f"`{again}` (commit {NOT_RECORDED})"
    return f"`{again.get('command', NOT_RECORDED)}` (commit {_commit(again)}, tree {_tree(again)})"


def _command(record: dict[str, Any]) -> str:
    command = record.get("command")
    return f"`{command}`" if command else NOT_RECORDED


def results_line(record: dict[str, Any], *parts: str) -> str:
    """Where a results file comes from, as one sentence: the commit (first 10 hex digits, "(tree modified)"
    if the tree was), the command, the machine's node, CPU and cores, the load average before the run and
    ``parts``.

    Parameters
    ----------
    record
        The results (``bgkcfd.provenance`` keys: ``commit``, ``dirty``, ``command``, ``machine``,
        ``load_average``).
    parts
        Further clauses, e.g. the wall time of the run.

    Examples
    --------
    >>> results_line({"commit": "2e30b85d987fb8e8", "dirty": True, "command": "python x.py",
    ...               "machine": {"node": "vm", "cpu": "AMD EPYC", "cores": 2}, "load_average": [0.9, 1.0, 1.4]})
    'Commit `2e30b85d98` (tree modified); `python x.py`; vm, AMD EPYC, 2 cores; load average (1, 5, 15 min) \
before the run 0.90, 1.00, 1.40.'
    """
    machine = record.get("machine")
    machine = machine if isinstance(machine, dict) else {}
    where = ", ".join(str(p) for p in (machine.get("node"), machine.get("cpu"),
                                        f"{machine['cores']} cores" if machine.get("cores") else None) if p)
    words = [f"Commit {_commit(record)}" + (" (tree modified)" if record.get("dirty") else ""),
             _command(record), where or f"machine {NOT_RECORDED}",
             f"load average (1, 5, 15 min) before the run {_load(record)}", *parts]
    return "; ".join(words) + "."


def write_blocks(report: Path, blocks: dict[str, str], prefix: str) -> None:
    """Replace the blocks of a rendered report, after checking that each marker is there exactly once and
    that the report holds no block of ``prefix`` the renderer does not know (nothing written otherwise)."""
    text = report.read_text()
    for name in blocks:
        for marker in (f"<!-- begin {name} -->", f"<!-- end {name} -->"):
            if text.count(marker) != 1:
                raise ValueError(f"report {report}: marker '{marker}' found {text.count(marker)} times: expected "
                                 "once")
    unknown = sorted(set(re.findall(rf"<!-- begin ({re.escape(prefix)}[\w-]+) -->", text)) - set(blocks))
    if unknown:
        raise ValueError(f"report {report}: block(s) {', '.join(unknown)}: not rendered from the results "
                         f"(known: {', '.join(blocks)})")
    for name, markdown in blocks.items():
        replace_block(report, name, markdown)
