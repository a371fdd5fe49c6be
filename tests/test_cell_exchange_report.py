"""The cell-exchange part of validation/speed-accuracy.md against the committed results (cell_exchange_cost.py).

Its measured and modelled numbers are rendered from ``validation/benchmarks/cell_exchange_cost.json``: the
committed report must be exactly what the committed results render, so that a hand edit of those blocks, or
results committed without a render, fails. A copy of the results with one number changed must change the
rendered text where that number is shown, and nowhere outside the blocks. No benchmark runs.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from bgkcfd.benchmarks import cell_exchange_cost as cx
from bgkcfd._report import _e
from bgkcfd.benchmarks._outputs import COMMITTED

RESULTS = COMMITTED / "cell_exchange_cost.json"
BLOCKS = ("cell-exchange-measured", "cell-exchange-assumptions", "cell-exchange-model")


def blocks(text: str) -> dict[str, str]:
    """The content of each rendered block of a report."""
    return {name: text[text.index(f"<!-- begin {name} -->"):text.index(f"<!-- end {name} -->")] for name in BLOCKS}


def outside(text: str) -> str:
    """The report without the content of its rendered blocks."""
    for name in BLOCKS:
        text = re.sub(rf"<!-- begin {name} -->.*?<!-- end {name} -->", name, text, flags=re.S)
    return text


def render_copy(tmp_path: Path, results: dict[str, Any] | None = None) -> str:
    """Render into a copy of the committed report, from the committed results or from ``results``."""
    report = tmp_path / "speed-accuracy.md"
    shutil.copy(cx.REPORT, report)
    path = None
    if results is not None:
        path = tmp_path / "cell_exchange_cost.json"
        path.write_text(json.dumps(results, indent=1))
    cx.render(report, path)
    return report.read_text()


def test_committed_report_is_what_the_committed_results_render(tmp_path: Path) -> None:
    assert render_copy(tmp_path) == cx.REPORT.read_text()


def test_provenance_and_key_numbers_are_those_of_the_results() -> None:
    r = json.loads(RESULTS.read_text())
    found = blocks(cx.REPORT.read_text())
    measured, model = found["cell-exchange-measured"], found["cell-exchange-model"]
    assert f"Commit `{r['commit'][:10]}`" in measured and f"`{r['command']}`" in measured
    assert ", ".join(map(str, r["load_average"])) in measured
    assert f"| {cx._us(r['measured']['fit']['alpha_s'])} |" in measured
    assert f"{r['measured']['memory']['bytes_per_parcel']:.0f} B" in measured
    assert f"{r['model']['assumptions']['fix_ns_per_parcel_step']:.1f} ns per parcel-step" in (
        found["cell-exchange-assumptions"])
    for row in r["model"]["rows"]:
        assert (f"| {row['ranks']} | {_e(row['parcels_per_rank'], 0)} | {cx._ms(row['exchange_s'])} | "
                f"{cx._ms(row['fix_s'])} | {100 * row['exchange_share_of_fix']:.1f} % |") in model
    scene = r["model"]["largest_scene"]
    assert f"**{_e(scene['parcels'])} parcels**" in model


@pytest.mark.parametrize(("where", "value", "shown", "block"), [
    (("measured", "fit", "alpha_s"), 9.87e-7, "| 0.987 µs |", "cell-exchange-measured"),
    (("measured", "fit", "pack_s_per_cell", 1, 1), 7.77e-8, "| 77.7 |", "cell-exchange-measured"),
    (("model", "assumptions", "changing_share_per_pass"), 0.07, "- 7 % of the shared cells",
     "cell-exchange-assumptions"),
    (("model", "rows", 9, "exchange_s"), 4.321e-3, "| 1024 | 1e6 | 4.32 ms |", "cell-exchange-model"),
    (("model", "largest_scene", "parcels"), 2.34e10, "**2.3e10 parcels**", "cell-exchange-model"),
])
def test_a_changed_number_changes_the_rendered_text(tmp_path: Path, where: tuple[Any, ...], value: float,
                                                    shown: str, block: str) -> None:
    committed = cx.REPORT.read_text()
    results = json.loads(RESULTS.read_text())
    node = results
    for key in where[:-1]:
        node = node[key]
    assert node[where[-1]] != value
    node[where[-1]] = value
    text = render_copy(tmp_path, results)
    assert shown not in committed
    assert shown in blocks(text)[block]
    assert outside(text) == outside(committed)
    changed = [name for name in BLOCKS if blocks(text)[name] != blocks(committed)[name]]
    assert block in changed


def test_an_unknown_block_of_the_prefix_is_refused(tmp_path: Path) -> None:
    report = tmp_path / "speed-accuracy.md"
    shutil.copy(cx.REPORT, report)
    report.write_text(report.read_text() + "\n<!-- begin cell-exchange-typed -->\n<!-- end cell-exchange-typed -->\n")
    before = report.read_text()
    with pytest.raises(ValueError, match="cell-exchange-typed"):
        cx.render(report)
    assert report.read_text() == before
