"""The notes of four benchmarks, and their parts of validation/speed-accuracy.md, are their committed results
rendered by their own scripts.

For accuracy_knobs, resolved_dem, mppic_damping and coupling_interval: rendering the committed JSON into
a copy of the committed note leaves it as it is (a hand edit of a rendered number, or results committed
without their render, fails here); a copy of the JSON with one measured number changed changes the
rendered note in the blocks that show that number, and only there; the provenance line follows the
results' commit and tree. The same holds for the blocks of speed-accuracy.md that accuracy_knobs,
coupling_interval and resolved_dem render from the same results (each made of the note's blocks), and for
its summary table, whose rows those three and coupling_cost render. No benchmark is run.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from bgkcfd.benchmarks import accuracy_knobs, coupling_cost, coupling_interval, mppic_damping, resolved_dem
from bgkcfd.benchmarks._outputs import COMMITTED
from bgkcfd.benchmarks._speed_accuracy import SPEED_ACCURACY, SUMMARY

SCRIPTS: dict[str, ModuleType] = {"accuracy_knobs": accuracy_knobs, "resolved_dem": resolved_dem,
                                  "mppic_damping": mppic_damping, "coupling_interval": coupling_interval}
RUN_BLOCK = {"accuracy_knobs": "knobs-run", "resolved_dem": "resolved-run", "mppic_damping": "mppic-run",
             "coupling_interval": "ci-run"}


#: the scripts that render blocks of speed-accuracy.md, and the block of theirs that holds the provenance
ON_OVERVIEW: dict[str, str] = {"accuracy_knobs": "speed-knobs-run", "resolved_dem": "speed-resolved-run",
                               "coupling_interval": "speed-coupling-run"}
OVERVIEW_SCRIPTS: dict[str, ModuleType] = {name: SCRIPTS[name] for name in ON_OVERVIEW}


def render_copies(tmp_path: Path, module: ModuleType, results: Path | None = None) -> tuple[str, str]:
    """The module's committed note and speed-accuracy.md rendered into copies, from ``results`` (default: the
    committed JSON): both texts (speed-accuracy.md as committed for a script that renders none of it)."""
    copy = tmp_path / module.REPORT.name
    copy.write_text(module.REPORT.read_text())
    overview = tmp_path / SPEED_ACCURACY.name
    overview.write_text(SPEED_ACCURACY.read_text())
    if module in OVERVIEW_SCRIPTS.values():
        module.render(copy, results, overview)
    else:
        module.render(copy, results)
    return copy.read_text(), overview.read_text()


def render_copy(tmp_path: Path, module: ModuleType, results: Path | None = None) -> str:
    """The module's committed note rendered into a copy (`render_copies`)."""
    return render_copies(tmp_path, module, results)[0]


def blocks(text: str) -> dict[str, str]:
    """Name and content of every rendered block of a note."""
    found = dict(re.findall(r"<!-- begin ([\w-]+) -->\n(.*?)\n<!-- end \1 -->", text, re.S))
    assert found, "no rendered block"
    return found


def changed_results(tmp_path: Path, name: str, edit: Callable[[dict[str, Any]], None]) -> Path:
    """A copy of the committed ``name``.json with ``edit`` applied."""
    data = json.loads((COMMITTED / f"{name}.json").read_text())
    edit(data)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def changed_blocks(before: str, after: str) -> set[str]:
    old, new = blocks(before), blocks(after)
    assert old.keys() == new.keys()
    return {name for name in old if old[name] != new[name]}


def table_cell(block: str, row: str, column: int) -> str:
    """The cell ``column`` (0: the row's label) of the table row whose label is ``row``."""
    line = next(x for x in block.splitlines() if x.startswith(f"| {row} |"))
    return [c.strip() for c in line.strip("|").split("|")][column]


@pytest.mark.parametrize("name", SCRIPTS)
def test_the_committed_note_is_its_committed_results_rendered(tmp_path: Path, name: str) -> None:
    module = SCRIPTS[name]
    assert render_copy(tmp_path, module) == module.REPORT.read_text()


@pytest.mark.parametrize("name", SCRIPTS)
def test_the_provenance_line_follows_the_commit_and_tree(tmp_path: Path, name: str) -> None:
    def edit(data: dict[str, Any]) -> None:
        data["commit"], data["dirty"] = "0123456789abcdef0123456789abcdef01234567", True

    module = SCRIPTS[name]
    after, overview = render_copies(tmp_path, module, changed_results(tmp_path, name, edit))
    assert changed_blocks(module.REPORT.read_text(), after) == {RUN_BLOCK[name]}
    assert blocks(after)[RUN_BLOCK[name]].startswith("Commit `0123456789` (tree modified); `python validation/")
    if name in ON_OVERVIEW:
        assert changed_blocks(SPEED_ACCURACY.read_text(), overview) == {ON_OVERVIEW[name]}
        assert blocks(overview)[ON_OVERVIEW[name]].startswith("Commit `0123456789` (tree modified); ")


def test_accuracy_knobs_an_error_and_the_wall_time_land_in_their_places(tmp_path: Path) -> None:
    def edit(data: dict[str, Any]) -> None:
        box = next(k for k in data["knobs"] if k["knob"] == "every" and k["scene"] == "relaxation box")
        row = next(r for r in box["rows"] if r["every"] == 30)  # dt_coll / tau_coll(0) = 0.3
        row["errors"]["k(t)"] = 0.0444
        data["wall_seconds"] = 1234.4

    before = accuracy_knobs.REPORT.read_text()
    after = render_copy(tmp_path, accuracy_knobs, changed_results(tmp_path, "accuracy_knobs", edit))
    assert changed_blocks(before, after) == {"knobs-run", "knobs-every-table", "knobs-every-errors"}
    new = blocks(after)
    assert table_cell(new["knobs-every-table"], "box: k(t)", 4) == "0.044"  # the column of 0.3
    assert table_cell(blocks(before)["knobs-every-table"], "box: k(t)", 4) == "0.0030"
    assert "* At 0.3: k 4.4 % (box)" in new["knobs-every-errors"]
    assert "1234 s wall for the command" in new["knobs-run"]


def test_resolved_dem_a_speed_up_lands_in_the_table_and_the_findings(tmp_path: Path) -> None:
    def edit(data: dict[str, Any]) -> None:
        data["scenes"][0]["speedup"] = 999.0  # theta 0.2, e 0.9

    before = resolved_dem.REPORT.read_text()
    after = render_copy(tmp_path, resolved_dem, changed_results(tmp_path, "resolved_dem", edit))
    assert changed_blocks(before, after) == {"resolved-speed", "resolved-findings"}
    new = blocks(after)
    first = next(x for x in new["resolved-speed"].splitlines() if x.startswith("| 0.2 | 0.9 |"))
    assert first.split("|")[6].strip() == "999"
    assert "–999× faster at θ = 0.2" in new["resolved-findings"]


def test_mppic_damping_the_damping_cost_lands_in_the_table_summary_and_caveat(tmp_path: Path) -> None:
    def edit(data: dict[str, Any]) -> None:
        data["added_ns_per_parcel_step"]["relaxation"]["step_cpu_ns"]["mean"] = 2222.0

    before = mppic_damping.REPORT.read_text()
    after = render_copy(tmp_path, mppic_damping, changed_results(tmp_path, "mppic_damping", edit))
    assert changed_blocks(before, after) == {"mppic-table", "mppic-summary", "mppic-load"}
    new = blocks(after)
    assert table_cell(new["mppic-table"], "**relaxation damping adds (ExecutionTime, CPU)**", 1) == "**2222**"
    none = json.loads((COMMITTED / "mppic_damping.json").read_text())["whole_step_ns_per_parcel"]["none"]["mean"]
    assert f"(mean 2.22 µs), {100 * 2222 / none:.0f} % of a whole MPPICFoam step" in new["mppic-summary"]
    assert "against 2222 ns by ExecutionTime" in new["mppic-load"]


def test_coupling_interval_a_terminal_speed_error_lands_in_the_table_and_the_rule(tmp_path: Path) -> None:
    tau = json.loads((COMMITTED / "coupling_interval.json").read_text())["tau_p"]

    def edit(data: dict[str, Any]) -> None:
        runs = data["scenes"]["parcel"]["series"]["cfd_dt = W"]["runs"]
        next(r for r in runs if abs(r["window"] / tau - 1) < 0.01)["errors"]["v_terminal"] = 0.00444

    before = coupling_interval.REPORT.read_text()
    after = render_copy(tmp_path, coupling_interval, changed_results(tmp_path, "coupling_interval", edit))
    assert changed_blocks(before, after) == {"ci-parcel", "ci-rule"}
    new = blocks(after)
    header = next(x for x in new["ci-parcel"].splitlines() if x.startswith("| W/τ_p |"))
    column = [c.strip() for c in header.strip("|").split("|")].index("1")
    assert table_cell(new["ci-parcel"], "v final", column) == "0.0044"
    assert "moves by ≤ 0.44 % up to W = 1 τ_p" in new["ci-rule"]


# ------------------------------------------------------------------ validation/speed-accuracy.md

def render_overview(tmp_path: Path, render: Callable[[Path], None]) -> str:
    """speed-accuracy.md rendered into a copy by ``render`` (given the copy's path)."""
    overview = tmp_path / SPEED_ACCURACY.name
    overview.write_text(SPEED_ACCURACY.read_text())
    render(overview)
    return overview.read_text()


def summary_row(block: str, knob: str) -> list[str]:
    """The cells of the summary table's row of ``knob``."""
    return [table_cell(block, knob, column) for column in range(3)]


@pytest.mark.parametrize("name", [*ON_OVERVIEW, "coupling_cost"])
def test_the_committed_speed_accuracy_is_its_committed_results_rendered(tmp_path: Path, name: str) -> None:
    if name == "coupling_cost":
        rendered = render_overview(tmp_path, coupling_cost.render)
    else:
        module = OVERVIEW_SCRIPTS[name]
        note = tmp_path / module.REPORT.name
        note.write_text(module.REPORT.read_text())
        rendered = render_overview(tmp_path, lambda overview: module.render(note, None, overview))
        assert note.read_text() == module.REPORT.read_text()
    assert rendered == SPEED_ACCURACY.read_text()


@pytest.mark.parametrize("name", ON_OVERVIEW)
def test_the_speed_accuracy_blocks_are_the_notes_blocks(name: str) -> None:
    """Each speed-* block of a script shows the note's blocks it names, as committed: one implementation."""
    module = OVERVIEW_SCRIPTS[name]
    note, overview = blocks(module.REPORT.read_text()), blocks(SPEED_ACCURACY.read_text())
    assert module.OVERVIEW and set(module.OVERVIEW) <= set(overview)
    for block, parts in module.OVERVIEW.items():
        assert overview[block] == "\n\n".join(note[part] for part in parts)


def test_speed_accuracy_the_fix_share_lands_in_the_every_n_table_and_the_summary(tmp_path: Path) -> None:
    def edit(data: dict[str, Any]) -> None:
        box = next(k for k in data["knobs"] if k["knob"] == "every" and k["scene"] == "relaxation box")
        next(r for r in box["rows"] if r["every"] == 10)["fix_ns_per_parcel_step"] = 5.0  # dt_coll/tau_coll 0.1

    note, overview = render_copies(tmp_path, accuracy_knobs, changed_results(tmp_path, "accuracy_knobs", edit))
    assert changed_blocks(accuracy_knobs.REPORT.read_text(), note) == {"knobs-every-table", "knobs-every-cost"}
    before = blocks(SPEED_ACCURACY.read_text())
    assert changed_blocks(SPEED_ACCURACY.read_text(), overview) == {"speed-knobs-every", SUMMARY}
    new = blocks(overview)
    header = next(x for x in new["speed-knobs-every"].splitlines() if x.startswith("| Δt_coll/τ_coll(0) |"))
    column = [c.strip() for c in header.strip("|").split("|")].index("0.1")
    assert table_cell(new["speed-knobs-every"], "box: fix's share, ns/parcel-step", column) == "5.0"
    assert table_cell(before["speed-knobs-every"], "box: fix's share, ns/parcel-step", column) == "0.9"
    assert "From N = 30 on (Δt_coll/τ_coll(0) ≥ 0.3)" in new["speed-knobs-every"]
    assert summary_row(new[SUMMARY], "`every N`")[1].endswith("(±1.8 ns per parcel-step) from N = 30 on")
    assert summary_row(before[SUMMARY], "`every N`")[1].endswith("from N = 10 on")


def test_speed_accuracy_a_window_rule_lands_in_the_rule_and_the_summary(tmp_path: Path) -> None:
    tau = json.loads((COMMITTED / "coupling_interval.json").read_text())["tau_p"]

    def edit(data: dict[str, Any]) -> None:
        entry = data["scenes"]["parcel"]["series"]["cfd_dt = W"]
        run = next(r for r in entry["runs"] if abs(r["window"] / tau - 0.1) < 0.01)
        entry["rule_v_rms_0.01"] = run["window"] / tau

    note, overview = render_copies(tmp_path, coupling_interval, changed_results(tmp_path, "coupling_interval", edit))
    assert changed_blocks(coupling_interval.REPORT.read_text(), note) == {"ci-rule", "ci-lag"}
    assert changed_blocks(SPEED_ACCURACY.read_text(), overview) == {"speed-coupling-rule", "speed-coupling-lag",
                                                                     SUMMARY}
    new = blocks(overview)
    assert new["speed-coupling-rule"].startswith("* **W ≤ 0.1 τ_p for ≤ 1 % rms error in v(t)** in both scenes")
    assert summary_row(new[SUMMARY], "coupling interval")[2].startswith("window ≤ 0.1 τ_p → ≤ 1 % rms in v(t)")
    assert summary_row(blocks(SPEED_ACCURACY.read_text())[SUMMARY], "coupling interval")[2].startswith(
        "window ≤ 0.2 τ_p → ≤ 1 % rms in v(t)")


def test_speed_accuracy_a_speed_up_lands_in_the_table_findings_and_summary(tmp_path: Path) -> None:
    def edit(data: dict[str, Any]) -> None:
        data["scenes"][0]["speedup"] = 999.0  # theta 0.2, e 0.9

    _, overview = render_copies(tmp_path, resolved_dem, changed_results(tmp_path, "resolved_dem", edit))
    assert changed_blocks(SPEED_ACCURACY.read_text(), overview) == {"speed-resolved", "speed-resolved-findings",
                                                                     SUMMARY}
    new = blocks(overview)
    first = next(x for x in new["speed-resolved"].splitlines() if x.startswith("| 0.2 | 0.9 | 15.0 |"))
    assert first.split("|")[6].strip() == "999"
    assert "–999× faster at θ = 0.2" in new["speed-resolved-findings"]
    assert summary_row(new[SUMMARY], "BGK instead of resolved contacts")[1].startswith(
        "91–999× at equal physical time")


def test_speed_accuracy_an_exchange_cost_lands_in_the_summary(tmp_path: Path) -> None:
    folder = tmp_path / "results"
    folder.mkdir()
    for _, name in coupling_cost.RENDERED:
        if (COMMITTED / name).exists():
            (folder / name).write_text((COMMITTED / name).read_text())
    divided = json.loads((folder / "coupling_cost_divided.json").read_text())
    divided["ratio"] = 25.2
    (folder / "coupling_cost_divided.json").write_text(json.dumps(divided))

    overview = render_overview(tmp_path, lambda path: coupling_cost.render(path, folder))
    assert changed_blocks(SPEED_ACCURACY.read_text(), overview) == {"coupling-cost", SUMMARY}
    new = blocks(overview)
    assert table_cell(new["coupling-cost"], "divided", 3) == "25.2"
    assert summary_row(new[SUMMARY], "coupling interval")[1].startswith(
        "fewer exchanges: one costs 15–25 contact-free DEM steps (wall; ")
