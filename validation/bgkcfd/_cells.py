"""Reading the per-cell files of ``fix bgk/collision ... output``."""

from __future__ import annotations

import os

import numpy as np


def read_cells(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Cell fields of one output file as arrays of shape (nz, ny, nx[, 3]).

    Parameters
    ----------
    path
        A ``PREFIX_STEP.vtk`` file.

    Returns
    -------
    dict
        Field name -> array; ``tau_*`` are -1 where there are no collisions.
        ``"origin"`` and ``"spacing"`` hold the grid geometry.
    """
    import pyvista as pv

    grid = pv.read(str(path))
    nx, ny, nz = (d - 1 for d in grid.dimensions)
    out: dict[str, np.ndarray] = {}
    for name in grid.cell_data.keys():
        values = np.asarray(grid.cell_data[name])
        shape = (nz, ny, nx, 3) if values.ndim == 2 else (nz, ny, nx)
        out[name] = values.reshape(shape)
    out["origin"] = np.asarray(grid.origin)
    out["spacing"] = np.asarray(grid.spacing)
    return out
