"""`fix bgk/collision cells coupled ID`: cells and volumes from the CFD side.

A CFD stand-in (tests/peers/grid_cfd_peer.py, over real ZeroMQ sockets)
answers with the cells of a regular grid and no drag; the collisions must
then be those of `grid` on the same cells, to round-off, on 1, 2 and 4
ranks, and the same on 1, 2 and 4 ranks.
"""

import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import LiggghtsError, ParcelScene, read_dump, read_thermo, run_liggghts
from bgkcfd._scene import dump_commands, property_columns

PEER = Path(__file__).resolve().parent / "peers" / "grid_cfd_peer.py"
BOX, GRID = 0.01, (3, 3, 2)
COLUMNS = ["id", "vx", "vy", "vz", "mass", "radius"] + property_columns(1, True)
MODEL = "solid_density 2500 species 1 water 1000 thermal cp 4180"


def scene():
    return ParcelScene.random(np.random.default_rng(40), n=1500, box=BOX, nspecies=1, thermal=True)


def run(tmp_path, cells, nprocs=1, coupling=""):
    text = scene().commands(tmp_path) + coupling
    text += f"fix bgk all bgk/collision {cells} {MODEL}\nfix integr all nve/sphere\ntimestep 2e-5\n"
    text += "thermo_style custom step f_bgk[1] f_bgk[6] f_bgk[8] f_bgk[9] f_bgk[10]\nthermo_modify format float %.17g\n"
    # compared at step 60; one more step, because the coupling defers the exchange of a
    # run's last step (there, coupled cells are those of the step before)
    text += "thermo 10\n" + dump_commands("d", 60, "dump.txt", COLUMNS) + "run 61\n"
    (tmp_path / "in.scene").write_text(text)
    run_liggghts(tmp_path / "in.scene", nprocs=nprocs, timeout=120)
    return dict(read_dump(tmp_path / "dump.txt"))[60], read_thermo(tmp_path / "log.liggghts")[-1]


def run_coupled(tmp_path, nprocs):
    """The scene with `cells coupled` on nprocs DEM ranks, the grid peer answering."""
    endpoint = f"ipc:///tmp/bgkc-{uuid.uuid4().hex[:8]}-ch{{channel}}"
    peer = subprocess.Popen([sys.executable, str(PEER), "--endpoint", endpoint, "--interval", "1", "--box",
                             str(BOX), "--grid", *map(str, GRID), "--dem-ranks", str(nprocs)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        got = run(tmp_path, "cells coupled cfd", nprocs,
                  coupling=f"fix cfd all cfd/coupling every 1 endpoint {endpoint} timeout 20\n")
        assert peer.wait(timeout=30) == 0, peer.stdout.read()
    finally:
        peer.kill()
    return got


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi), pytest.param(4, marks=pytest.mark.mpi)])
def test_coupled_cells_equal_grid_cells(tmp_path, nprocs):
    ref, ref_th = run(tmp_path / "grid", f"grid {GRID[0]} {GRID[1]} {GRID[2]}")
    got, th = run_coupled(tmp_path / "coupled", nprocs)
    for col in COLUMNS:
        np.testing.assert_allclose(got[col], ref[col], rtol=1e-12, atol=0, err_msg=col)
    np.testing.assert_array_equal(th["bgk[8]"], ref_th["bgk[8]"])  # occupied cells
    assert ref_th["bgk[6]"][-1] < 0.99 * ref_th["bgk[6]"][0]  # collisions acted


@pytest.mark.mpi
def test_coupled_cells_on_1_2_and_4_ranks(tmp_path):
    """Owners by locality (the lowest rank with parcels in a cell) and sums only between the ranks
    that share cells: the same parcels on 1, 2 and 4 DEM ranks, to round-off."""
    one, one_th = run_coupled(tmp_path / "np1", 1)
    assert one_th["bgk[10]"][-1] == 0  # doubles the cell exchange moved: none on one rank
    for nprocs in (2, 4):
        got, th = run_coupled(tmp_path / f"np{nprocs}", nprocs)
        np.testing.assert_array_equal(got["id"], one["id"])
        for col in ["vx", "vy", "vz"] + [c for c in COLUMNS if c.startswith("f_")]:
            np.testing.assert_allclose(got[col], one[col], rtol=1e-12, atol=0, err_msg=f"{col} on {nprocs} ranks")
        np.testing.assert_array_equal(th["bgk[8]"], one_th["bgk[8]"])  # occupied cells: each counted once
        assert th["bgk[10]"][-1] > 0, f"{nprocs} ranks share no cells: the test would exchange nothing"


def test_coupled_needs_a_coupling_fix(tmp_path):
    text = scene().commands(tmp_path) + f"fix bgk all bgk/collision cells coupled nope {MODEL}\nrun 1\n"
    (tmp_path / "in.bad").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    assert "cells coupled: no fix with ID 'nope'" in err.value.message


@pytest.mark.parametrize("args,words", [
    ("cells", ["'cells' needs 2 values"]),
    ("cells grid cfd", ["cells = 'grid': expected 'coupled FIX-ID'"]),
    ("cells coupled cfd " + MODEL + " output c 10", ["output: per-cell VTK files need 'grid' cells"]),
])
def test_coupled_bad_input(tmp_path, args, words):
    text = scene().commands(tmp_path) + f"fix bgk all bgk/collision {args}\n"
    (tmp_path / "in.bad").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    for w in words:
        assert w in err.value.message
