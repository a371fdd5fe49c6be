"""Conservation of species mass, momentum and film enthalpy (Eqs. 22-25 for
the discrete update) in random closed scenes, on 1 and 2 ranks."""

import numpy as np
import pytest
from conftest import run_scene

from bgkcfd import ParcelScene

FIX = ("grid 6 5 4 solid_density 2500 species 2 water 1000 ethanol 800 "
       "thermal cp 4180 2440")


def random_scene(seed: int) -> ParcelScene:
    rng = np.random.default_rng(seed)
    # 3000 parcels in a 1 cm box: theta_p ~ 0.1 per cell, tau_u ~ 10 ms, so the
    # run relaxes part of the way (finite Delta t / tau, not instant equilibrium)
    return ParcelScene.random(rng, n=3000, box=0.01, nspecies=2, thermal=True, max_count=20)


def assert_conserved(g: dict, rtol: float = 1e-13) -> None:
    for name in ("film", "mass", "enthalpy"):
        values = np.atleast_2d(g[name].T).T
        drift = np.abs(values - values[0]).max(axis=0) / np.abs(values[0])
        assert (drift < rtol).all(), f"{name} drifts by {drift} (relative)"
    momentum = g["momentum"]
    scale = (g["mass"][0] * 1.0)  # |u| ~ 1 m/s
    drift = np.abs(momentum - momentum[0]).max() / scale
    assert drift < rtol, f"momentum drifts by {drift} of M_tot * 1 m/s"
    # the run relaxed part of the way: energy fell, but not to zero
    assert 1e-3 * g["fluct"][0] < g["fluct"][-1] < 0.9 * g["fluct"][0]


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_conservation_random_scene(tmp_path, nprocs):
    run = run_scene(tmp_path, random_scene(1), FIX, steps=300, dt=2e-5, integrate=True,
                    thermo_every=10, nprocs=nprocs)
    g = run.globals()
    assert_conserved(g)
    assert g["sigma"][-1] < g["sigma"][0]
    assert np.isfinite(np.concatenate([np.ravel(v) for v in g.values()])).all()
