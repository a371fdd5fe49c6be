"""Outputs: per-cell VTK files (read with pyvista), per-atom array, launcher behaviour."""

import re
import subprocess

import numpy as np
import pytest
from conftest import dump_film, run_scene
from reference_model import Model, Parcels, cell_index, cell_state

from bgkcfd import ParcelScene, find_launcher, read_cells, run_liggghts
from bgkcfd._liggghts import mpi_environment

GRID = (4, 3, 2)
BOX = 0.01


def test_cell_files_match_parcel_data(tmp_path):
    sc = ParcelScene.random(np.random.default_rng(30), n=800, box=BOX, nspecies=1, thermal=True)
    run = run_scene(tmp_path, sc, "grid 4 3 2 solid_density 2500 species 1 water 1000 thermal cp 4180 "
                    "output cells 5", steps=5, dt=1e-4, dump_every=5)
    cells = read_cells(tmp_path / "cells_5.vtk")
    expected = {"theta_p", "theta_s", "theta_cp", "u_rms", "tau_coll", "tau_u", "tau_t", "u_eq",
                "phi_water", "T_f_eq", "sigma_hat", "parcels"}
    assert expected <= set(cells)
    assert cells["parcels"].shape == (2, 3, 4)
    assert cells["parcels"].sum() == 800
    np.testing.assert_allclose(cells["spacing"], np.array([BOX / 4, BOX / 3, BOX / 2]))

    # every cell against the numpy reference, from the dumped state at the same step
    _, snap = run.dumps[-1]
    x = np.stack([snap["x"], snap["y"], snap["z"]], axis=1)
    ids = cell_index(x, np.zeros(3), np.full(3, BOX), GRID)
    p = Parcels(snap["f_pc"], snap["f_ms"], dump_film(snap, 1),
                np.stack([snap["vx"], snap["vy"], snap["vz"]], axis=1), snap["f_tf"])
    m = Model(solid_density=2500.0, film_density=np.array([1000.0]), cp=np.array([4180.0]))
    volume = BOX**3 / np.prod(GRID)
    for c in np.unique(ids):
        k, rest = divmod(c, GRID[0] * GRID[1])
        j, i = divmod(rest, GRID[0])
        mask = ids == c
        sub = Parcels(p.count[mask], p.solid[mask], p.film[mask], p.velocity[mask], p.temp[mask])
        s = cell_state(sub, m, volume)
        np.testing.assert_allclose(cells["u_eq"][k, j, i], s["u_eq"], rtol=1e-12)
        np.testing.assert_allclose(cells["u_rms"][k, j, i], s["u_rms"], rtol=1e-10)
        np.testing.assert_allclose(cells["theta_p"][k, j, i], s["theta_p"], rtol=1e-12)
        np.testing.assert_allclose(cells["phi_water"][k, j, i], s["phi_i"][0], rtol=1e-12)
        np.testing.assert_allclose(cells["T_f_eq"][k, j, i], s["t_eq"], rtol=1e-12)
        freq = s["u_rms"] / s["r32"] * s["theta_p"] * s["theta_cp"] / (s["theta_cp"] - s["theta_p"])
        np.testing.assert_allclose(cells["tau_coll"][k, j, i], 1 / freq, rtol=1e-10)
        assert cells["parcels"][k, j, i] == mask.sum()
    # per-atom array: cell id, tau_coll, u_eq of the collision step (pre-step state, so only ids compared)
    np.testing.assert_array_equal(snap["f_bgk[1]"], ids)


def test_empty_cells_in_files(tmp_path):
    rng = np.random.default_rng(31)
    sc = ParcelScene.random(rng, n=100, box=BOX)
    sc.positions *= 0.2  # all in the corner cell(s)
    run_scene(tmp_path, sc, "grid 10 10 10 solid_density 2500 output c 1", steps=1)
    cells = read_cells(tmp_path / "c_1.vtk")
    empty = cells["parcels"] == 0
    assert empty.sum() == 1000 - 8
    assert (cells["tau_coll"][empty] == -1).all()
    assert (cells["theta_p"][empty] == 0).all()
    assert np.isfinite(np.concatenate([np.ravel(v) for v in cells.values()])).all()


BOX_CMDS = "units si\natom_style granular\nregion b block 0 1 0 1 0 1\ncreate_box 1 b\n"


@pytest.mark.parametrize("bad,words", [
    # error->one: LIGGGHTS calls MPI_Abort right after printing
    ("create_atoms 1 random 10 2000 NULL\n", ["ERROR on proc 0", "random seed"]),
    # error->all from this project's fix
    ("fix x all bgk/collision grid 1\n", ["ERROR", "fix bgk/collision", "'grid' needs 3 values"]),
])
def test_errors_visible_through_a_pipe(tmp_path, bad, words):
    """The launcher's line-buffered stdout shows LIGGGHTS' error even when piped."""
    (tmp_path / "in.bad").write_text(BOX_CMDS + bad)
    proc = subprocess.run(f"{find_launcher()} -in in.bad | cat", shell=True, cwd=tmp_path,
                          capture_output=True, text=True, errors="replace", env=mpi_environment(), timeout=60)
    for w in words:
        assert w in proc.stdout, proc.stdout


def test_launcher_accepts_liggghts_options(tmp_path):
    (tmp_path / "in.var").write_text("print \"value=${v}\"\n")
    proc = subprocess.run([str(find_launcher()), "-in", "in.var", "-var", "v", "42", "-echo", "screen",
                           "-log", "my.log"], cwd=tmp_path, capture_output=True, text=True,
                          env=mpi_environment(), timeout=60)
    assert proc.returncode == 0
    assert "value=42" in proc.stdout
    assert 'print "value=${v}"' in proc.stdout  # -echo screen
    assert "value=42" in (tmp_path / "my.log").read_text()


@pytest.mark.parametrize("flag", ["-h", "-help"])
def test_help_lists_the_added_styles(tmp_path, flag):
    """-h prints LIGGGHTS' help and styles, then the styles of this project in the same layout."""
    proc = subprocess.run([str(find_launcher()), flag], cwd=tmp_path, capture_output=True, text=True,
                          env=mpi_environment(), timeout=60)
    lines = proc.stdout.splitlines()
    assert "-help                       : print this help message (-h)" in lines
    assert "* Fix styles" in lines  # LIGGGHTS' own list, before ours
    ours = lines.index("* Fix styles added by liggghts-bgk")
    assert ours > lines.index("* Fix styles")
    assert lines[ours + 1] == ""
    assert lines[ours + 2].split() == ["bgk/collision", "cfd/coupling", "wall/reflect"]
    assert lines[ours + 2] == "".join(f"{name:<32}" for name in ("bgk/collision", "cfd/coupling", "wall/reflect"))
    assert lines[ours + 3:] == []
    # LIGGGHTS' list is of the styles it was compiled with: none of ours
    assert "bgk/collision" not in "\n".join(lines[:ours])


@pytest.mark.mpi
def test_launcher_under_mpirun(tmp_path):
    (tmp_path / "in.np").write_text("units si\natom_style granular\nregion b block 0 1 0 1 0 1\n"
                                    "create_box 1 b\n")
    run = run_liggghts(tmp_path / "in.np", nprocs=2)
    assert re.search(r"(2 by 1 by 1|1 by 2 by 1|1 by 1 by 2) MPI processor grid", run.output)
