"""Orchestration, cases and validation for the BGK collision model.

Public API
----------
run_liggghts
    Run ``liggghts-bgk`` on an input script and return its log.
LiggghtsError
    Raised when LIGGGHTS stops with an error; carries its message.
read_thermo
    Thermo columns of a LIGGGHTS log as numpy arrays.
read_dump
    Per-atom columns of a LIGGGHTS ``dump custom`` file.
read_cells
    Per-cell fields written by ``fix bgk/collision ... output``.
cell_measures, CellMeasures
    Per-cell u_eq, u_rms, phi, sigma-hat ... of parcels assigned to cells (a dump), as the fix defines them.
ParcelScene
    A closed set of parcels written as a LIGGGHTS input.
run_coupled, load_case, CoupledRunError
    Run a coupled LIGGGHTS + OpenFOAM case folder (``coupled.toml``), or restart it.
latest_checkpoint, run_logs
    The checkpoint a restart continues from; the logs of a run and the runs before it.
run_openfoam, mpi_environment
    Run an OpenFOAM command in a case; the environment MPI runs need here (root, oversubscription).
dump_commands, machine_info, provenance
    A full-precision ``dump custom``; the machine a result was measured on; what made a results file
    (command, commit, machine, load) for its JSON.
__version__
    The package's version (its metadata, from ``pyproject.toml``).
replace_block
    Replace a marked block of a Markdown report with text rendered from results.
"""

from ._cells import read_cells
from ._coupled import CoupledRunError, latest_checkpoint, load_case, run_coupled, run_logs, run_openfoam
from ._liggghts import (LiggghtsError, LiggghtsRun, find_launcher, mpi_environment, read_dump, read_thermo,
                        run_liggghts)
from ._machine import machine_info, provenance
from ._measures import CellMeasures, cell_measures
from ._report import replace_block
from ._scene import ParcelScene, dump_commands
from ._version import __version__

__all__ = [
    "__version__",
    "CellMeasures",
    "CoupledRunError",
    "LiggghtsError",
    "LiggghtsRun",
    "ParcelScene",
    "cell_measures",
    "dump_commands",
    "find_launcher",
    "latest_checkpoint",
    "load_case",
    "machine_info",
    "mpi_environment",
    "provenance",
    "read_cells",
    "read_dump",
    "read_thermo",
    "replace_block",
    "run_coupled",
    "run_liggghts",
    "run_logs",
    "run_openfoam",
]
