"""The cell maps of fix bgk/collision and the exchange of cell sums, as C++ unit tests.

``bgk-cell-tests`` (liggghts-fix/tests/test_cell_maps.cpp, built beside
``liggghts-bgk``) checks the grid map (slot, cell id, owner and inverse
volume of known positions, on box faces, outside the box, on processor
grids of its own), the coupled map (cells, owners and volumes from given
CFD cell ids and volumes) and the exchange delivering every cell's sums to
its owner and back, here on 1, 2 and 4 MPI ranks.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from bgkcfd import find_launcher
from bgkcfd._liggghts import mpi_environment

TIMEOUT = 120.0  # s; a rank waiting for another that failed is killed


@pytest.fixture(scope="module")
def cell_tests() -> Path:
    exe = find_launcher().resolve().parent / "bgk-cell-tests"
    # libgtest-dev is in liggghts-fix/DEBIAN-PACKAGES: a missing test binary is a failed set-up
    assert exe.is_file(), f"{exe} was not built (GoogleTest, libgtest-dev, missing at configure time?)"
    return exe


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi), pytest.param(4, marks=pytest.mark.mpi)])
def test_cell_maps_and_exchange(cell_tests: Path, nprocs: int) -> None:
    cmd = [str(cell_tests), "--gtest_color=no"]
    if nprocs > 1:
        cmd = ["mpirun", "-np", str(nprocs)] + cmd
    out = subprocess.run(cmd, env=mpi_environment(), capture_output=True, text=True, timeout=TIMEOUT)
    report = out.stdout + out.stderr
    assert out.returncode == 0, report[-5000:]
    assert f"ranks: {nprocs}, passed on every rank" in out.stdout, report[-5000:]
    assert "[  PASSED  ]" in out.stdout and "FAILED" not in out.stdout, report[-5000:]
