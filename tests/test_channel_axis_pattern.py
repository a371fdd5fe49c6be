"""The axis-pattern measures of the channel analysis (bgkcfd._channel_pattern) on constructed inputs whose
answer is known: an odd-even profile gives its amplitude and a smooth one none, a parcel arrangement carried
at u moves at u between snapshots and its component of wavelength u T survives the time mean, parcels piled
at the cell faces show in the within-cell shares, and the CFD's field files are read per cell. No
simulation runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bgkcfd._channel import Column
from bgkcfd._channel_pattern import (axis_pattern, carried_structure, layer_train, odd_even, odd_even_amplitude,
                                     odd_even_residual, within_cell_distribution)
from bgkcfd._foam_fields import read_cell_field, write_times

COLUMN = Column(cells=(40, 3, 3), length=(0.6, 0.03, 0.03))   # cells of 1.5 x 1 x 1 cm
X = COLUMN.x


def test_odd_even_profile_gives_its_amplitude() -> None:
    a = 0.03
    profile = 0.45 + a * (-1.0) ** np.arange(len(X))
    # each residual is +-2a: the cell against the mean of two neighbours a the other way
    assert odd_even_amplitude(profile, X, from_x=0.3) == pytest.approx(2 * a, rel=1e-12)


@pytest.mark.parametrize("profile", [0.4 + 0.2 * X, 0.4 + 0.5 * (X - 0.3) ** 2, 0.5 - 0.1 * np.sin(2 * math.pi * X / 0.6)],
                         ids=["linear", "quadratic", "one-wave"])
def test_smooth_profile_gives_almost_none(profile: np.ndarray) -> None:
    # a second difference of a smooth profile is of order dx^2 q'': at most 1e-3 here
    assert odd_even_amplitude(profile, X, from_x=0.3) < 1e-3


def test_only_cells_from_from_x_with_both_neighbours_count() -> None:
    profile = np.full(len(X), 0.4)
    upstream = X < 0.3 - 2 * COLUMN.cell_length     # not a neighbour of a far-field cell
    profile[upstream] += 0.1 * (-1.0) ** np.arange(int(upstream.sum()))
    profile = [None if k == len(X) - 5 else v for k, v in enumerate(profile)]
    amplitude = odd_even_amplitude(profile, X, from_x=0.3)
    assert amplitude is not None and amplitude < 1e-12
    assert np.isnan(odd_even_residual(np.array([1.0, 2.0, np.nan, 4.0, 5.0]))).tolist() == [True, True, True, True, True]
    assert odd_even_amplitude([None] * len(X), X, from_x=0.3) is None


def test_odd_even_of_a_series_weighs_the_amplitude_against_the_noise() -> None:
    rng = np.random.default_rng(7)
    steady = 0.4 + 0.02 * (-1.0) ** np.arange(len(X))
    fixed = odd_even(np.tile(steady, (20, 1)), X, from_x=0.3)
    assert fixed["amplitude"] == pytest.approx(0.04) and fixed["noise"] == pytest.approx(0.0, abs=1e-12)
    assert fixed["relative"] == pytest.approx(0.04 / 0.4, rel=1e-2)
    noisy = odd_even(0.4 + 0.05 * rng.standard_normal((400, len(X))), X, from_x=0.3)
    # noise alone: the amplitude is what the noise level says, and far below a sample's
    assert 0.6 < noisy["amplitude"] / noisy["noise"] < 1.5
    assert noisy["sample_amplitude"] > 10 * noisy["amplitude"]


def _snapshot(x: np.ndarray, vx: np.ndarray, *, radius: float = 1e-4, count: float = 1000.0) -> dict[str, np.ndarray]:
    """A column dump of parcels at x on the column's axis line, in the cells of their positions."""
    n = len(x)
    cell = np.floor(x / COLUMN.cell_length).astype(int) + int(COLUMN.ids[0])
    ylo, yhi, zlo, zhi = COLUMN.cross_section
    rng = np.random.default_rng(n)
    snap = {"x": x, "y": rng.uniform(ylo, yhi, n), "z": rng.uniform(zlo, zhi, n), "vx": vx, "vy": np.zeros(n),
            "vz": np.zeros(n), "f_pc": np.full(n, count), "radius": np.full(n, radius), "type": np.ones(n),
            "mass": np.full(n, 1e-9), "f_ms": np.full(n, 1e-9), "f_mf": np.zeros(n), "f_cfd[2]": vx,
            "f_bgk[1]": cell.astype(float), "f_bgk[2]": np.full(n, 1e-3)}
    for d in range(3):
        snap[f"f_bgk[{3 + d}]"] = vx if d == 0 else np.zeros(n)
    return snap


def _carried(u: float, period: float, snapshots: int, parcels: int = 4000,
             layers: float = 0.0) -> list[tuple[float, dict[str, np.ndarray]]]:
    """A random arrangement of parcels carried rigidly at u along a duct longer than the column (the parcels
    that left at the outlet are replaced by those from upstream); ``layers`` of them in layers u T apart."""
    rng = np.random.default_rng(3)
    low = -u * period * snapshots
    start = rng.uniform(low, COLUMN.length[0], parcels)
    layered = rng.random(parcels) < layers
    start[layered] = (np.floor(start[layered] / (u * period)) * u * period
                      + rng.normal(0.0, 0.05 * u * period, int(layered.sum())))
    out = []
    for k in range(snapshots):
        x = start + u * period * k
        x = x[(x >= 0) & (x < COLUMN.length[0])]
        out.append((1.0 + k * period, _snapshot(x, np.full(len(x), u))))
    return out


def test_carried_arrangement_moves_at_the_parcels_speed() -> None:
    u, period = 1.35, 0.01   # u T = 13.5 mm, a whole number of the measure's slabs (dx/20)
    found = carried_structure(_carried(u, period, 8), COLUMN, from_x=0.3)
    assert found["speed"] == pytest.approx(u, rel=0.06)
    assert found["correlation"] > 0.95 and abs(found["correlation_unshifted"]) < 0.2
    assert found["parcel_speed"] == pytest.approx(u)


def test_standing_arrangement_does_not_move() -> None:
    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, COLUMN.length[0], 3000)
    snaps = [(1.0 + 0.01 * k, _snapshot(x, np.full(len(x), 1.3))) for k in range(6)]
    found = carried_structure(snaps, COLUMN, from_x=0.3)
    assert found["shift"] == 0.0 and found["correlation"] == pytest.approx(1.0)


def test_time_mean_keeps_the_carried_arrangement_at_wavelength_u_t_only() -> None:
    u, period = 1.3, 0.01   # u T = 13 mm against 2 dx = 30 mm
    kept = layer_train(_carried(u, period, 20, layers=0.3), COLUMN, from_x=0.3)
    assert kept["carried"]["wavelength"] == pytest.approx(u * period)
    assert kept["two_cells"]["wavelength"] == pytest.approx(2 * COLUMN.cell_length)
    # layers u T apart carried at u are at the same place in every snapshot: the mean keeps them
    assert kept["carried"]["mean_amplitude"] == pytest.approx(kept["carried"]["snapshot_amplitude"], rel=0.05)
    assert kept["carried"]["mean_amplitude"] > 3 * kept["carried"]["noise"]
    assert kept["largest"]["wavelength"] == pytest.approx(u * period, rel=0.02)
    # at 2 dx the arrangement is elsewhere in every snapshot: the mean keeps what an independent one would
    assert kept["two_cells"]["mean_amplitude"] < 3 * kept["two_cells"]["noise"]


def test_within_cell_shares_show_parcels_piled_at_the_faces() -> None:
    rng = np.random.default_rng(11)
    even = rng.uniform(0.3, 0.6, 20000)
    faces = np.concatenate([even, (np.floor(even / COLUMN.cell_length) + rng.uniform(0.0, 0.05, len(even)))
                            * COLUMN.cell_length])
    flat = within_cell_distribution([(1.0, _snapshot(even, np.ones(len(even))))], COLUMN, from_x=0.3)
    piled = within_cell_distribution([(1.0, _snapshot(faces, np.ones(len(faces))))], COLUMN, from_x=0.3)
    assert 0.9 < flat["volume_share_range"][0] and flat["volume_share_range"][1] < 1.1
    assert piled["volume_share"][0] == pytest.approx(5.5, rel=0.05)   # half the parcels in a tenth of the cell
    assert flat["behind_share"] == 0.0


def _field(path: Path, values: np.ndarray | float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if np.ndim(values) == 0:
        path.write_text(f"FoamFile {{ class volScalarField; }}\ninternalField   uniform {values};\n")
        return
    body = "\n".join(f"{v:.10g}" for v in values)
    path.write_text(f"FoamFile {{ class volScalarField; }}\ndimensions [0 0 0 0 0 0 0];\n\ninternalField   nonuniform "
                    f"List<scalar> \n{len(values)}\n(\n{body}\n)\n;\n\nboundaryField\n{{\n    walls {{ type zeroGradient; }}\n}}\n")


def test_cfd_fields_are_read_per_cell(tmp_path: Path) -> None:
    _field(tmp_path / "1.05" / "thetaParcels", np.arange(4) / 10)
    _field(tmp_path / "1.1" / "thetaParcels", 0.3)
    _field(tmp_path / "0.9" / "thetaParcels", 0.2)
    (tmp_path / "constant").mkdir()
    assert read_cell_field(tmp_path / "1.05" / "thetaParcels", 4).tolist() == [0.0, 0.1, 0.2, 0.3]
    assert read_cell_field(tmp_path / "1.1" / "thetaParcels", 4).tolist() == [0.3] * 4
    assert [t for t, _ in write_times(tmp_path, "thetaParcels", t_from=1.0)] == [1.05, 1.1]
    with pytest.raises(ValueError, match="expected 5, one per cell"):
        read_cell_field(tmp_path / "1.05" / "thetaParcels", 5)


def test_axis_pattern_sets_the_two_fractions_side_by_side(tmp_path: Path) -> None:
    u, period = 1.3, 0.01
    snaps = _carried(u, period, 6)
    cells = int(np.prod(COLUMN.cells))
    for k, (t, _) in enumerate(snaps[::2]):
        theta = np.full(cells, 0.35)
        theta[COLUMN.ids] = 0.35 + 0.01 * (-1.0) ** np.arange(len(X))
        _field(tmp_path / f"{t:g}" / "thetaParcels", theta)
    found = axis_pattern(snaps, COLUMN, cfd_dir=tmp_path, from_x=0.3, closepack=0.58, rho_s=1000.0, rho_l=1000.0)
    assert found["theta_cfd"]["times"] == pytest.approx([t for t, _ in snaps[::2]])
    assert found["odd_even"]["theta_cfd"]["amplitude"] == pytest.approx(0.02)
    assert found["far_field"]["theta_cfd"]["largest_sample"] == pytest.approx(0.36)
    assert found["tau_packing"] is None
    assert [w["time"] for w in found["per_write"]] == found["theta_cfd"]["times"]
    assert all("correlation" in w for w in found["per_write"])
    assert found["carried"]["speed"] == pytest.approx(u, rel=0.06)
    assert set(found["definition"]) >= {"odd_even", "odd_even_noise", "layer_train", "carried", "theta_p", "theta_cfd"}
