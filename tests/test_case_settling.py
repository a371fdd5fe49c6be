"""cases/settling through `bgkcfd run-case`: LIGGGHTS + bgkParcelFoam, two-way,
real sockets. Terminal velocities of the drag laws within 1 %."""

import json
import shutil
from pathlib import Path

import pytest

from bgkcfd.cli import main

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "settling"


def test_settling_reaches_terminal_velocity(tmp_path):
    case = tmp_path / "settling"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    assert main(["run-case", str(case)]) == 0
    res = json.loads((case / "output" / "results" / "results.json").read_text())
    assert (case / "output" / "results" / "settling.png").stat().st_size > 10_000
    assert set(res["variants"]) == {"stokes", "finite-re", "cloud"}
    for name, v in res["variants"].items():
        assert v["max_abs_relative_error"] < 0.01, name
    assert abs(res["variants"]["stokes"]["stokes_relative_error"]) < 0.01
    assert res["variants"]["stokes"]["reynolds"] < 1e-2
    assert 5 < res["variants"]["finite-re"]["reynolds"] < 50
    for name in res["variants"]:
        assert (case / "output" / name / "cfd" / "log.bgkParcelFoam").exists()
        assert (case / "output" / name / "dem" / "log.liggghts").exists()
