"""The default case runs from its folder through the CLI and writes its results into output/results."""

import json
import shutil
from pathlib import Path

import numpy as np

from bgkcfd.cli import main

CASE = Path(__file__).resolve().parents[1] / "cases" / "relaxation-box"


def test_relaxation_box_quick(tmp_path, capsys):
    case = tmp_path / "relaxation-box"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    assert main(["run-case", str(case), "--quick"]) == 0
    results = json.loads((case / "output" / "results" / "results.json").read_text())
    assert (case / "output" / "results" / "relaxation.png").stat().st_size > 10_000
    assert list((case / "output").glob("model_cells_*.vtk"))
    for name, v in results["variants"].items():
        k, sigma = np.array(v["k"]), np.array(v["sigma_hat"])
        assert (np.diff(k) < 0).all(), name  # transport cannot undo the collisional decay here
        assert sigma[-1] < sigma[0]
        assert v["mass_drift"] < 1e-13 and v["film_mass_drift"] < 1e-13 and v["momentum_drift"] < 1e-13
    fixed = results["variants"]["fixed"]
    assert abs(fixed["sigma_rate"] / fixed["sigma_rate_expected"] - 1) < 0.05
    assert abs(fixed["k_rate"] / fixed["k_rate_expected"] - 1) < 0.05
    assert "relaxation-box done" in capsys.readouterr().out


def test_cli_rejects_a_folder_without_case(tmp_path, capsys):
    assert main(["run-case", str(tmp_path)]) == 2
    assert "not a case folder" in capsys.readouterr().err
