"""The provenance of a results file: "dirty" means the code or inputs differ from the commit, not the results
and reports that a chain of runs writes as it goes."""

import subprocess
from pathlib import Path

from bgkcfd._machine import RESULT_PATHS


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


def test_results_and_reports_do_not_make_a_checkout_dirty_code_does(tmp_path: Path) -> None:
    files = ("cases/box/results/run.json", "cases/box/dem/in.dem", "validation/channel.md",
             "validation/benchmarks/fix_cost.json", "validation/benchmarks/fix_cost.py", "validation/bgkcfd/cli.py")
    _git(tmp_path, "init", "-q")
    for f in files:
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / f).write_text("0\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "files")

    def dirty() -> bool:
        return bool(_git(tmp_path, "status", "--porcelain", "--untracked-files=no", "--", ".", *RESULT_PATHS))

    for f in files:
        (tmp_path / f).write_text("1\n")
        assert dirty() == (f in ("cases/box/dem/in.dem", "validation/benchmarks/fix_cost.py",
                                 "validation/bgkcfd/cli.py")), f
        _git(tmp_path, "checkout", "-q", "--", f)


def _results_files() -> list[Path]:
    repo = Path(__file__).resolve().parents[1]
    listed = _git(repo, "ls-files", "--", "validation/benchmarks/*.json", "cases/*/results/*.json",
                  "cases/*/results/**/*.json").split()
    return [repo / f for f in listed]


def test_every_committed_results_file_names_its_commit_command_and_machine() -> None:
    import json
    import re

    files = _results_files()
    assert len(files) > 30
    unnamed = []
    for path in files:
        data = json.loads(path.read_text())
        if not (isinstance(data, dict) and re.fullmatch(r"[0-9a-f]{40}", str(data.get("commit", "")))
                and data.get("command") and data.get("machine")):
            unnamed.append(path.name)
    assert unnamed == []
