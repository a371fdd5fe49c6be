"""Extremes, each with its expected outcome (rules in docs/model.md, section 6,
"The cases the paper leaves open"). Never NaN or Inf from finite input."""

import numpy as np
import pytest
from conftest import dump_film, run_scene

from bgkcfd import ParcelScene

M_S = 2500.0 * 4.0 / 3.0 * np.pi * 1e-4**3  # solid mass of a 100 um radius core
BOX = 0.01


def make_scene(n, *, seed=7, count=None, solid=None, film=None, velocity=None, positions=None):
    rng = np.random.default_rng(seed)
    return ParcelScene(
        box_lo=(0.0, 0.0, 0.0), box_hi=(BOX, BOX, BOX),
        positions=rng.random((n, 3)) * BOX if positions is None else positions,
        velocities=rng.uniform(-1, 1, (n, 3)) if velocity is None else velocity,
        parcel_count=rng.integers(1, 5, n).astype(float) if count is None else count,
        solid_mass=np.full(n, M_S) if solid is None else solid,
        film_mass=(rng.random((n, 1)) * 0.3 * M_S) if film is None else film,
    )


def one_step(tmp_path, scene, args, dt=1e-4, steps=1):
    species = " species 1 water 1000" if scene.nspecies else ""
    run = run_scene(tmp_path, scene, args + f" solid_density 2500{species}", steps=steps, dt=dt, dump_every=steps)
    g = run.globals()
    for name, values in g.items():
        assert np.isfinite(values).all(), f"{name} is not finite: {values}"
    for _, snap in run.dumps:
        for col, values in snap.items():
            assert np.isfinite(values).all(), f"dump column {col} is not finite"
    return run, g


def assert_conserved(g, rtol=1e-13):
    np.testing.assert_allclose(g["film"], np.broadcast_to(g["film"][0], g["film"].shape), rtol=rtol)
    np.testing.assert_allclose(g["mass"], g["mass"][0], rtol=rtol)
    scale = g["mass"][0] * 1.0
    assert np.abs(g["momentum"] - g["momentum"][0]).max() < rtol * scale


@pytest.mark.parametrize("ratio", [1e-12, 1e-6, 1.0, 1e6, 1e12])
def test_dt_over_tau_range(tmp_path, ratio):
    """Delta t / tau_u = Delta t / tau_t = ratio: k -> beta_n^2 k, sigma -> (1 - beta_t) sigma."""
    dt = 1e-4
    tau = float(dt / ratio)
    args = f"grid 1 1 1 tau fixed {tau!r} {tau!r}"
    beta_n = 1 / (1 + 2 * ratio)
    beta_t = ratio / (1 + ratio)
    _, dry = one_step(tmp_path / "dry", make_scene(200, film=np.zeros((200, 0))), args, dt=dt)
    assert dry["fluct"][1] / dry["fluct"][0] == pytest.approx(beta_n**2, rel=1e-9, abs=1e-30)
    _, wet = one_step(tmp_path / "wet", make_scene(200), args, dt=dt)
    assert wet["sigma"][1] / wet["sigma"][0] == pytest.approx(1 - beta_t, rel=1e-9, abs=1e-15)
    # wet parcels: beta_n^2 (min M_old/M_new) <= k1/k0 <= beta_n (docs/model.md, section 7)
    assert wet["fluct"][1] <= beta_n * wet["fluct"][0] * (1 + 1e-12)
    assert_conserved(dry)
    assert_conserved(wet)


def test_dt_over_tau_overflows_to_infinity(tmp_path):
    """dt / tau = 1e-3 / 5e-324 overflows to +inf: full equilibrium in one step, no NaN."""
    run, g = one_step(tmp_path, make_scene(200), "grid 1 1 1 tau fixed 5e-324 5e-324", dt=1e-3)
    assert g["fluct"][1] <= 1e-28 * g["fluct"][0]
    assert g["sigma"][1] < 1e-13
    assert_conserved(g)


def dense_counts(n, theta):
    """Parcel counts that fill one cell of volume BOX^3 to solid fraction theta."""
    v = M_S / 2500.0
    return np.full(n, theta * BOX**3 / (n * v))


def test_close_to_close_pack(tmp_path):
    """theta_p = theta_cp (1 - 1e-9): tau_coll -> 0, nearly instant equilibrium."""
    n = 100
    scene = make_scene(n, count=dense_counts(n, 0.58 * (1 - 1e-9)), film=np.zeros((n, 0)))
    _, g = one_step(tmp_path, scene, "grid 1 1 1 closepack 0.58", dt=1e-5)
    assert g["fluct"][1] < 1e-6 * g["fluct"][0]
    assert_conserved(g)


def test_over_packed_cell(tmp_path):
    """theta_p > theta_cp: instant full equilibrium (the paper's close-pack limit)."""
    n = 100
    scene = make_scene(n, count=dense_counts(n, 0.9))
    _, g = one_step(tmp_path, scene, "grid 1 1 1", dt=1e-5)
    assert g["fluct"][1] <= 1e-28 * g["fluct"][0]
    assert g["sigma"][1] < 1e-13
    assert_conserved(g)


def test_no_relative_motion_means_no_collisions(tmp_path):
    """u_rms = 0: tau_coll = inf, nothing changes, films stay out of equilibrium."""
    n = 100
    scene = make_scene(n, velocity=np.tile([0.3, -0.2, 0.1], (n, 1)))
    run, g = one_step(tmp_path, scene, "grid 1 1 1", steps=5)
    (_, a), (_, b) = run.dumps
    np.testing.assert_array_equal(dump_film(a, 1), dump_film(b, 1))
    np.testing.assert_array_equal(a["vx"], b["vx"])
    assert g["sigma"][-1] == g["sigma"][0] > 0
    # equal velocities leave only round-off in u_rms: tau_coll is -1 (infinite) or > 1e12 s
    tau = b["f_bgk[2]"]
    assert ((tau == -1) | (tau > 1e12)).all()


def test_lone_parcel_is_unchanged(tmp_path):
    n = 50
    pos = np.random.default_rng(3).random((n, 3)) * BOX
    pos[:, 0] = 0.5 * BOX + 0.5 * pos[:, 0]  # all in the upper half of x ...
    pos[0] = [0.1 * BOX, 0.5 * BOX, 0.5 * BOX]  # ... but one
    run, g = one_step(tmp_path, make_scene(n, positions=pos), "grid 2 1 1", dt=1e-3, steps=3)
    (_, a), (_, b) = run.dumps
    for col in ("vx", "vy", "vz", "f_mf", "mass"):
        assert b[col][0] == a[col][0]
        assert not np.array_equal(b[col][1:], a[col][1:])
    assert g["cells"][0] == 2


def test_mostly_empty_grid(tmp_path):
    """A 20^3 grid with parcels in a corner: empty cells cost nothing and break nothing."""
    n = 300
    pos = np.random.default_rng(4).random((n, 3)) * 0.1 * BOX
    run, g = one_step(tmp_path, make_scene(n, positions=pos), "grid 20 20 20", dt=1e-3, steps=3)
    assert g["cells"][0] == 8
    assert g["fluct"][-1] < g["fluct"][0]
    assert_conserved(g)


def test_cell_without_solid_mass(tmp_path):
    """Droplets only (M_s = 0): phi undefined -> films kept, velocities relax with K_L."""
    n = 100
    rng = np.random.default_rng(5)
    scene = make_scene(n, solid=np.zeros(n), film=(0.5 + rng.random((n, 1))) * M_S)
    run, g = one_step(tmp_path, scene, "grid 1 1 1", dt=1e-3, steps=3)
    (_, a), (_, b) = run.dumps
    np.testing.assert_array_equal(dump_film(a, 1), dump_film(b, 1))
    assert g["fluct"][-1] < 0.99 * g["fluct"][0]
    assert_conserved(g)


def test_pure_droplets_among_cored_parcels(tmp_path):
    """Parcels with M_s = 0 keep their film (no core to hold phi M_s = 0) but relax in velocity."""
    n = 200
    solid = np.full(n, M_S)
    solid[:50] = 0.0
    film = np.random.default_rng(6).random((n, 1)) * 0.3 * M_S
    film[:50] += 0.5 * M_S
    run, g = one_step(tmp_path, make_scene(n, solid=solid, film=film), "grid 1 1 1", dt=1e-3, steps=3)
    (_, a), (_, b) = run.dumps
    np.testing.assert_array_equal(dump_film(a, 1)[:50], dump_film(b, 1)[:50])
    assert not np.array_equal(dump_film(a, 1)[50:], dump_film(b, 1)[50:])
    assert (b["mass"] > 0).all()
    assert_conserved(g)


def test_parcel_counts_up_to_1e15(tmp_path):
    n = 200
    count = 10.0 ** np.random.default_rng(8).uniform(0, 15, n)
    count[0], count[1] = 1.0, 1e15
    # a large box keeps the cell below close pack
    pos = np.random.default_rng(9).random((n, 3)) * BOX
    scene = make_scene(n, count=count, positions=pos)
    _, g = one_step(tmp_path, scene, "grid 1 1 1 tau fixed 1e-3 2e-3", dt=1e-4, steps=5)
    assert_conserved(g, rtol=1e-12)
    assert g["fluct"][-1] < g["fluct"][0]


def test_film_mass_ratios_from_zero_to_1e6(tmp_path):
    n = 200
    rng = np.random.default_rng(10)
    film = (M_S * 10.0 ** rng.uniform(-6, 6, n))[:, None]
    film[:20] = 0.0
    film[20] = 1e6 * M_S
    run, g = one_step(tmp_path, make_scene(n, film=film), "grid 1 1 1 tau fixed 1e-3 2e-3", dt=1e-3, steps=5)
    assert_conserved(g, rtol=1e-12)
    (_, a), (_, b) = run.dumps
    assert (dump_film(b, 1) >= 0).all()
    assert g["sigma"][-1] < g["sigma"][0]
