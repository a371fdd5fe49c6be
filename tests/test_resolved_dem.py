"""Resolved DEM with liquid transfer vs fix bgk/collision: a tiny scene through the benchmark.

Real runs of both (Hertz + washino/capillary/viscous, and parcels without
contacts), about 30 s: liquid conservation, decay of the spread, the measure
computed from dumps against the fix's own global values, the fit.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from bgkcfd.benchmarks import resolved_dem

TINY = {"side": 6, "t_end": 0.01, "fractions": (0.4,), "restitutions": (0.9,), "cells": 2, "iters": 4}


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return resolved_dem


@pytest.fixture(scope="module")
def scene_result(bench: ModuleType) -> dict:
    return bench.run_scene(0.4, 0.9, TINY)


def test_scene_has_the_given_size_and_solid_fraction_half_wet_at_rest(bench: ModuleType) -> None:
    scene = bench.make_scene(np.random.default_rng(1), side=6, solid_fraction=0.3)
    theta = scene.n * bench.VOLUME / scene.box_hi[0] ** 3
    assert scene.n == 216 and abs(theta - 0.3) < 1e-12
    assert (scene.film_mass[:, 0] > 0).sum() == 108  # exactly half wet
    assert np.abs(scene.velocities.mean(axis=0)).max() < 1e-12


def test_both_runs_conserve_liquid(scene_result: dict) -> None:
    # at solid fraction 0.4 the lattice starts with bridges across the periodic boundary:
    # without the benchmark's at-rest step LIGGGHTS loses 7e-4 of the liquid in step 1
    assert scene_result["liquid_drift"]["dem"] < 1e-12
    assert scene_result["liquid_drift"]["bgk"] < 1e-12


def test_spread_and_energy_decrease_in_both(scene_result: dict) -> None:
    for run in ("dem", "bgk"):
        assert scene_result["sigma_final_over_initial"][run] < 0.95, run
        assert scene_result["k_final_over_initial"][run] < 0.5, run
    # same scene: both start from the same spread (film adds mass only in the model: k within 1 %)
    dem, bgk = scene_result["dem"], scene_result["bgk_fitted"]
    assert dem["sigma_hat"][0] == pytest.approx(bgk["sigma_hat"][0], rel=1e-12)
    assert dem["k"][0] == pytest.approx(bgk["k"][0], rel=1e-2)


def test_dump_measure_equals_the_fix_values(scene_result: dict) -> None:
    assert scene_result["dump_vs_fix_rel"]["sigma_hat"] < 1e-10
    assert scene_result["dump_vs_fix_rel"]["k"] < 1e-10


def test_fit_is_finite_positive_and_beats_the_defaults(scene_result: dict) -> None:
    fit = scene_result["fit"]
    for name in ("K_u_plus_K_t", "K_t", "K_u"):
        assert math.isfinite(fit[name]) and fit[name] > 0, name
    assert fit["R"] > 1
    assert fit["k_misfit"] < scene_result["default_misfit"]["k"]
    assert fit["sigma_misfit"] < scene_result["default_misfit"]["sigma_hat"]
    assert scene_result["speedup"] > 0 and scene_result["speedup_same_dt"] > 0


def test_pictures_are_written(bench: ModuleType, scene_result: dict, tmp_path: Path) -> None:
    result = {"scenes": [scene_result], "mode": TINY}
    bench.plot_curves(result, tmp_path / "curves.png")
    bench.plot_constants(result, tmp_path / "constants.png")
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert (tmp_path / "constants.png").stat().st_size > 10_000
