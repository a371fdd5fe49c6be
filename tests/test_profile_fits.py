"""Fits to profiles (validation/bgkcfd/_profile_fits.py): decay lengths exact on exponentials, independent of
where the samples lie, unbiased under noise, and refusing profiles that do not decay; the observed order of a
measure through three grids."""

from __future__ import annotations

import numpy as np
import pytest

from bgkcfd._profile_fits import decay_length, observed_order

LAMBDA, AMP, LENGTH = 0.035, 3.2, 0.60


def centres(n: int) -> np.ndarray:
    return (np.arange(n) + 0.5) * LENGTH / n


@pytest.mark.parametrize("cells", [20, 40, 75])
def test_exact_exponential_gives_its_length_on_every_grid(cells: int) -> None:
    x = centres(cells)
    ueq = 1.3 + 0.01 * x                       # a target that varies along the line
    y = ueq + AMP * np.exp(-x / LAMBDA)
    sem = 1e-3 * np.ones_like(x)
    fit = decay_length(x, y, sem, target=ueq)
    assert fit["lambda"] == pytest.approx(LAMBDA, rel=1e-9)
    assert fit["amplitude"] == pytest.approx(AMP, rel=1e-9)
    # the threshold measure it replaces can only be a cell centre of its grid
    first_below = x[np.argmax(y - ueq < 0.05 * AMP)]
    assert first_below in x


def test_unbiased_under_noise_and_error_covers_it() -> None:
    rng = np.random.default_rng(12345)
    x = centres(40)
    sigma = 0.01
    fits = []
    for _ in range(400):
        y = AMP * np.exp(-x / LAMBDA) + rng.normal(0.0, sigma, x.size)
        fits.append(decay_length(x, y, sigma * np.ones_like(x), k=3.0))
    lam = np.array([f["lambda"] for f in fits])
    sem = np.array([f["lambda_sem"] for f in fits])
    assert abs(lam.mean() - LAMBDA) < 3 * lam.std() / np.sqrt(lam.size) + 0.01 * LAMBDA
    assert 0.7 < lam.std() / np.median(sem) < 1.5          # the stated error is the scatter


def test_stops_at_the_noise_floor() -> None:
    x = centres(40)
    y = AMP * np.exp(-x / LAMBDA) + 0.02                   # a floor the fit must not follow
    sem = 0.01 * np.ones_like(x)
    fit = decay_length(x, y, sem, target=0.02, k=3.0)
    used = fit["points"]
    assert fit["lambda"] == pytest.approx(LAMBDA, rel=1e-9)
    assert AMP * np.exp(-x[used - 1] / LAMBDA) > 0.03 and AMP * np.exp(-x[used] / LAMBDA) <= 0.03


def test_rising_or_flat_profile_is_not_fitted() -> None:
    x = centres(20)
    assert decay_length(x, 0.1 + x, 1e-3 * np.ones_like(x))["lambda"] is None
    assert decay_length(x, np.full(x.size, 0.5), 1e-3 * np.ones_like(x))["lambda"] is None
    assert decay_length(x, [None] * x.size)["lambda"] is None


def test_bad_shapes_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="x and y"):
        decay_length([0.0, 1.0], [1.0])


@pytest.mark.parametrize("cells", [20, 40, 75])
def test_plateau_fit_recovers_length_and_level(cells: int) -> None:
    from bgkcfd._profile_fits import decay_to_plateau

    x = centres(cells)
    y = 0.58 + 0.4 * np.exp(-x / 0.05)
    fit = decay_to_plateau(x, y, 1e-3 * np.ones_like(x), x_max=0.4)
    assert fit["lambda"] == pytest.approx(0.05, rel=1e-4)
    assert fit["plateau"] == pytest.approx(0.58, abs=1e-5) and fit["amplitude"] == pytest.approx(0.4, rel=1e-3)


def test_plateau_fit_refuses_a_line_without_a_length() -> None:
    from bgkcfd._profile_fits import decay_to_plateau

    x = centres(40)
    rising = decay_to_plateau(x, 0.2 + x, 1e-3 * np.ones_like(x))
    assert rising["lambda"] is None


def test_observed_order_through_three_grids() -> None:
    """The order of f = f0 + C h^p through grids of unequal ratios is recovered; differences of changing
    sign (no monotone convergence) give none."""
    h = (0.02, 0.02 / 1.5, 0.01)
    for p in (0.7, 1.0, 2.0):
        assert observed_order(h, [0.12 + 3.0 * x**p for x in h]) == pytest.approx(p, rel=1e-9)
    assert observed_order(h, [0.12, 0.13, 0.125]) is None
    assert observed_order(h, [0.12, 0.12, 0.13]) is None
