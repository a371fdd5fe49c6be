"""validation/fluidized-bed.md against the committed results of cases/fluidized-bed (bgkcfd._bed_report).

The report's tables and numbers are rendered from the results JSON; the committed report must be exactly
what the committed results render, a changed number in the JSON must change the report, and a results
key or a marker the report needs must not be missing silently. No simulation runs: the renderer reads
the committed files."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from bgkcfd._bed_report import REPORT, RESULTS, render_bed_report

ROOT = Path(__file__).resolve().parents[1]


def report_beside(results: Path, tmp_path: Path) -> tuple[Path, Path]:
    """The results at ``tmp/cases/fluidized-bed/results`` (a link to ``results``) and a copy of the report at
    ``tmp/validation/fluidized-bed.md``: the places they have in the repository, so the figure paths match."""
    linked = tmp_path / RESULTS.relative_to(ROOT)
    linked.parent.mkdir(parents=True)
    linked.symlink_to(results, target_is_directory=True)
    report = tmp_path / REPORT.relative_to(ROOT)
    report.parent.mkdir(parents=True)
    shutil.copy(REPORT, report)
    return linked, report


@pytest.fixture
def copied(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the committed results (edited by a test) and of the report, at the repository's places."""
    results = tmp_path / "copy" / "results"
    shutil.copytree(RESULTS, results)
    return report_beside(results, tmp_path / "render")


def edit(results: Path, name: str, change: Callable[[dict[str, Any]], None]) -> None:
    path = results / name
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data, indent=1))


def test_committed_report_is_what_the_committed_results_render(tmp_path: Path) -> None:
    results, report = report_beside(RESULTS, tmp_path)
    render_bed_report(results, report)
    assert report.read_text() == REPORT.read_text()


@pytest.mark.parametrize(
    ("name", "change", "expected"),
    [
        ("results.json", lambda d: d["variants"]["coarse"]["L1"]["penetration"]["moving"].update(mean=0.1234),
         "**12.3 cm** (1.1)"),
        ("results.json", lambda d: d["variants"]["coarse"]["wall_time"].update(L3=61.0), "L3 61 s"),
        ("results-full.json", lambda d: d["variants"]["full"]["startup"].update(dp_bed_over_weight=0.5),
         "ΔP averages 50 % of the weight"),
        ("results.json", lambda d: d["variants"]["coarse"]["L3"].update(liquid_balance_max_error=3e-11),
         "only to more than round-off"),
    ],
    ids=["penetration", "wall-time", "full-start-up", "round-off"],
)
def test_changed_number_in_the_results_changes_the_report(copied: tuple[Path, Path], name: str,
                                                          change: Callable[[dict[str, Any]], None],
                                                          expected: str) -> None:
    results, report = copied
    assert expected not in REPORT.read_text()
    edit(results, name, change)
    render_bed_report(results, report)
    text = report.read_text()
    assert text != REPORT.read_text()
    assert expected in text


def test_provenance_of_a_newer_results_file_is_rendered(copied: tuple[Path, Path]) -> None:
    results, report = copied
    commit = "fedcba9876543210fedcba9876543210fedcba98"
    edit(results, "results.json", lambda d: d.update(
        commit=commit, dirty=False, load_average=[0.5, 0.25, 2.0],
        machine={"node": "bench", "platform": "Linux-x86_64", "cpu": "Some CPU", "cores": 4}))
    render_bed_report(results, report)
    # the file's second row: the first is in the table of the runs, the second in that of the provenance
    row = [line for line in report.read_text().splitlines() if line.startswith("| `results.json` |")][1]
    assert row.split(" | ")[1:3] == [f"`{commit[:10]}`", "clean"]
    assert "bench, Some CPU, 4 cores, Linux-x86_64 | 0.50, 0.25, 2.00" in row
    assert "| `results-quick.json` | not recorded | not recorded |" in report.read_text()


@pytest.mark.parametrize(
    ("name", "change", "message"),
    [
        ("results.json", lambda d: d["variants"]["coarse"]["L3"].pop("droplet_velocity_profile"),
         r"results\.json: no key 'variants\.coarse\.L3\.droplet_velocity_profile'"),
        ("results-full.json", lambda d: d["variants"]["full"]["startup"]["quasi_steady"].pop("dp_trend"),
         r"results-full\.json: no key 'variants\.full\.startup\.quasi_steady\.dp_trend'"),
    ],
    ids=["jet-profile", "nested-start-up-key"],
)
def test_results_without_a_key_the_report_needs_are_refused(copied: tuple[Path, Path], name: str,
                                                             change: Callable[[dict[str, Any]], None],
                                                             message: str) -> None:
    results, report = copied
    edit(results, name, change)
    with pytest.raises(ValueError, match=message):
        render_bed_report(results, report)
    assert report.read_text() == REPORT.read_text()


def test_missing_results_file_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    (results / "results-full.json").unlink()
    with pytest.raises(ValueError, match=r"results-full\.json: missing"):
        render_bed_report(results, report)


def test_missing_picture_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    (results / "jet.png").unlink()
    with pytest.raises(ValueError, match=r"jet\.png: missing"):
        render_bed_report(results, report)


def test_report_without_a_marker_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    report.write_text(REPORT.read_text().replace("<!-- begin bed-jets -->\n", ""))
    before = report.read_text()
    with pytest.raises(ValueError, match=r"marker '<!-- begin bed-jets -->' found 0 times"):
        render_bed_report(results, report)
    assert report.read_text() == before
