"""validation/channel.md against the committed results of cases/channel-injection (bgkcfd._channel_report).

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

from bgkcfd._channel_report import REPORT, RESULTS, render_channel_report

ROOT = Path(__file__).resolve().parents[1]


def report_beside(results: Path, tmp_path: Path) -> tuple[Path, Path]:
    """The results at ``tmp/cases/channel-injection/results`` (a link to ``results``) and a copy of the report
    at ``tmp/validation/channel.md``: the places they have in the repository, so the figure paths match."""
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


def edit_run(results: Path, name: str, change: Callable[[dict[str, Any]], None]) -> None:
    """Apply ``change`` to run ``name`` in its own file and in the merged results.json (they hold it alike)."""
    for path, pick in ((results / f"{name}.json", lambda d: d), (results / "results.json", lambda d: d["runs"][name])):
        data = json.loads(path.read_text())
        change(pick(data))
        path.write_text(json.dumps(data, indent=1))


def test_committed_report_is_what_the_committed_results_render(tmp_path: Path) -> None:
    results, report = report_beside(RESULTS, tmp_path)
    render_channel_report(results, report)
    assert report.read_text() == REPORT.read_text()


@pytest.mark.parametrize(
    ("run", "change", "expected"),
    [
        ("coarse-case3", lambda d: d.update(wall_time=4321.0), "4321 s (72 min)"),
        ("paper-case3", lambda d: d["profiles"]["theta_p"]["mean"].__setitem__(4, 0.777),
         "**0.78 at 6.75 cm**"),
        ("fine-case1", lambda d: d["liquid_balance"].update(max_relative_error=4.4e-5),
         "4.4e-5 of the injected liquid (fine-case1), more than round-off"),
        ("coarse-case1", lambda d: (d["profiles"]["u_eq"]["mean"].__setitem__(0, 1.61),
                                    d["profiles"]["u_rms"]["mean"].__setitem__(0, 0.6401)), "1.61, 0.64"),
        ("fine-case1", lambda d: d["decay"]["gap_cells"].update({"lambda": 0.04321, "lambda_sem": 0.002}),
         "| 4.32 ± 0.2 |"),
        ("paper-case5", lambda d: d["axis_pattern"]["odd_even"]["theta_p"].update(amplitude=0.0789, noise=0.0123),
         "| Case 5 | 0.004 (0.007) | 0.079 (0.012) |"),
    ],
    ids=["wall-time", "profile-mean", "round-off", "first-cell-u_eq", "decay-length", "axis-odd-even"],
)
def test_changed_number_in_the_results_changes_the_report(copied: tuple[Path, Path], run: str,
                                                          change: Callable[[dict[str, Any]], None],
                                                          expected: str) -> None:
    results, report = copied
    assert expected not in REPORT.read_text()
    edit_run(results, run, change)
    render_channel_report(results, report)
    text = report.read_text()
    assert text != REPORT.read_text()
    assert expected in text


def test_provenance_of_a_newer_results_file_is_rendered(copied: tuple[Path, Path]) -> None:
    results, report = copied
    commit = "0123456789abcdef0123456789abcdef01234567"
    edit_run(results, "paper-case2", lambda d: d.update(
        commit=commit, dirty=True, load_average=[1.5, 1.25, 1.0],
        machine={"node": "bench", "platform": "Linux-x86_64", "cpu": "Some CPU", "cores": 8}))
    # a file from before the provenance was recorded
    edit_run(results, "paper-case1", lambda d: [d.pop(k, None) for k in ("commit", "dirty")])
    render_channel_report(results, report)
    row = next(line for line in report.read_text().splitlines() if line.startswith("| `paper-case2.json` | `"))
    assert row.split(" | ")[1:3] == [f"`{commit[:10]}`", "modified"]
    assert "bench, Some CPU, 8 cores, Linux-x86_64 | 1.50, 1.25, 1.00" in row
    assert "| `paper-case1.json` | not recorded | not recorded |" in report.read_text()


def test_results_without_a_key_the_report_needs_are_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    edit_run(results, "paper-case2", lambda d: d["profiles"].pop("u_rms"))
    with pytest.raises(ValueError, match=r"paper-case2\.json: no key 'profiles\.u_rms'"):
        render_channel_report(results, report)
    assert report.read_text() == REPORT.read_text()


def test_missing_run_the_report_needs_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    (results / "fine-case1.json").unlink()
    merged = json.loads((results / "results.json").read_text())
    del merged["runs"]["fine-case1"]
    (results / "results.json").write_text(json.dumps(merged))
    with pytest.raises(ValueError, match=r"no results file fine-case1\.json"):
        render_channel_report(results, report)


def test_run_file_and_merged_results_that_disagree_are_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    path = results / "coarse-case2.json"
    data = json.loads(path.read_text())
    data["wall_time"] = 1.0
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"results\.json: holds a different run 'coarse-case2'"):
        render_channel_report(results, report)


def test_missing_picture_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    (results / "grids-case4.png").unlink()
    with pytest.raises(ValueError, match=r"grids-case4\.png: missing"):
        render_channel_report(results, report)


def test_report_without_a_marker_is_refused(copied: tuple[Path, Path]) -> None:
    results, report = copied
    report.write_text(REPORT.read_text().replace("<!-- end channel-slices -->\n", ""))
    before = report.read_text()
    with pytest.raises(ValueError, match=r"marker '<!-- end channel-slices -->' found 0 times"):
        render_channel_report(results, report)
    assert report.read_text() == before


def test_committed_speed_accuracy_noise_block_is_what_the_results_render(tmp_path: Path) -> None:
    """The parcels-per-cell block of validation/speed-accuracy.md is the committed noise-floor results,
    rendered (no drift), and a changed wall time changes it."""
    from bgkcfd._channel_report import NOISE_FILE, SPEED_ACCURACY, block_parcels_noise
    from bgkcfd._report import replace_block

    copy = tmp_path / "speed-accuracy.md"
    shutil.copy(SPEED_ACCURACY, copy)
    replace_block(copy, "parcels-noise", block_parcels_noise(RESULTS))
    assert copy.read_text() == SPEED_ACCURACY.read_text()
    results = tmp_path / "results"
    results.mkdir()
    data = json.loads((RESULTS / NOISE_FILE).read_text())
    first = next(iter(data["runs"]))
    data["runs"][first]["wall_time"] = 123456.0
    (results / NOISE_FILE).write_text(json.dumps(data))
    assert "123456 s" in block_parcels_noise(results)


def test_case1_with_its_jet_is_its_own_series_in_the_noise_blocks(tmp_path: Path) -> None:
    """Runs jet<N>-box (Case 1 with its jet) get their own table and rows, and stay out of the feed's box
    series: two synthetic jet runs (copies of the feed's box runs with their tau_coll doubled and a jet rate)."""
    from bgkcfd._channel_report import NOISE_FILE, _box_runs, block_noise_floor, block_parcels_noise

    data = json.loads((RESULTS / NOISE_FILE).read_text())
    # the committed jet runs left out: two synthetic ones in their place
    data["runs"] = {n: r for n, r in data["runs"].items() if not n.startswith("jet")}
    feed_box = [n for n, _ in _box_runs(data)]
    for n in (25, 50):
        run = json.loads(json.dumps(data["runs"][f"feed{n}-box"]))
        run["profiles"]["tau_coll"]["mean"] = [None if v is None else 2 * v for v in run["profiles"]["tau_coll"]["mean"]]
        run["grid"] = {**run["grid"], "name": f"jet{n}-box", "jet_start": 0.5, "end": 1.2, "average_from": 1.0,
                       "jet_parcel_rate": 800.0 * n}
        data["runs"][f"jet{n}-box"] = run
    results = tmp_path / "results"
    results.mkdir()
    (results / NOISE_FILE).write_text(json.dumps(data))
    shutil.copy(RESULTS / "noise-floor.png", results / "noise-floor.png")
    assert [n for n, _ in _box_runs(data)] == feed_box
    assert [n for n, _ in _box_runs(data, "jet")] == ["jet25-box", "jet50-box"]
    floor = block_noise_floor(results, tmp_path / "channel.md")
    assert "Case 1 with its jet" in floor and "`jet25-box`" in floor and "| 40000 |" in floor
    assert "(Case 1 with its jet, boxOverlap): τ_coll at 25 parcels per cell differs from that at 50" in floor
    rows = [line for line in block_parcels_noise(results).splitlines() if "Case 1 with its jet |" in line]
    assert len(rows) == 2 and "(1.2 s)" in rows[0] and "(vs 50)" in rows[0]


def test_slice_captions_follow_the_panels_each_run_records(copied: tuple[Path, Path]) -> None:
    """A run recording the two-panel slice picture is captioned so; an unknown set of panels is refused."""
    results, report = copied
    edit_run(results, "paper-case1", lambda d: d.update(slice_panels=["speed", "x-velocity less the feed speed"]))
    edit_run(results, "coarse-case1", lambda d: d.pop("slice_panels", None))  # as runs before the panels
    render_channel_report(results, report)
    text = report.read_text()
    assert "Case 1 on the paper grid: the parcels of a thin slice" in text
    assert "parcels, in two panels: coloured by speed (0 to the jet speed)" in text
    assert "parcels, coloured by speed.*" in text  # the runs that record no panels: speed alone
    edit_run(results, "paper-case1", lambda d: d.update(slice_panels=["density"]))
    with pytest.raises(ValueError, match=r"paper-case1.json: slice_panels \['density'\]"):
        render_channel_report(results, report)


def test_far_field_change_of_what_the_collisions_set_is_rendered_for_the_jet_series(tmp_path: Path) -> None:
    """The jet's series gets the table of far-field changes between its two largest parcel counts: a copy
    with the larger count's liquid share raised by 10 % in every far-field cell renders a 9.1 % change
    (0.1 / 1.1) in that row; the feed's series gets no such table."""
    from bgkcfd._channel_report import NOISE_FILE, _box_runs, block_noise_floor, far_field_change

    assert far_field_change([1.1, 2.0, None], [1.0, 2.0, 3.0], [0, 1, 2]) == pytest.approx((0.05, 0.1, 2))
    assert far_field_change([None, 1.0], [1.0, 0.0], [0, 1]) is None
    data = json.loads((RESULTS / NOISE_FILE).read_text())
    largest = _box_runs(data, "jet")[-1][1]
    assert "jet_liquid_fraction" in largest["profiles"]
    share = largest["profiles"]["jet_liquid_fraction"]["mean"]
    prev = _box_runs(data, "jet")[-2][1]["profiles"]["jet_liquid_fraction"]["mean"]
    largest["profiles"]["jet_liquid_fraction"]["mean"] = [None if a is None or b is None else 1.1 * a
                                                          for a, b in zip(prev, share)]
    results = tmp_path / "results"
    results.mkdir()
    (results / NOISE_FILE).write_text(json.dumps(data))
    shutil.copy(RESULTS / "noise-floor.png", results / "noise-floor.png")
    floor = block_noise_floor(results, tmp_path / "channel.md")
    assert floor.count("What the collisions set") == 1   # the jet's series only
    row = next(line for line in floor.splitlines() if line.startswith("| the droplets' share of the liquid |"))
    assert row.split(" | ")[1:3] == ["9.1 %", "9.1 %"]
