"""The fix's update against an independent implementation of Eqs. 53-57, and
the scheme's guarantees (Eqs. 59-60): bounds, no overshoot, energy decay."""

import numpy as np
import pytest
from conftest import dump_film, run_scene
from reference_model import Model, Parcels, cell_index, cell_state, step_cell

from bgkcfd import ParcelScene

GRID = (3, 3, 2)
BOX = 0.006


def scene(seed, nspecies, thermal, n=1500):
    rng = np.random.default_rng(seed)
    return ParcelScene.random(rng, n=n, box=BOX, nspecies=nspecies, thermal=thermal, max_count=8)


def model(nspecies, thermal, tau=None):
    dens = np.array([1000.0, 800.0][:nspecies])
    cp = np.array([4180.0, 2440.0][:nspecies]) if thermal else None
    return Model(solid_density=2500.0, film_density=dens, cp=cp, tau_fixed=tau)


def fix_args(nspecies, thermal, tau=None):
    args = f"grid {GRID[0]} {GRID[1]} {GRID[2]} solid_density 2500"
    if nspecies:
        args += " species " + str(nspecies) + " " + " ".join(
            f"{n} {d}" for n, d in list(zip(["water", "ethanol"], [1000, 800]))[:nspecies])
    if thermal:
        args += " thermal cp " + " ".join(["4180", "2440"][:nspecies])
    if tau:
        args += f" tau fixed {float(tau[0])!r} {float(tau[1])!r}"
    return args


def parcels(snap, nspecies, thermal):
    return Parcels(count=snap["f_pc"], solid=snap["f_ms"], film=dump_film(snap, nspecies),
                   velocity=np.stack([snap["vx"], snap["vy"], snap["vz"]], axis=1),
                   temp=snap["f_tf"] if thermal else None)


def subset(p, mask):
    return Parcels(p.count[mask], p.solid[mask], p.film[mask], p.velocity[mask],
                   None if p.temp is None else p.temp[mask])


def cells_of(snap):
    x = np.stack([snap["x"], snap["y"], snap["z"]], axis=1)
    return cell_index(x, np.zeros(3), np.full(3, BOX), GRID)


CELL_VOLUME = BOX**3 / np.prod(GRID)

VARIANTS = [
    pytest.param(0, False, None, id="dry-model"),
    pytest.param(1, False, None, id="wet1-model"),
    pytest.param(2, True, None, id="wet2-thermal-model"),
    pytest.param(2, True, (3e-4, 1e-3), id="wet2-thermal-tau-fixed"),
]


@pytest.mark.parametrize("nspecies,thermal,tau", VARIANTS)
def test_one_step_matches_reference(tmp_path, nspecies, thermal, tau):
    dt = 2e-4
    run = run_scene(tmp_path, scene(3, nspecies, thermal), fix_args(nspecies, thermal, tau),
                    steps=1, dt=dt, dump_every=1)
    (_, before), (_, after) = run.dumps
    cells = cells_of(before)
    np.testing.assert_array_equal(after["f_bgk[1]"], cells)  # the fix's cell ids
    old, new = parcels(before, nspecies, thermal), parcels(after, nspecies, thermal)
    m = model(nspecies, thermal, tau)
    changed = 0
    for c in np.unique(cells):
        mask = cells == c
        ref = step_cell(subset(old, mask), m, dt, CELL_VOLUME)
        got = subset(new, mask)
        scale_v = np.abs(old.velocity[mask]).max()
        np.testing.assert_allclose(got.velocity, ref.velocity, rtol=0, atol=1e-13 * scale_v)
        if nspecies:
            np.testing.assert_allclose(got.film, ref.film, rtol=0, atol=1e-14 * old.solid[mask].max())
        if thermal:
            np.testing.assert_allclose(got.temp, ref.temp, rtol=1e-13)
        changed += np.count_nonzero(np.abs(got.velocity - old.velocity[mask]) > 1e-9)
    assert changed > 0.5 * len(cells), "the step should have changed most velocities"
    # rmass and radius follow the films (Eqs. 5, 16)
    mass = new.solid + new.film.sum(axis=1)
    np.testing.assert_allclose(after["mass"], mass, rtol=1e-14)
    vol = new.solid / 2500.0 + (new.film / m.film_density).sum(axis=1)
    np.testing.assert_allclose(after["radius"], np.cbrt(3 * vol / (4 * np.pi)), rtol=1e-14)


@pytest.mark.parametrize("nspecies,thermal,tau", VARIANTS)
def test_bounds_and_energy_decay(tmp_path, nspecies, thermal, tau):
    """Every new value lies between its old and its equilibrium value (Eqs. 59-60);
    the fluctuation energy never increases; no mass becomes negative."""
    dt = 1e-3  # several collision times per step in the dense cells
    run = run_scene(tmp_path, scene(5, nspecies, thermal), fix_args(nspecies, thermal, tau),
                    steps=15, dt=dt, dump_every=1)
    m = model(nspecies, thermal, tau)
    fluct = run.globals()["fluct"]
    assert (np.diff(fluct) <= 1e-15 * fluct[0]).all(), "fluctuation energy increased"
    assert fluct[-1] < 0.9 * fluct[0]
    for (_, before), (_, after) in zip(run.dumps[:-1], run.dumps[1:]):
        cells = cells_of(before)
        old, new = parcels(before, nspecies, thermal), parcels(after, nspecies, thermal)
        assert (new.film >= 0).all()
        for c in np.unique(cells):
            mask = cells == c
            s = cell_state(subset(old, mask), m, CELL_VOLUME)
            tol = 1e-13
            lo = np.minimum(old.velocity[mask], s["u_eq"]) - tol
            hi = np.maximum(old.velocity[mask], s["u_eq"]) + tol
            v = new.velocity[mask]
            assert ((v >= lo) & (v <= hi)).all(), f"velocity overshoot in cell {c}"
            if nspecies:
                eq = s["phi_i"][None, :] * old.solid[mask, None]
                f_old, f_new = old.film[mask], new.film[mask]
                scale = 1e-14 * old.solid.max()
                assert (f_new >= np.minimum(f_old, eq) - scale).all()
                assert (f_new <= np.maximum(f_old, eq) + scale).all()
            if thermal:
                t_old, t_new = old.temp[mask], new.temp[mask]
                assert (t_new >= np.minimum(t_old, s["t_eq"]) - 1e-10).all()
                assert (t_new <= np.maximum(t_old, s["t_eq"]) + 1e-10).all()


def test_film_temperature_relaxes_when_films_are_at_equilibrium(tmp_path):
    """Films already at the cell's equilibrium share (M_f,i = phi_i M_s in every parcel) but film
    temperatures that differ: the films must not change, the temperatures must relax as Eq. 57 says
    (the reference), and the film enthalpy is conserved. The fix skips film work when nothing
    changes; this is the case where the masses stay but the temperatures do not."""
    rng = np.random.default_rng(11)
    base = scene(7, 2, True, n=600)
    phi = np.array([0.12, 0.05])                      # the same liquid/solid ratios everywhere
    sc = ParcelScene(box_lo=base.box_lo, box_hi=base.box_hi, positions=base.positions,
                     velocities=base.velocities, parcel_count=base.parcel_count,
                     solid_mass=base.solid_mass * (1 + rng.random(base.n)),   # different cores
                     film_mass=np.zeros((base.n, 2)), film_temp=300.0 + 60.0 * rng.random(base.n))
    sc.film_mass = sc.solid_mass[:, None] * phi[None, :]
    dt = 2e-4
    run = run_scene(tmp_path, sc, fix_args(2, True), steps=1, dt=dt, dump_every=1)
    (_, before), (_, after) = run.dumps
    old, new = parcels(before, 2, True), parcels(after, 2, True)
    np.testing.assert_allclose(new.film, old.film, rtol=1e-14)
    m = model(2, True)
    cells = cells_of(before)
    spread_before = spread_after = 0.0
    for c in np.unique(cells):
        mask = cells == c
        ref = step_cell(subset(old, mask), m, dt, CELL_VOLUME)
        np.testing.assert_allclose(new.temp[mask], ref.temp, rtol=1e-13)
        spread_before = max(spread_before, np.ptp(old.temp[mask]))
        spread_after = max(spread_after, np.ptp(new.temp[mask]))
    # they did move (one step of dt/tau_t < 1 moves them a little), toward each other
    assert np.abs(new.temp - old.temp).max() > 0.05 and spread_after < spread_before
    cp = np.array([4180.0, 2440.0])
    h_old = (old.count * (old.film @ cp) * old.temp).sum()
    h_new = (new.count * (new.film @ cp) * new.temp).sum()
    assert h_new == pytest.approx(h_old, rel=1e-13)
