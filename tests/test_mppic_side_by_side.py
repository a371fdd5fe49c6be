"""validation/benchmarks/mppic_side_by_side.py: the quick variant for real, and its errors by name.

One real run of ``--quick`` (the quick variant of cases/fluidized-bed, 5 x 5 x 16 cells, 4800 parcels,
0.4 s: MPPICFoam, then LIGGGHTS + bgkParcelFoam), under a minute on 2 cores; the error paths run
MPPICFoam on a broken case (a second or two) or stop at the option check.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bgkcfd.benchmarks import mppic_side_by_side as sbs

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = "validation/benchmarks/mppic_side_by_side.py"


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, str]:
    prefix = tmp_path_factory.mktemp("side-by-side") / "side"
    run = subprocess.run([sys.executable, SCRIPT, "--quick", "--out", str(prefix)], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    return json.loads(prefix.with_suffix(".json").read_text()), prefix, run.stdout


@pytest.mark.openfoam
@pytest.mark.slow
def test_both_codes_ran_the_same_scene(quick):
    results, _, stdout = quick
    assert [r["code"] for r in results["runs"]] == ["MPPICFoam", "ours", "ours-fast"]
    assert results["order"] == ["0-MPPICFoam", "0-ours", "0-ours-fast"]
    # each of our set-ups ran as it says: the case's defaults, and the boxOverlap kernel with lag 1
    assert results["runs"][1]["as_run"] == {"voidFractionModel": "divided", "lag": 0}
    assert results["runs"][2]["as_run"] == {"voidFractionModel": "boxOverlap", "lag": 1}
    parcels = results["scene"]["parcels"]
    assert parcels == 4800 and results["scene"]["cells"] == [5, 5, 16]
    for r in results["runs"]:
        assert r["parcels"] == parcels, r["code"]
        assert r["steps"] == 400, r["code"]            # 0.4 s of 1 ms steps on both sides
        assert r["wall_s_per_sim_s"] > 0 and r["run_cpu_s_per_sim_s"] > 0 and 0 < r["run_cpu_share"] < 2.5
        ph = r["physics"]
        # the bed's weight is carried by the gas: the time mean of the pressure drop is near it
        assert 0.5 < ph["dp_over_weight"]["mean"] < 1.5, (r["code"], ph["dp_over_weight"])
        assert 0.2 < ph["bed_height"]["mean"] < 0.5, (r["code"], ph["bed_height"])
        assert len(ph["series"]["t"]) == len(ph["series"]["dp_over_weight"]) > 100
    for ours in results["runs"][1:]:
        # the driver's own (plenum-probe) pressure drop agrees with the inlet-face one: gas only in the plenum
        assert ours["driver_analysis"]["dp_bed_over_weight"] == pytest.approx(
            ours["physics"]["dp_over_weight"]["mean"], abs=0.02), ours["code"]
    assert "(ours / MPPICFoam" in stdout and "(ours-fast / MPPICFoam" in stdout


@pytest.mark.openfoam
@pytest.mark.slow
def test_the_json_has_the_fields_and_the_picture_is_written(quick):
    results, prefix, _ = quick
    for key in ("command", "commit", "machine", "load_average", "load_average_after", "scene", "settings", "span",
                "summary", "measures", "benchmark_wall_s"):
        assert key in results, key
    assert results["command"] == f"python {SCRIPT} --quick"
    assert results["machine"]["cores"] >= 1 and results["span"] == [0.2, 0.4]
    s = results["summary"]
    for code in sbs.CODES:
        for key in ("wall_s_per_sim_s", "run_cpu_s_per_sim_s", "dp_over_weight_mean", "dp_over_weight_std",
                    "bed_height_mean"):
            assert s[code][key]["n"] == 1, (code, key)
    assert s["wall_ratio_ours_over_mppicfoam"] == pytest.approx(
        s["ours"]["wall_s_per_sim_s"]["mean"] / s["MPPICFoam"]["wall_s_per_sim_s"]["mean"])
    for code in ("ours", "ours-fast"):
        assert s["ratios"][code]["wall"] == pytest.approx(
            s[code]["wall_s_per_sim_s"]["mean"] / s["MPPICFoam"]["wall_s_per_sim_s"]["mean"])
        assert results["settings"][code]["void_fraction"]["model"] == sbs.OURS[code]["kernel"]
    assert results["settings"]["MPPICFoam"]["packingModel"] == "implicit"
    assert results["settings"]["MPPICFoam"]["dampingModel"] == "relaxation"
    assert prefix.with_suffix(".png").stat().st_size > 20_000


@pytest.mark.openfoam
@pytest.mark.slow
def test_the_report_block_is_rendered_from_the_results(quick, tmp_path):
    results, _, _ = quick
    report = tmp_path / "report.md"
    report.write_text("# r\n<!-- begin mppic-side-by-side -->\nold\n<!-- end mppic-side-by-side -->\n")
    sbs.render(results, report)
    text = report.read_text()
    assert "old" not in text and results["command"] in text
    for code in ("ours", "ours-fast"):
        wall = results["summary"][code]["wall_s_per_sim_s"]["mean"]
        ratio = results["summary"]["ratios"][code]["wall"]
        assert f"**{wall:.0f}**" in text and f"**{ratio:.2f}×**" in text, code


@pytest.mark.openfoam
def test_mppicfoam_failing_is_reported_by_name(monkeypatch, capsys, tmp_path):
    write = sbs.write_mppic_case

    def broken(dst, *args, **kwargs):
        lay = write(dst, *args, **kwargs)
        props = dst / "constant" / "kinematicCloudProperties"
        props.write_text(props.read_text().replace("rho0", "rhoNought"))
        return lay

    def never(*args, **kwargs):
        raise AssertionError("ours ran after MPPICFoam failed")

    monkeypatch.setattr(sbs, "write_mppic_case", broken)
    monkeypatch.setattr(sbs, "write_ours_case", never)
    assert sbs.main(["--quick", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert "MPPICFoam (OpenFOAM v1912) failed" in err and "rho0" in err, err
    assert not (tmp_path / "x.json").exists()
    kept = re.search(r"run folders kept in (\S+)", err)
    assert kept and (Path(kept[1]) / "0-MPPICFoam" / "log.MPPICFoam").is_file()
    shutil.rmtree(kept[1])


@pytest.mark.parametrize("options, message", [
    (["--quick", "--sim-time", "0.25"], "--sim-time 0.25: expected at least 0.1 s after --warm-up"),
    (["--quick", "--mppic-dt", "2e-3"], "--mppic-dt 0.002"),
    (["--quick", "--repeats", "0"], "--repeats 0"),
    (["--quick", "--write-results"], "--quick with --write-results"),
    (["--packing", "none"], "argument --packing: invalid choice: 'none'"),
])
def test_a_bad_option_is_refused_by_name(options, message):
    run = subprocess.run([sys.executable, SCRIPT, *options], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and message in run.stderr, run.stderr
