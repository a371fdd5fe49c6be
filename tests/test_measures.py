"""The per-cell measures of the harness and the benchmarks (bgkcfd._measures.cell_measures), against cells
computed by hand, and the channel's noise profiles (bgkcfd._channel.noise_profiles), which use them, against
a loop over the cells. No run is started."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bgkcfd import cell_measures
from bgkcfd._channel import Column, noise_profiles


def three_cells():
    """Cell 0: two parcels of weight N_p M_p = 2; cell 1: one parcel; cell 2: empty."""
    return cell_measures(np.array([0, 0, 1]), 3, parcel_count=np.array([2.0, 1.0, 3.0]),
                         mass=np.array([1.0, 2.0, 0.5]),
                         velocity=np.array([[1.0, 0.0, 0.0], [-2.0, 1.0, 0.0], [0.0, 0.0, 4.0]]),
                         solid_mass=np.array([0.8, 2.0, 0.4]), film_mass=np.array([0.2, 0.0, 0.1]))


def test_cells_computed_by_hand():
    m = three_cells()
    assert m.parcels.tolist() == [2, 1, 0]
    assert m.weight.tolist() == [2.0, 2.0, 1.5]
    assert m.mass.tolist() == [4.0, 1.5, 0.0]
    np.testing.assert_allclose(m.u_eq[:2], [[-0.5, 0.5, 0.0], [0.0, 0.0, 4.0]], rtol=0, atol=1e-15)
    assert np.isnan(m.u_eq[2]).all()
    # cell 0: |v - u_eq|^2 = 2.5 for both parcels, weight 2 each
    np.testing.assert_allclose(m.fluctuation, [10.0, 0.0, 0.0], rtol=1e-15)
    np.testing.assert_allclose(m.u_rms[:2], [math.sqrt(2.5), 0.0], rtol=1e-15)
    assert np.isnan(m.u_rms[2])
    np.testing.assert_allclose(m.film, [0.4, 0.3, 0.0], rtol=1e-15)
    np.testing.assert_allclose(m.solid, [3.6, 1.2, 0.0], rtol=1e-15)
    np.testing.assert_allclose(m.phi[:2], [1 / 9, 0.25], rtol=1e-15)
    assert np.isnan(m.phi[2])
    # cell 0: 2 (0.2 - 0.8/9)^2 + (0 - 2/9)^2 = 6/81; cell 1: its one parcel holds the cell's phi
    np.testing.assert_allclose(m.spread, [math.sqrt(6) / 9, 0.0, 0.0], rtol=1e-14, atol=1e-17)
    np.testing.assert_allclose(m.sigma_hat[:2], [math.sqrt(6) / 9 / 0.4, 0.0], rtol=1e-14, atol=1e-16)
    assert np.isnan(m.sigma_hat[2])
    assert m.k() == pytest.approx(0.5 * 10.0 / 5.5, rel=1e-15)
    assert m.mean_sigma_hat() == pytest.approx(math.sqrt(6) / 9 / 0.7, rel=1e-14)
    np.testing.assert_allclose(m.total(np.array([1.0, 2.0, 4.0])), [3.0, 4.0, 0.0])


def test_variance_of_each_component_and_effective_parcels_by_hand():
    m = three_cells()
    v = np.array([[1.0, 0.0, 0.0], [-2.0, 1.0, 0.0], [0.0, 0.0, 4.0]])
    parts = np.array([m.variance(v[:, d]) for d in range(3)])
    np.testing.assert_allclose(parts[:, :2], [[2.25, 0.0], [0.25, 0.0], [0.0, 0.0]], rtol=1e-15, atol=0)
    assert np.isnan(parts[:, 2]).all()
    np.testing.assert_allclose(parts[:, :2].sum(axis=0), m.u_rms[:2] ** 2, rtol=1e-15)  # parts of u_rms^2
    n_eff = m.n_eff()
    assert n_eff[:2].tolist() == [2.0, 1.0] and np.isnan(n_eff[2])


def test_unequal_weights_give_the_weighted_mean_and_variance():
    m = cell_measures(np.zeros(2, dtype=int), 1, parcel_count=np.array([3.0, 1.0]), mass=np.ones(2),
                      velocity=np.array([[0.0, 0, 0], [4.0, 0, 0]]), solid_mass=np.ones(2), film_mass=np.zeros(2))
    assert m.u_eq[0, 0] == 1.0  # (3 * 0 + 1 * 4) / 4
    assert m.variance(np.array([0.0, 4.0]))[0] == 3.0  # (3 * 1 + 1 * 9) / 4
    assert m.n_eff()[0] == 16.0 / 10.0


@pytest.mark.parametrize("change,words", [
    (dict(cell=np.array([0, 3, 1])), "cell indices from 0 to 3: expected 0 ... 2"),
    (dict(cell=np.array([0, -1, 1])), "cell indices from -1 to 1"),
    (dict(mass=np.ones(2)), "mass has shape (2,): expected (3,), one per parcel"),
    (dict(velocity=np.ones((3, 2))), "velocity has shape (3, 2): expected (3, 3)"),
])
def test_bad_input_is_named(change, words):
    args = dict(cell=np.array([0, 0, 1]), n_cells=3, parcel_count=np.ones(3), mass=np.ones(3),
                velocity=np.zeros((3, 3)), solid_mass=np.ones(3), film_mass=np.zeros(3))
    args.update(change)
    with pytest.raises(ValueError, match="cell_measures: ") as err:
        cell_measures(args.pop("cell"), args.pop("n_cells"), **args)
    assert words in str(err.value)


def test_noise_profiles_are_the_weighted_variances_of_each_cell():
    column = Column(cells=(4, 3, 3), length=(0.4, 0.15, 0.09))
    ids = column.ids
    rng = np.random.default_rng(3)
    snapshots = []
    for t in (0.5, 0.6):
        n = 60
        cell = rng.choice(np.r_[ids[:3], ids[0] - 1, -1], n)  # the last column cell empty; some outside
        snap = {"f_bgk[1]": cell.astype(float), "f_pc": rng.uniform(1, 5, n), "mass": rng.uniform(1, 2, n),
                "f_ms": rng.uniform(0.5, 1, n), "f_mf": rng.uniform(0, 0.1, n)}
        for c in ("vx", "vy", "vz", "f_cfd[2]", "f_cfd[3]", "f_cfd[4]"):
            snap[c] = rng.normal(size=n)
        snapshots.append((t, snap))
    got = noise_profiles(None, column, dt=1e-5, t_from=0.0, snapshots=snapshots)

    def by_hand(snap, col, c):
        rows = [i for i in range(len(snap["mass"])) if snap["f_bgk[1]"][i] == c]
        if not rows:
            return math.nan
        w = [snap["f_pc"][i] * snap["mass"][i] for i in rows]
        mean = sum(wi * snap[col][i] for wi, i in zip(w, rows)) / sum(w)
        return sum(wi * (snap[col][i] - mean) ** 2 for wi, i in zip(w, rows)) / sum(w)

    def n_eff(snap, c):
        w = [snap["f_pc"][i] * snap["mass"][i] for i in range(len(snap["mass"])) if snap["f_bgk[1]"][i] == c]
        return sum(w) ** 2 / sum(x * x for x in w) if w else math.nan

    assert got["snapshots"] == 2 and got["x"] == column.x.tolist()
    for key, cols in (("parcel_variance", ("vx", "vy", "vz")), ("gas_variance", ("f_cfd[2]", "f_cfd[3]", "f_cfd[4]"))):
        for comp, col in zip("xyz", cols):
            want = [np.mean([by_hand(s, col, c) for _, s in snapshots]) for c in ids[:3]]
            np.testing.assert_allclose(got[key][comp][:3], want, rtol=1e-12)
            assert got[key][comp][3] is None  # no parcel in the last cell
    np.testing.assert_allclose(got["n_eff"][:3], [np.mean([n_eff(s, c) for _, s in snapshots]) for c in ids[:3]],
                               rtol=1e-12)
    assert got["n_eff"][3] is None


def test_linear_fit_variance_takes_out_a_resolved_field_only() -> None:
    """Velocities exactly linear in position inside a cell leave nothing about the fit; independent ones
    keep about (N - 4)/(N - 1) of their variance about the mean (N = 40 equal parcels, many cells)."""
    from bgkcfd._channel import _linear_fit_variance

    rng = np.random.default_rng(7)
    n_cells, per = 200, 40
    slot = np.repeat(np.arange(n_cells), per)
    x = rng.random((n_cells * per, 3))
    w = np.ones(n_cells * per)
    grad = np.array([[1.0, 2.0, -1.0], [0.5, 0.0, 0.0], [0.0, 0.0, 3.0]])
    total, about = _linear_fit_variance(slot, n_cells, w, x, 0.1 + x @ grad.T)
    assert np.all(total > 0.1) and np.all(about < 1e-20 * total + 1e-24)
    total, about = _linear_fit_variance(slot, n_cells, w, x, rng.normal(size=(n_cells * per, 3)))
    assert np.mean(about / total) == pytest.approx((per - 4) / (per - 1), abs=0.01)
