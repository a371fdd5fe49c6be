"""The command line: one set of options for every built-in case, help on every entry point, `bgkcfd list`,
the version, errors naming what is missing, and runs that leave the committed results alone (folders that are not
built-in cases and `bgkcfd new-case`: tests/test_new_case.py).

The runs are real (the relaxation box through liggghts-bgk, seconds); the refused options are refused before
anything runs, which the tests check by the folder being left as it was.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import bgkcfd
from bgkcfd.cases import BUILTIN, driver
from bgkcfd.cli import _resolve_case, main

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"


def _digests(folder: Path) -> dict[str, str]:
    """Content hash of every file below ``folder``, by relative path."""
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file()}


def test_version_is_the_package_metadata(capsys: pytest.CaptureFixture[str]) -> None:
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert bgkcfd.__version__ == version
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"bgkcfd {version}"


def test_python_m_bgkcfd_is_the_bgkcfd_command() -> None:
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    out = subprocess.run([sys.executable, "-m", "bgkcfd", "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"bgkcfd {version}", out.stderr
    listed = subprocess.run([sys.executable, "-m", "bgkcfd", "list"], capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0 and "relaxation-box" in listed.stdout, listed.stderr


def test_list_names_every_builtin_case_folder(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    folders = sorted(p.name for p in CASES.iterdir() if p.is_dir())
    assert sorted(BUILTIN) == folders
    for name in folders:
        line = next(ln for ln in out.splitlines() if ln.split()[:1] == [name])
        assert driver(name).CASE.summary in line
        assert "variants: " + ", ".join(driver(name).CASE.variants) in out


@pytest.mark.parametrize("args", [["--help"], ["list", "--help"], ["run-case", "--help"], ["run-coupled", "--help"],
                                  ["new-case", "--help"]])
def test_every_bgkcfd_command_has_help(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(args)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: bgkcfd")
    if args[0] == "run-case":
        for option in ("--variant", "--dem-ranks", "--cfd-ranks", "--restart", "--analyse-only", "--quiet",
                       "--write-results", "--quick"):
            assert option in out, option
        assert "coupled.toml" in out and "in.* file" in out
    if args[0] == "new-case":
        for option in ("--from", "--variant", "--cases", "--quick"):
            assert option in out, option
        for name in BUILTIN:
            assert name in out, name


@pytest.mark.parametrize("module", sorted(BUILTIN.values()))
def test_every_case_module_prints_help(module: str) -> None:
    out = subprocess.run([sys.executable, "-m", f"bgkcfd.cases.{module}", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: python -m bgkcfd.cases.{module}")
    for option in ("--variant", "--dem-ranks", "--restart", "--analyse-only", "--write-results"):
        assert option in out.stdout, option


def test_missing_folder_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "settling"
    assert main(["run-case", str(missing)]) == 2
    assert f"{missing} does not exist" in capsys.readouterr().err
    assert main(["run-coupled", str(missing)]) == 1
    assert f"{missing} does not exist" in capsys.readouterr().err


def test_missing_case_file_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = tmp_path / "settling"
    shutil.copytree(CASES / "settling", case, ignore=shutil.ignore_patterns("output", "results"))
    (case / "dem" / "in.dem").unlink()
    assert main(["run-case", str(case)]) == 2
    assert f"{case / 'dem' / 'in.dem'} does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["channel-injection", "fluidized-bed"])
def test_copy_with_changed_scene_is_refused_not_run_with_the_builtin_scene(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str) -> None:
    """A copy of a built-in case folder keeps its name and so runs the built-in driver, which reads the scene
    from the built-in case: a changed value in the copy's scene.toml is refused, naming the file, before anything
    runs (the run would otherwise ignore it without a word). A changed comment is no change."""
    folder = tmp_path / case
    shutil.copytree(CASES / case, folder, ignore=shutil.ignore_patterns("output", "results"))
    scene = folder / "scene.toml"
    scene.write_text("# a comment of the user's\n" + scene.read_text())
    assert _resolve_case(folder, None) == case
    text = scene.read_text()
    changed, n = re.subn(r"(?m)^(\w+\s*=\s*)([0-9.]+(?:e-?\d+)?)\b", lambda m: f"{m[1]}{float(m[2]) * 2!r}", text,
                         count=1)
    assert n == 1
    scene.write_text(changed)
    before = _digests(folder)
    assert main(["run-case", str(folder)]) == 2
    err = capsys.readouterr().err
    assert f"{scene}: values differ from {CASES / case / 'scene.toml'}" in err and "bgkcfd new-case" in err
    assert _digests(folder) == before


def test_folder_of_another_name_runs_as_it_is_without_the_drivers_options(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A copy of the relaxation box under another name is a DEM-only folder (its in.relaxation-box), not the
    built-in case: the driver's options are refused, naming them, before anything runs (tests/test_new_case.py
    runs such folders)."""
    case = tmp_path / "mybox"
    shutil.copytree(CASES / "relaxation-box", case, ignore=shutil.ignore_patterns("output", "results"))
    before = _digests(case)
    assert main(["run-case", str(case), "--variant", "fixed"]) == 2
    err = capsys.readouterr().err
    assert f"{case}: --variant fixed: a folder that is not a built-in case takes only --dem-ranks" in err
    assert _digests(case) == before


@pytest.mark.parametrize("case, args, message", [
    ("relaxation-box", ["--restart"], "--restart: two LIGGGHTS runs of seconds without checkpoints"),
    ("relaxation-box", ["--cfd-ranks", "2"], "--cfd-ranks 2: this case has no CFD side"),
    ("relaxation-box", ["--variant", "Eq13"], "--variant Eq13: expected one of model, fixed"),
    ("settling", ["--cases", "1"], "--cases: only channel-injection has Table 1 cases"),
    ("settling", ["--analyse-only"], "does not exist: nothing to analyse (run the case first)"),
    ("channel-injection", ["--grid", "coarse", "fine"], "this case runs one variant at a time"),
    ("channel-injection", ["--cases", "6"], "--cases 6: expected Table 1 cases 1, 2, 3, 4, 5"),
    ("channel-injection", ["--restart", "--cases", "1"], "coarse-case1 does not exist: nothing to continue"),
    ("fluidized-bed", ["--tests", "L2"], "--tests L2: expected L1 or L3"),
    ("fluidized-bed", ["--tests", "L1", "--startup-only"], "--tests L1 and --startup-only: expected one of them"),
    ("gas-fluidized-bed", ["--restart"], "--restart: its DEM pours the bed alone before the coupling starts"),
    ("gas-fluidized-bed", ["--variant", "parallel", "--dem-ranks", "1", "--cfd-ranks", "1"],
     "the parallel variant compares the serial run with more ranks"),
])
def test_options_a_case_does_not_take_are_refused_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, args: list[str], message: str) -> None:
    folder = tmp_path / case
    shutil.copytree(CASES / case, folder, ignore=shutil.ignore_patterns("output"))
    before = _digests(folder)
    assert main(["run-case", str(folder), *args]) == 2
    assert message in capsys.readouterr().err
    assert _digests(folder) == before
    assert not (folder / "output" / "results").exists()


def test_run_leaves_the_committed_results_alone_unless_told(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    """The relaxation box (a copy with its committed results): a run writes into output/ only; --analyse-only
    reads the logs again without running; --write-results replaces the committed results."""
    case = tmp_path / "relaxation-box"
    shutil.copytree(CASES / "relaxation-box", case, ignore=shutil.ignore_patterns("output"))
    committed = _digests(case / "results")
    assert main(["run-case", str(case), "--quick", "--variant", "fixed"]) == 0
    out, err = capsys.readouterr()
    assert _digests(case / "results") == committed
    assert f"results in {case / 'output' / 'results'}" in out
    assert "[relaxation-box fixed] step 2000/2000" in err and "step 0/2000" in err
    res = json.loads((case / "output" / "results" / "results.json").read_text())
    assert list(res["variants"]) == ["fixed"] and res["steps"] == 2000
    assert res["command"] == "bgkcfd run-case cases/relaxation-box --quick --variant fixed"
    assert (case / "output" / "results" / "relaxation.png").stat().st_size > 10_000
    # the same numbers from the logs, without a run (the log is not rewritten)
    log = case / "output" / "log.fixed"
    stamp = log.stat().st_mtime_ns
    assert main(["run-case", str(case), "--quick", "--variant", "fixed", "--analyse-only", "--quiet"]) == 0
    again = json.loads((case / "output" / "results" / "results.json").read_text())
    assert log.stat().st_mtime_ns == stamp and "step" not in capsys.readouterr().err
    assert again["variants"]["fixed"]["k"] == res["variants"]["fixed"]["k"]
    assert again["variants"]["fixed"]["wall_seconds"] == res["variants"]["fixed"]["wall_seconds"]
    assert _digests(case / "results") == committed
    # told to: the committed results are replaced
    assert main(["run-case", str(case), "--quick", "--quiet", "--write-results"]) == 0
    written = json.loads((case / "results" / "results.json").read_text())
    assert written["command"] == "bgkcfd run-case cases/relaxation-box --quick --quiet --write-results"
    assert sorted(written["variants"]) == ["fixed", "model"]
    assert _digests(case / "results") != committed


@pytest.mark.mpi
def test_case_module_is_run_case_for_a_folder_of_any_name(tmp_path: Path) -> None:
    """``python -m bgkcfd.cases.relaxation_box DIR``: the same run as ``bgkcfd run-case``, the module names the
    case."""
    case = tmp_path / "my-box"
    shutil.copytree(CASES / "relaxation-box", case, ignore=shutil.ignore_patterns("output", "results"))
    out = subprocess.run([sys.executable, "-m", "bgkcfd.cases.relaxation_box", str(case), "--quick", "--quiet",
                          "--variant", "model", "--dem-ranks", "2"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads((case / "output" / "results" / "results.json").read_text())
    assert res["ranks"] == 2 and list(res["variants"]) == ["model"]
    assert res["variants"]["model"]["mass_drift"] < 1e-13
    assert not (case / "results").exists()
