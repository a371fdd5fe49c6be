"""The blocks of validation/speed-accuracy.md that the accuracy benchmarks render beside their own notes.

accuracy_knobs, coupling_interval and resolved_dem each render their note and, from the same results, the
blocks of their section of speed-accuracy.md. Those blocks are made of the note's blocks (`from_note`), so
that a table or a finding shown in both places has one implementation. The summary table "What a user
should take from this" has one row per knob; a Markdown table cannot hold block markers between its rows,
so it is one block (`SUMMARY`), and every benchmark owning a row renders the whole table
(`render_summary`): its own rows from the results it renders, the others from the committed results.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bgkcfd._report import _table, replace_block
from bgkcfd.benchmarks._outputs import COMMITTED

__all__ = ["SPEED_ACCURACY", "SUMMARY", "from_note", "render_summary"]

SPEED_ACCURACY = COMMITTED.parent / "speed-accuracy.md"
SUMMARY = "speed-summary"
#: the results each row of the summary is rendered from: a results file, or a folder (coupling_cost, whose
#: rows of §1 come from several files)
SOURCES = ("accuracy_knobs", "coupling_interval", "coupling_cost", "resolved_dem")


def from_note(note: Mapping[str, str], parts: Mapping[str, Sequence[str]]) -> dict[str, str]:
    """The blocks of speed-accuracy.md made of a note's rendered blocks.

    Parameters
    ----------
    note
        The note's blocks by name, as rendered.
    parts
        Per block of speed-accuracy.md, the note's blocks it shows, in order (joined by an empty line).

    Examples
    --------
    >>> from_note({"a-table": "| x |", "a-notes": "* y"}, {"speed-a": ["a-table", "a-notes"]})
    {'speed-a': '| x |\\n\\n* y'}
    """
    return {name: "\n\n".join(note[n] for n in names) for name, names in parts.items()}


def render_summary(report: Path = SPEED_ACCURACY, results: Mapping[str, Path | None] | None = None) -> None:
    """The block ``speed-summary`` of ``report``: per knob what it buys and the rule, each row made by the
    benchmark that owns it (``summary_rows`` of accuracy_knobs, ``summary_row`` of coupling_interval with
    the exchange's cost from coupling_cost, ``summary_row`` of resolved_dem).

    Parameters
    ----------
    report
        The Markdown report holding the block.
    results
        Per name of `SOURCES`, the results to render instead of the committed ones (a file; a folder for
        coupling_cost).

    Raises
    ------
    ValueError
        For a name not in `SOURCES`.
    """
    from bgkcfd.benchmarks import accuracy_knobs, coupling_cost, coupling_interval, resolved_dem

    given = {name: path for name, path in (results or {}).items() if path is not None}
    unknown = sorted(set(given) - set(SOURCES))
    if unknown:
        raise ValueError(f"summary of {report}: no row is rendered from {', '.join(unknown)} (known: "
                         f"{', '.join(SOURCES)})")

    def load(name: str) -> dict[str, Any]:
        return json.loads((given.get(name) or COMMITTED / f"{name}.json").read_text())

    exchange = coupling_cost.exchange_in_dem_steps(given.get("coupling_cost") or COMMITTED)
    rows = [*accuracy_knobs.summary_rows(load("accuracy_knobs")),
            coupling_interval.summary_row(load("coupling_interval"), exchange),
            resolved_dem.summary_row(load("resolved_dem"))]
    replace_block(report, SUMMARY, "\n".join(_table(["knob", "buys", "rule"], rows)))
