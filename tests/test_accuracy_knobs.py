"""validation/benchmarks/accuracy_knobs.py on tiny scenes: errors fall toward the reference.

Real LIGGGHTS runs (a few hundred to a few thousand parcels, <= 7000 steps);
each check would fail if the knob did not move the result toward the
converged reference of the same model.
"""

from __future__ import annotations

import json

import pytest

from bgkcfd.benchmarks import accuracy_knobs as ak


def _errors(knob: dict, name: str) -> list[float]:
    return [ak.shown_errors(knob, row)[name] for row in knob["rows"]]


@pytest.fixture(scope="module")
def knobs() -> list[dict]:
    stream = ak.stream_setting(0.01)
    every = ak.every_knob(stream, n=600, ratios=[0.01, 1.0, 100.0])
    ppc = ak.ppc_knob(ak.box_setting(0.02), ppc=[2, 32], ref_ppc=125, dt=2e-5, parcel_budget=512, max_seeds=4)
    grid = ak.grid_knob(stream, nx=[3, 24], ref_nx=48, ppc=25, dt=1e-5, parcel_budget=1200, max_seeds=4)
    out = [every, ppc, grid]
    for knob in out:
        ak.add_rules(knob)
    return out


def test_every_error_grows_with_the_collision_interval(knobs):
    every = knobs[0]
    ratios = [r["dt_coll_over_tau_coll"] for r in every["rows"]]
    assert ratios == pytest.approx([0.01, 1.0, 100.0], rel=0.02)
    for name in ("sigma(t)", "k(t)", "u_eq", "u_rms", "phi"):
        e = _errors(every, name)
        assert e[0] < e[1] < e[2], (name, e)
    assert _errors(every, "k(t)")[0] < 0.01 < _errors(every, "k(t)")[2]
    # the 1 % rule for k lies between the first and the last interval tested
    assert every["rules"]["k(t)"]["0.01"]["tested"] == pytest.approx(ratios[0])
    assert ratios[0] < every["rules"]["k(t)"]["0.01"]["crossing"] < ratios[2]


def test_parcels_per_cell_noise_falls_with_more_parcels(knobs):
    ppc = knobs[1]
    assert [r["parcels_per_cell"] for r in ppc["rows"]] == [2, 32]
    assert ppc["rows"][0]["seeds"] == 4 and ppc["rows"][1]["seeds"] == 1
    for name in ("sigma(t)", "k(t)", "u_eq", "u_rms", "1/tau_coll"):
        few, many = _errors(ppc, name)
        assert many < 0.5 * few, (name, few, many)


def test_finer_grid_approaches_the_fine_reference(knobs):
    grid = knobs[2]
    for name in ("sigma(t)", "u_eq", "phi"):
        coarse, fine = _errors(grid, name)
        assert fine < coarse, (name, coarse, fine)


def test_results_and_plots_are_written(knobs, tmp_path):
    result = ak.write_results(knobs, tmp_path / "acc", quick=True, wall_seconds=1.0)
    saved = json.loads((tmp_path / "acc.json").read_text())
    assert saved["command"] == "python validation/benchmarks/accuracy_knobs.py --quick"
    assert saved["machine"]["cpu"] and saved["knobs"][0]["rows"][0]["loop_seconds"] > 0
    assert result["knobs"][1]["rules"]["u_rms"]["0.1"]["tested"] in (32.0, None)
    for suffix in ("every", "ppc", "grid"):
        assert (tmp_path / f"acc_{suffix}.png").stat().st_size > 10_000
