"""Running a benchmark leaves the tracked files alone; only --write-results writes the committed results.

One real run of the cheapest benchmark (fix_cost on 1000 parcels, 10 steps per run: a few seconds of
LIGGGHTS) without --write-results, and the places the shared output choice gives for the other forms.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bgkcfd.benchmarks._outputs import COMMITTED, OUTPUT, given_arguments, results_target

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ["accuracy_knobs", "cell_exchange_cost", "coupled_speed", "coupling_cost", "coupling_interval",
              "dense_feed", "fix_cost", "mppic_damping", "mppic_side_by_side", "packing_gradient", "packing_stability",
              "parallel_cost", "resolved_dem"]
FIX_COST_SMALL = ["--parcels", "1000", "--steps", "10", "--repeat", "1"]


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout


def tracked_state() -> tuple[str, dict[str, str]]:
    """``git status --porcelain`` of validation/ (untracked files listed one by one) and the SHA-256 of
    every tracked file there: a status alone does not change when an already modified file changes again."""
    status = git("status", "--porcelain", "--untracked-files=all", "--", "validation/")
    files = git("ls-files", "-z", "--", "validation/").split("\0")
    digests = {f: hashlib.sha256((ROOT / f).read_bytes()).hexdigest() for f in files if f and (ROOT / f).is_file()}
    return status, digests


@pytest.fixture
def fix_cost_output() -> Iterator[list[Path]]:
    """The default output files of fix_cost, absent at the start; an earlier run's files are put back after."""
    files = [OUTPUT / "fix_cost.json", OUTPUT / "fix_cost.png"]
    earlier = {f: f.read_bytes() for f in files if f.exists()}
    for f in files:
        f.unlink(missing_ok=True)
    yield files
    for f in files:
        if f in earlier:
            f.write_bytes(earlier[f])
        else:
            f.unlink(missing_ok=True)


def test_a_benchmark_run_without_write_results_changes_no_tracked_file(fix_cost_output):
    before = tracked_state()
    subprocess.run([sys.executable, "validation/benchmarks/fix_cost.py", *FIX_COST_SMALL], cwd=ROOT, check=True,
                   capture_output=True, text=True, timeout=600)
    assert tracked_state() == before
    json_file, png_file = fix_cost_output
    assert json_file.is_file() and png_file.stat().st_size > 10_000
    # ignored by git: check-ignore names each ignored path (and exits 1 when none is)
    assert git("check-ignore", str(json_file), str(png_file)).split() == [str(json_file), str(png_file)]
    result = json.loads(json_file.read_text())
    assert result["command"].startswith("python validation/benchmarks/fix_cost.py --parcels 1000 --steps 10 ")
    assert "--write-results" not in result["command"]
    assert result["runs"][0]["parcels"] == 1000


def test_write_results_targets_the_committed_files():
    committed = results_target("fix_cost", write_results=True)
    assert committed.committed
    assert committed.file(".json") == ROOT / "validation" / "benchmarks" / "fix_cost.json"
    git("ls-files", "--error-unmatch", str(committed.file(".json")), str(committed.file(".png")))
    assert committed.command("fix_cost", FIX_COST_SMALL).endswith(" --repeat 1 --write-results")
    single = results_target("mppic_damping.json", write_results=True)
    assert single.file("") == COMMITTED / "mppic_damping.json"

    default = results_target("fix_cost")
    assert not default.committed and default.prefix == OUTPUT / "fix_cost"
    assert "--write-results" not in default.command("fix_cost", FIX_COST_SMALL)


def test_out_is_taken_as_given_and_never_renders(tmp_path):
    explicit = results_target("coupled_speed", out=COMMITTED / "coupled_speed")
    assert explicit.prefix == COMMITTED / "coupled_speed" and not explicit.committed
    assert results_target("resolved_dem", out=tmp_path / "r").file("_curves.png") == tmp_path / "r_curves.png"
    with pytest.raises(ValueError, match="--write-results"):
        results_target("fix_cost", write_results=True, out=tmp_path / "f")


def test_the_recorded_command_leaves_out_the_output_options():
    argv = ["--before", "CHECKOUT", "CACHE", "--out", "x/speed", "--write-results", "--scenes", "bed", "--out=y"]
    assert given_arguments(argv) == ["--before", "CHECKOUT", "CACHE", "--scenes", "bed"]
    assert given_arguments(["--write", "--o", "z", "--attribute"]) == ["--attribute"]


@pytest.mark.parametrize("name", BENCHMARKS)
def test_every_benchmark_takes_write_results_or_out(name):
    """argparse refuses both at once before anything runs: the benchmark uses the shared options."""
    run = subprocess.run([sys.executable, f"validation/benchmarks/{name}.py", "--write-results", "--out", "x"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "argument --out: not allowed with argument --write-results" in run.stderr


def test_run_all_passes_write_results_only_to_full_runs():
    run = subprocess.run([sys.executable, "validation/benchmarks/run_all.py", "--quick", "--write-results"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--write-results with --quick" in run.stderr
    helped = subprocess.run([sys.executable, "validation/benchmarks/run_all.py", "--help"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120, check=True).stdout
    assert "--write-results" in helped and "ignored by git" in helped


def test_committed_fix_cost_block_is_what_the_results_render(tmp_path):
    """The fix-cost table of validation/speed-accuracy.md is the committed fix_cost.json rendered (no
    drift), and a changed median changes it."""
    from bgkcfd.benchmarks import fix_cost

    copy = tmp_path / "speed-accuracy.md"
    copy.write_text(fix_cost.REPORT.read_text())
    fix_cost.render(copy)
    assert copy.read_text() == fix_cost.REPORT.read_text()
    data = json.loads((COMMITTED / "fix_cost.json").read_text())
    data["runs"][0]["fix_ns"]["dry"]["median"] = 987.6
    changed = tmp_path / "fix_cost.json"
    changed.write_text(json.dumps(data))
    fix_cost.render(copy, changed)
    assert "| 987.6 (" in copy.read_text()


def test_fix_against_damping_is_rendered_from_both_results(tmp_path):
    """The fix-vs-damping paragraph of validation/speed-accuracy.md comes from mppic_damping.json and
    fix_cost.json: a changed damping cost changes the number and the ratio."""
    from bgkcfd.benchmarks import fix_cost

    copy = tmp_path / "speed-accuracy.md"
    copy.write_text(fix_cost.REPORT.read_text())
    fix = json.loads((COMMITTED / "fix_cost.json").read_text())
    damping = json.loads((COMMITTED / "mppic_damping.json").read_text())
    one = min(fix["runs"], key=lambda r: abs(r["parcels"] - 1e5))["fix_ns"]["one species"]["median"]
    damping["added_ns_per_parcel_step"]["relaxation"]["step_cpu_ns"]["mean"] = 100 * one
    changed = tmp_path / "mppic_damping.json"
    changed.write_text(json.dumps(damping))
    fix_cost.render_damping(copy, fix, changed)
    assert f"**{100 * one:.0f} ns per parcel-step**" in copy.read_text() and "**100× less**" in copy.read_text()


def test_run_all_refuses_to_rewrite_coupled_speed_without_the_older_build():
    """coupled_speed's committed results compare an older build: a full --write-results run needs --before."""
    run = subprocess.run([sys.executable, "validation/benchmarks/run_all.py", "--write-results"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "--write-results without --before CHECKOUT CACHE" in run.stderr, run.stderr
