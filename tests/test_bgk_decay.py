"""Decay in a closed homogeneous cell with `tau fixed` (one cell, no transport).

What the discrete scheme does per step (derived in docs/model.md, section 7):

* film spread:  sigma_M^2(n+1) = (1 - beta_t)^2 sigma_M^2(n),  1 - beta_t = 1/(1 + dt/tau_t)
* dry parcels:  k(n+1) = beta_n^2 k(n),  beta_n = 1/(1 + dt/tau_u + dt/tau_t)
* wet parcels:  2 M_tot k(n+1) = beta_n^2 sum_p N_p (M_p^n)^2 / M_p^(n+1) |u_p^n - u_eq|^2

so as dt -> 0 the scheme decays k at 2 (1/tau_u + 1/tau_t) and sigma_M^2 at
2/tau_t: twice the rates of the continuous model's Eqs. 33 and 35, because
numerical agglomeration averages each parcel's three pieces. The approach to
that limit is first order in dt.
"""

import numpy as np
import pytest
from conftest import dump_film, run_scene

from bgkcfd import ParcelScene

TAU_U, TAU_T = 1.0e-3, 3.0e-3


def homogeneous(nspecies, seed=11, n=400):
    rng = np.random.default_rng(seed)
    return ParcelScene.random(rng, n=n, box=0.01, nspecies=nspecies, max_count=5, wet_share=0.4)


def fix(nspecies, every=1):
    species = "" if nspecies == 0 else " species 1 water 1000"
    return f"grid 1 1 1 solid_density 2500{species} tau fixed {float(TAU_U)!r} {float(TAU_T)!r} every {every}"


def test_dry_energy_factor_per_step(tmp_path):
    dt = 2e-4
    run = run_scene(tmp_path, homogeneous(0), fix(0), steps=20, dt=dt)
    k = run.globals()["fluct"]
    beta_n = 1 / (1 + dt / TAU_U + dt / TAU_T)
    np.testing.assert_allclose(k / k[0], beta_n ** (2 * np.arange(len(k))), rtol=1e-12)


def test_wet_spread_and_energy_per_step(tmp_path):
    dt = 2e-4
    run = run_scene(tmp_path, homogeneous(1), fix(1), steps=12, dt=dt, dump_every=1)
    g = run.globals()
    beta_n = 1 / (1 + dt / TAU_U + dt / TAU_T)
    beta_t = (dt / TAU_T) / (1 + dt / TAU_T)
    n = np.arange(len(g["sigma"]))
    # sigma-hat = sigma_M / total film mass, and the film mass is conserved
    np.testing.assert_allclose(g["sigma"] / g["sigma"][0], (1 - beta_t) ** n, rtol=1e-12)
    # the energy of each step from the parcel data before and after it
    m_tot = g["mass"][0]
    for (s0, a), (s1, b) in zip(run.dumps[:-1], run.dumps[1:]):
        m_old = a["f_ms"] + dump_film(a, 1)[:, 0]
        m_new = b["f_ms"] + dump_film(b, 1)[:, 0]
        v = np.stack([a["vx"], a["vy"], a["vz"]], axis=1)
        u_eq = (a["f_pc"] * m_old) @ v / m_tot
        du2 = ((v - u_eq) ** 2).sum(axis=1)
        predicted = 0.5 * beta_n**2 * (a["f_pc"] * m_old**2 / m_new * du2).sum()
        np.testing.assert_allclose(g["fluct"][s1], predicted, rtol=1e-12)


def test_every_n_equals_larger_step(tmp_path):
    """`every 4` with dt applies the update with 4 dt: same as dt' = 4 dt."""
    a = run_scene(tmp_path / "a", homogeneous(1), fix(1, every=4), steps=40, dt=5e-5, thermo_every=40)
    b = run_scene(tmp_path / "b", homogeneous(1), fix(1), steps=10, dt=2e-4, thermo_every=10)
    for name in ("fluct", "sigma"):
        np.testing.assert_allclose(a.globals()[name][-1], b.globals()[name][-1], rtol=1e-12)


def decay_rate(tmp_path, nspecies, dt, t_end):
    steps = int(round(t_end / dt))
    run = run_scene(tmp_path, homogeneous(nspecies), fix(nspecies), steps=steps, dt=dt, thermo_every=steps)
    g = run.globals()
    key = "fluct" if nspecies == 0 else "sigma"
    ratio = g[key][-1] / g[key][0]
    return -np.log(ratio) / t_end * (1 if nspecies == 0 else 2)  # sigma-hat^2 ~ sigma_M^2


@pytest.mark.parametrize("nspecies,limit", [(0, 2 * (1 / TAU_U + 1 / TAU_T)), (1, 2 / TAU_T)],
                         ids=["energy", "film-spread"])
def test_limit_and_first_order_convergence(tmp_path, nspecies, limit):
    t_end = 1.5e-3
    dts = t_end / np.array([10, 20, 40, 80, 160])
    rates = np.array([decay_rate(tmp_path / f"dt{k}", nspecies, dt, t_end) for k, dt in enumerate(dts)])
    errors = np.abs(rates - limit) / limit
    order = np.log2(errors[:-1] / errors[1:])
    # twice the continuous model's rate (Eq. 33: 1/tau_u + 1/tau_t, Eq. 35: 1/tau_t)
    assert errors[-1] < 0.01
    assert np.all(np.abs(order - 1.0) < 0.1), f"observed orders {order}"
