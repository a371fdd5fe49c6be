"""Per-cell measures of a set of parcels, as ``fix bgk/collision`` defines them (docs/model.md).

One implementation for the case harnesses and the benchmarks: the parcels of a
snapshot (a ``dump custom``), each with the cell it belongs to, give per cell
the mass, u_eq (Eq. 4), u_rms (Eq. 14), the film and solid masses, phi
(Eq. 8, all species together) and sigma-hat (Eq. 62), and the mass-weighted
variance of any per-parcel quantity and the effective number of parcels. The
tests' oracle (``tests/reference_model.py``) is a separate, literal
implementation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CellMeasures", "cell_measures"]


@dataclass(frozen=True)
class CellMeasures:
    """Per-cell sums and measures of a set of parcels (arrays of length ``n_cells``).

    Attributes
    ----------
    cell
        The cell of each parcel (0 ... n_cells - 1).
    n_cells
        Number of cells.
    parcels
        Parcels per cell.
    weight
        N_p M_p of each parcel, the weight of the mass-weighted means.
    mass
        sum N_p M_p.
    u_eq
        Mass-weighted mean velocity (Eq. 4), shape (n_cells, 3); NaN in an empty cell.
    fluctuation
        sum N_p M_p |v - u_eq|^2 (twice the fluctuation energy); 0 in an empty cell.
    u_rms
        sqrt(fluctuation / mass) (Eq. 14); NaN in an empty cell.
    film, solid
        sum N_p M_f and sum N_p M_s.
    phi
        film / solid (Eq. 8); NaN where the cell holds no solid mass.
    spread
        [sum N_p (M_f - phi M_s)^2]^(1/2); 0 in an empty cell, NaN where phi is undefined.
    sigma_hat
        spread / film (Eq. 62); NaN where the cell holds no film.
    """

    cell: np.ndarray
    n_cells: int
    parcels: np.ndarray
    weight: np.ndarray
    mass: np.ndarray
    u_eq: np.ndarray
    fluctuation: np.ndarray
    u_rms: np.ndarray
    film: np.ndarray
    solid: np.ndarray
    phi: np.ndarray
    spread: np.ndarray
    sigma_hat: np.ndarray

    def total(self, values: np.ndarray) -> np.ndarray:
        """Per-cell sum of a per-parcel quantity (include N_p in ``values`` where it belongs)."""
        return np.bincount(self.cell, weights=values, minlength=self.n_cells)

    def variance(self, values: np.ndarray) -> np.ndarray:
        """Per-cell variance of a per-parcel quantity about its cell mean, both weighted by N_p M_p:
        sum w (q - q_c)^2 / sum w with q_c = sum w q / sum w. Of one velocity component: its part of
        u_rms^2 (the three add up to it). NaN in an empty cell."""
        q = np.asarray(values, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self.total(self.weight * q) / self.mass
            return self.total(self.weight * (q - mean[self.cell]) ** 2) / self.mass

    def n_eff(self) -> np.ndarray:
        """Effective number of parcels per cell, (sum w)^2 / sum w^2 (w = N_p M_p), which sets the
        sampling bias of `variance` ((1 - 1/N_eff) of the variance for independent parcels); NaN in an
        empty cell."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.mass**2 / self.total(self.weight**2)

    def k(self) -> float:
        """Fluctuation energy per mass of all cells together: (1/2) sum fluctuation / sum mass."""
        return float(0.5 * self.fluctuation.sum() / self.mass.sum())

    def mean_sigma_hat(self) -> float:
        """sigma-hat of all cells weighted by their film mass, sum spread / sum film over the cells with
        film (the fix's global mean sigma-hat)."""
        wet = self.film > 0
        return float(self.spread[wet].sum() / self.film[wet].sum())


def cell_measures(cell: np.ndarray, n_cells: int, *, parcel_count: np.ndarray, mass: np.ndarray,
                  velocity: np.ndarray, solid_mass: np.ndarray, film_mass: np.ndarray) -> CellMeasures:
    """The per-cell measures of parcels assigned to cells.

    Parameters
    ----------
    cell
        The cell of each parcel, integers in [0, n_cells).
    n_cells
        Number of cells.
    parcel_count
        N_p per parcel.
    mass
        M_p, the mass of one particle of the parcel (solid core plus film).
    velocity
        Velocities, shape (N, 3).
    solid_mass, film_mass
        M_s and the film mass M_f (all species) of one particle.

    Returns
    -------
    CellMeasures

    Raises
    ------
    ValueError
        A cell index outside [0, n_cells), or arrays of different lengths.

    Examples
    --------
    >>> import numpy as np
    >>> m = cell_measures(np.array([0, 0, 1]), 2, parcel_count=np.ones(3), mass=np.ones(3),
    ...                   velocity=np.array([[1.0, 0, 0], [-1.0, 0, 0], [2.0, 0, 0]]),
    ...                   solid_mass=np.ones(3), film_mass=np.array([0.2, 0.0, 0.1]))
    >>> m.u_eq[:, 0].tolist(), m.u_rms.tolist()
    ([0.0, 2.0], [1.0, 0.0])
    """
    cell = np.asarray(cell).astype(np.intp)
    n = len(cell)
    arrays = {"parcel_count": parcel_count, "mass": mass, "solid_mass": solid_mass, "film_mass": film_mass}
    for name, a in arrays.items():
        if np.shape(a) != (n,):
            raise ValueError(f"cell_measures: {name} has shape {np.shape(a)}: expected ({n},), one per parcel")
    if np.shape(velocity) != (n, 3):
        raise ValueError(f"cell_measures: velocity has shape {np.shape(velocity)}: expected ({n}, 3)")
    if n and (cell.min() < 0 or cell.max() >= n_cells):
        raise ValueError(f"cell_measures: cell indices from {cell.min()} to {cell.max()}: expected 0 ... "
                         f"{n_cells - 1}")

    def total(values: np.ndarray) -> np.ndarray:
        return np.bincount(cell, weights=values, minlength=n_cells)

    v = np.asarray(velocity, dtype=float)
    w = parcel_count * mass
    m = total(w)
    with np.errstate(invalid="ignore", divide="ignore"):  # empty cells, cells without solid or film
        u_eq = np.column_stack([total(w * v[:, d]) for d in range(3)]) / m[:, None]
        fluctuation = total(w * ((v - np.nan_to_num(u_eq)[cell]) ** 2).sum(axis=1))
        u_rms = np.sqrt(fluctuation / m)
        film, solid = total(parcel_count * film_mass), total(parcel_count * solid_mass)
        phi = np.where(solid > 0, film / solid, np.nan)
        spread = np.sqrt(total(parcel_count * (film_mass - phi[cell] * solid_mass) ** 2))
        sigma_hat = np.where(film > 0, spread / film, np.nan)
    return CellMeasures(cell=cell, n_cells=n_cells, parcels=np.bincount(cell, minlength=n_cells).astype(float),
                        weight=w, mass=m, u_eq=u_eq, fluctuation=fluctuation, u_rms=u_rms, film=film, solid=solid, phi=phi,
                        spread=spread, sigma_hat=sigma_hat)
