"""The results table of cases/settling/README.md against the committed results (bgkcfd.cases.settling).

The table is rendered from ``cases/settling/results/results.json``: the committed README must be exactly what
the committed results render, and its numbers must be those of the JSON. No simulation runs."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from bgkcfd.cases.settling import CASE_DIR, README, render_readme

RESULTS = CASE_DIR / "results" / "results.json"


def test_committed_readme_is_what_the_committed_results_render(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    shutil.copy(README, readme)
    render_readme(json.loads(RESULTS.read_text()), readme)
    assert readme.read_text() == README.read_text()


def test_readme_numbers_are_those_of_the_results() -> None:
    results = json.loads(RESULTS.read_text())
    text = README.read_text()
    block = text[text.index("<!-- begin settling-results -->"):text.index("<!-- end settling-results -->")]
    rows = {m[1]: m[2].split(" | ") for m in re.finditer(r"^\| `([\w-]+)` \| (.*) \|$", block, re.M)}
    assert set(rows) == set(results["variants"])
    for name, v in results["variants"].items():
        slip_law, slip, error = (float(x) for x in rows[name][-3:])
        assert abs(slip_law / v["slip_reference_mean"] - 1) < 1e-4, name
        assert abs(slip / v["slip_mean"] - 1) < 1e-4, name
        assert abs(error / v["max_abs_relative_error"] - 1) < 0.05, name
    assert f"commit `{results['commit'][:10]}`" in block


def test_changed_result_changes_the_readme(tmp_path: Path) -> None:
    results = json.loads(RESULTS.read_text())
    results["variants"]["cloud"]["max_abs_relative_error"] = 7.7e-3
    readme = tmp_path / "README.md"
    shutil.copy(README, readme)
    render_readme(results, readme)
    assert "| 7.7e-3 |" in readme.read_text()
    assert "| 7.7e-3 |" not in README.read_text()
