"""Reading the cell values of the fields an OpenFOAM case writes in ASCII (``<case>/<time>/<field>``)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["read_cell_field", "write_times"]

_UNIFORM = re.compile(r"internalField\s+uniform\s+([^;]+);")
_NONUNIFORM = re.compile(r"internalField\s+nonuniform\s+List<scalar>\s*(\d+)\s*\(")


def read_cell_field(path: str | Path, cells: int) -> np.ndarray:
    """The cell values (``internalField``) of an ASCII volScalarField.

    Parameters
    ----------
    path
        The field file, e.g. ``cfd/1.2/thetaParcels``.
    cells
        Number of cells of the mesh (a ``uniform`` field holds one value for all of them).

    Returns
    -------
    numpy.ndarray
        One value per cell, in the mesh's cell order.

    Raises
    ------
    ValueError
        No scalar ``internalField``, or a list of another length than ``cells``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "theta"
    >>> _ = f.write_text("internalField   nonuniform List<scalar> \\n3\\n(\\n0.1\\n0.2\\n0.3\\n)\\n;\\n")
    >>> read_cell_field(f, 3).tolist()
    [0.1, 0.2, 0.3]
    """
    path = Path(path)
    text = path.read_text()
    uniform = _UNIFORM.search(text)
    if uniform:
        return np.full(cells, float(uniform.group(1)))
    listed = _NONUNIFORM.search(text)
    if not listed:
        raise ValueError(f"{path}: no scalar internalField (expected 'uniform V;' or 'nonuniform List<scalar> N (...)')")
    count = int(listed.group(1))
    end = text.index(")", listed.end())
    values = np.array(text[listed.end():end].split(), dtype=float)
    if count != cells or len(values) != cells:
        raise ValueError(f"{path}: internalField of {count} values ({len(values)} read): expected {cells}, one per "
                         "cell of the mesh")
    return values


def write_times(case: str | Path, field: str, *, t_from: float = -np.inf) -> list[tuple[float, Path]]:
    """The time folders of a case that hold ``field``, at t >= ``t_from``, in time order.

    Parameters
    ----------
    case
        The OpenFOAM case folder.
    field
        A field name, e.g. ``thetaParcels``.
    t_from
        Earliest time [s].

    Returns
    -------
    list of (float, Path)
        Time and the field file at that time.
    """
    found = []
    for folder in Path(case).iterdir():
        try:
            time = float(folder.name)
        except ValueError:
            continue
        if time >= t_from - 1e-9 and (folder / field).is_file():
            found.append((time, folder / field))
    return sorted(found)
