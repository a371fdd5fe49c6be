"""validation/benchmarks/parallel_cost.py: interleaved fix and integrator runs on 1 and 2 ranks, medians
over the rounds, and the report's table rendered from the results file (real LIGGGHTS, a small scene)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bgkcfd.benchmarks import parallel_cost as pc

pytestmark = pytest.mark.mpi
ROOT = Path(__file__).resolve().parents[1]


def test_rounds_give_medians_and_the_table_is_rendered_from_them(tmp_path: Path) -> None:
    out = tmp_path / "pc"
    subprocess.run([sys.executable, "validation/benchmarks/parallel_cost.py", "--parcels", "8000", "--steps", "10",
                    "--rounds", "2", "--repeat", "2", "--out", str(out)], cwd=ROOT, check=True, capture_output=True,
                   text=True, timeout=600)
    results = json.loads(out.with_suffix(".json").read_text())
    assert results["command"] == ("python validation/benchmarks/parallel_cost.py --parcels 8000 --steps 10 "
                                  "--rounds 2 --repeat 2")
    runs = results["runs"]
    assert sorted((r["grid"], r["ranks"]) for r in runs) == [(7, 1), (7, 2), (16, 1), (16, 2)]
    for r in runs:
        assert r["rounds"] == 4 and r["parcels"] == 8000  # 2 processes of 2 fix runs each
        for key in ("integrator_ns", "fix_ns"):  # a fix cost is a difference of loop times: any sign on a busy machine
            s = r[key]
            assert s["min"] <= s["q25"] <= s["median"] <= s["q75"] <= s["max"]
        assert r["integrator_ns"]["min"] > 0
        if r["ranks"] == 1:
            assert r["exchange_cells_per_step"] == 0
            assert r["exchange_share_of_fix"] is None or r["exchange_share_of_fix"]["max"] == 0
        else:
            one = next(x for x in runs if x["ranks"] == 1 and x["grid"] == r["grid"])
            assert r["fix_parallel_efficiency"] == pytest.approx(one["fix_ns"]["median"] / (2 * r["fix_ns"]["median"]))
            assert r["exchange_cells_per_step"] > 0  # the cells cut by the boundary between the two slabs
    report = tmp_path / "report.md"
    report.write_text("before\n<!-- begin parallel-cost -->\n<!-- end parallel-cost -->\nafter\n")
    pc.render(report, out.with_suffix(".json"))
    text = report.read_text()
    two = next(r for r in runs if r["ranks"] == 2 and r["grid"] == 16)
    assert f"| 16³ = 4,096 | 2 |" in text and f"{two['fix_ns']['median']:.1f} (" in text
    assert "medians over 4 rounds" in text and text.startswith("before\n") and text.endswith("after\n")
