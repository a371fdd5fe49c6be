"""validation/benchmarks/packing_stability.py: each fork of the bed's start-up changes the one setting its name
says, in the files the codes read, and a short real run on the quick grid records every fork's windows."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bgkcfd._coupled import load_case, read_control
from bgkcfd.benchmarks import packing_stability as ps
from bgkcfd.cases import fluidized_bed as fb

pytestmark = pytest.mark.openfoam
ROOT = Path(__file__).resolve().parents[1]


def _coefficient(run_dir: Path, key: str) -> float:
    text = (run_dir / "cfd" / "constant" / "couplingProperties").read_text()
    block = text[text.index("HarrisCrightonCoeffs"):]
    return float(re.search(rf"(?m)^\s*{key}\s+([^;]+);", block).group(1))


@pytest.mark.parametrize("name", list(ps.FORKS))
def test_each_fork_changes_its_setting_only(tmp_path: Path, name: str) -> None:
    variant = fb.VARIANTS["medium"]
    run_dir = tmp_path / "fork"
    fb._write_variant(ps.CASE, run_dir, dict(variant, startup=1.0, checkpoint=1.0), fb.U_L3, seed=1)
    settings = ps.apply_fork(run_dir, variant, ps.FORKS[name])
    change = ps.FORKS[name]
    case = load_case(run_dir)
    interval = round(fb.interval_of(variant) * change.get("interval", 1))
    assert case.interval == interval and case.lag == int(change.get("lag", variant.get("lag", 0)))
    assert float(read_control(run_dir / "cfd")["deltaT"]) == pytest.approx(interval * fb.DEM_DT, rel=1e-15)
    for key in ("eps", "pSolid", "maxAcceleration"):
        assert _coefficient(run_dir, key) == change.get(key, fb.PACKING[key])
        assert settings["packing"][key] == change.get(key, fb.PACKING[key])
    assert settings["window"] == pytest.approx(interval * fb.DEM_DT, rel=1e-15) and settings["lag"] == case.lag


def test_short_run_records_each_fork(tmp_path: Path) -> None:
    out = tmp_path / "ps"
    subprocess.run([sys.executable, "validation/benchmarks/packing_stability.py", "--variant", "quick", "--fork",
                    "0.2", "--span", "0.2", "--forks", "variant", "eps=0.03", "--out", str(out)],
                   cwd=ROOT, check=True, capture_output=True, text=True, timeout=900)
    results = json.loads(out.with_suffix(".json").read_text())
    assert results["command"].startswith("python validation/benchmarks/packing_stability.py --variant quick")
    forks = results["runs"]["forks"]
    assert list(forks) == ["variant", "eps=0.03"] and forks["eps=0.03"]["packing"]["eps"] == 0.03
    for fork in forks.values():
        assert fork["failed"] is None
        assert [w["from"] for w in fork["windows"]] == pytest.approx([0.2, 0.3])
        assert all(0.5 < w["dp_over_weight_mean"] < 1.5 for w in fork["windows"])
        assert all(w["max_diffusion_number"] > 0 for w in fork["windows"])
    assert out.with_suffix(".png").stat().st_size > 10_000
    # rendered into a report's block: one row per fork, its window and eps from the results
    report = tmp_path / "report.md"
    report.write_text("before\n<!-- begin packing-stability -->\n<!-- end packing-stability -->\nafter\n")
    ps.render(results, report)
    text = report.read_text()
    assert (f"| `variant` | 1 ms, lock step | {fb.PACKING['eps']:g} |" in text
            and "| `eps=0.03` | 1 ms, lock step | 0.03 |" in text)
    assert text.startswith("before\n") and text.endswith("after\n")
    assert "carries its weight to 0.4 s" in text


def test_a_lost_bed_is_dated() -> None:
    rows = [{"from": 1.0, "dp_over_weight_mean": 0.99}, {"from": 1.1, "dp_over_weight_mean": 1.08},
            {"from": 1.2, "dp_over_weight_mean": 0.62}, {"from": 1.3, "dp_over_weight_mean": 1.0}]
    assert ps.lost_at(rows) == 1.2
    assert ps.lost_at(rows[:2]) is None
