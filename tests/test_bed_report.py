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
         "**12.3 cm** ("),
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
    # a file from before the provenance was recorded
    edit(results, "results-quick.json", lambda d: [d.pop(k, None) for k in ("commit", "dirty")])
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


def add_farthest(data: dict[str, Any], means: dict[str, float]) -> None:
    """The farthest-reach penetration and droplet side views, as the driver writes them, in the coarse file's
    tests (mean of the main threshold ``means[test]``; the others and the quantile from it)."""
    for test, mean in means.items():
        j = data["variants"]["coarse"][test]
        n = len(j["series"]["t"])

        def stats(m: float) -> dict[str, float]:
            return {"mean": m, "std": 0.02, "sem": 0.004, "samples": n - 10, "empty_snapshots": 0}

        j["penetration_farthest"] = {
            "main_threshold": 0.1, "film_per_droplet": 3e-8,
            "farthest": {"0.1": stats(mean), "0.01": stats(mean + 0.03), "0.5": stats(mean - 0.02)},
            "quantile": {k: {**stats(m), "quantile": 0.99} for k, m in
                         (("0.1", mean - 0.01), ("0.01", mean + 0.02), ("0.5", mean - 0.03))},
            "droplets_mean": {"0.1": 120.0, "0.01": 400.0, "0.5": 60.0},
            "definition": "per liquid snapshot, the farthest droplet (test definition)"}
        j["series"].update({f"farthest_{k}": [mean] * n for k in ("0.1", "0.01", "0.5")})
        j["droplet_pictures"] = {"film_threshold": 0.1, "unit": 1e-4, "max_droplets": 2000, "pictures": [
            {"fraction": f, "time": 0.0, "after_start": 10 * f, "droplets": 3, "stored": 3, "x": [400, 500, 600],
             "y": [1000] * 3, "z": [600] * 3, "film_permille": [1000, 500, 200]} for f in (0.2, 0.4, 0.6, 0.8, 1.0)]}


def test_farthest_reach_and_droplet_pictures_are_rendered(copied: tuple[Path, Path]) -> None:
    """A results file with the farthest reach and the side views: their rows, the picture and the findings."""
    results, report = copied
    edit(results, "results.json", lambda d: add_farthest(d, {"L1": 0.0731, "L3": 0.0912}))
    shutil.copy(results / "jet.png", results / "jet-droplets.png")
    render_bed_report(results, report)
    text = report.read_text()
    assert "not measured in this results file" not in text
    assert "![droplets](../cases/fluidized-bed/results/jet-droplets.png)" in text
    assert ("| **farthest reach of the droplets still carrying liquid**, film above 0.1 × injected, mean over "
            "1–10 s (sem) | **7.3 cm** (0.4) | **9.1 cm** (0.4) |") in text
    assert "| the same, film threshold 0.01 / 0.5 | 10.3 / 5.3 cm | 12.1 / 7.1 cm |" in text
    assert "film threshold 0.1 / 0.01 / 0.5 | 6.3 / 9.3 / 4.3 cm | 8.1 / 11.1 / 6.1 cm |" in text
    assert "| droplets carrying liquid per snapshot (film above 0.1 / 0.01 / 0.5) | 120 / 400 / 60 |" in text
    assert "they reach 7.3 cm (L1) and 9.1 cm (L3), 3.2 combined standard errors apart" in text
    assert "changes by up to 5.0 cm across the film thresholds of one test" in text
    assert "`penetration_farthest.definition`): per liquid snapshot, the farthest droplet (test definition)." in text
    assert "2 / 4 / 6 / 8 / 10 s after the start of injection (the paper's Fig. 10)" in text


def test_farthest_reach_without_its_picture_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    edit(results, "results.json", lambda d: add_farthest(d, {"L1": 0.07, "L3": 0.09}))
    (results / "jet-droplets.png").unlink(missing_ok=True)
    with pytest.raises(ValueError, match=r"jet-droplets\.png: missing"):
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


def test_grid_study_renders_each_grid_that_ran(copied: tuple[Path, Path]) -> None:
    """A medium grid's file (the coarse results with another cell count and penetration) adds its row; the
    grid missing is named; three grids give the table of observed orders."""
    from bgkcfd._bed_report import block_grid

    results, _ = copied
    for name in ("medium", "fine"):
        (results / f"results-{name}.json").unlink(missing_ok=True)
    assert "Not run yet (no results file with both tests): `medium`, `fine`." in block_grid(results)
    for name, cells, scale in (("medium", 15, 0.9), ("fine", 20, 0.85)):
        data = json.loads((results / "results.json").read_text())
        v = data["variants"].pop("coarse")
        v["settings"]["cells"] = [cells, cells, 48]
        for test in ("L1", "L3"):
            v[test]["series"]["moving"] = [x * scale for x in v[test]["series"]["moving"]]
        data["variants"][name] = v
        (results / f"results-{name}.json").write_text(json.dumps(data))
        text = block_grid(results)
        assert f"| `{name}` | {20 / cells:.2f} cm | {cells} × {cells} × 48 |" in text
    assert "Not run yet" not in text and "Observed order of convergence" in text


def test_farthest_reach_at_the_opposite_wall_is_reported(copied: tuple[Path, Path]) -> None:
    """The committed coarse runs' farthest droplets sit at the opposite wall in every snapshot, which the
    report says; a copy with both tests' series 2 cm short of the wall from 5 s on (5 of the 9 s of statistics)
    reports 4 in 9 of the snapshots at the wall and no longer calls the measure bounded by the column."""
    results, report = copied
    bounded = "That measure is bounded by the column: in 100 % (L1) and 100 % (L3) of the snapshots"
    assert bounded in REPORT.read_text()

    def pull_back(d: dict[str, Any]) -> None:
        for test in ("L1", "L3"):
            run = d["variants"]["coarse"][test]
            series, start = run["series"], run["injection_start"]
            for k, t in enumerate(series["t"]):
                if t - start > 5.0 + 1e-9:
                    series["farthest_0.1"][k] = 0.14
    edit(results, "results.json", pull_back)
    render_bed_report(results, report)
    text = report.read_text()
    assert "That measure is bounded by the column" not in text
    row = next(line for line in text.splitlines() if line.startswith("| snapshots whose farthest droplet"))
    shares = [int(cell.rstrip(" %")) for cell in row.strip("|").split("|")[1:]]
    assert all(40 <= s < 50 for s in shares), row  # 4 of 9 s at the wall, give or take a snapshot
