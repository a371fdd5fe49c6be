"""The per-atom array (cell id, tau_coll, u_eq) is written only on the steps it can be read: keyword peratom.

`peratom yes` writes it at every collision step; the default `auto` writes it on
output steps, at a run's last collision step and, when a fix may read it
between outputs, at every collision step. Every reader must see the same
values in both modes, and the mode must not change the parcels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bgkcfd import LiggghtsError, ParcelScene, read_dump, read_thermo, run_liggghts
from bgkcfd._scene import dump_commands, property_columns

FIX = "grid 4 3 2 solid_density 2500 species 1 water 1000 thermal cp 4180 every 2"
ARRAY = [f"f_bgk[{k}]" for k in range(1, 6)]
STATE = ["x", "y", "z", "vx", "vy", "vz", "mass", "radius"] + property_columns(1, True)
WRITES = "bgk[13]"  # global value NS+12: collision steps of the run that wrote the array (thermo drops "f_")


def deck(workdir: Path, fix_args: str, body: str) -> Path:
    """Input: 600 random wet parcels, `fix bgk ... <fix_args>`, nve/sphere, thermo at the
    first and last step only, then `body` (readers and runs)."""
    sc = ParcelScene.random(np.random.default_rng(41), n=600, box=0.01, nspecies=1, thermal=True)
    text = sc.commands(workdir)
    text += f"fix bgk all bgk/collision {fix_args}\n"
    text += "fix integr all nve/sphere\ntimestep 1e-5\n"
    text += "thermo_style custom step f_bgk[1] f_bgk[2] f_bgk[3] f_bgk[4] f_bgk[13]\n"
    text += "thermo_modify format float %.17g\n"
    text += "thermo 1000\n" + body
    path = workdir / "in.peratom"
    path.write_text(text)
    return path


def run_mode(tmp_path: Path, mode: str, body: str, nprocs: int = 1) -> Path:
    workdir = tmp_path / mode.replace(" ", "_")
    workdir.mkdir()
    run_liggghts(deck(workdir, f"{FIX} peratom {mode}", body), nprocs=nprocs)
    return workdir


def writes(workdir: Path) -> list[int]:
    """The array's write count at the end of each run with the fix's thermo (its last row)."""
    return [int(b[WRITES][-1]) for b in read_thermo(workdir / "log.liggghts") if WRITES in b]


def assert_same_dumps(a: Path, b: Path) -> list[tuple[int, dict[str, np.ndarray]]]:
    """Both dump files hold the same snapshots, bitwise; returns those of `a`."""
    da, db = read_dump(a), read_dump(b)
    assert [s for s, _ in da] == [s for s, _ in db]
    for (step, x), (_, y) in zip(da, db):
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k], err_msg=f"{k} at step {step}")
    return da


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_dumps_see_the_values_of_writing_every_step(tmp_path, nprocs):
    """A dump of f_ID[1..5] every 4 steps (collisions every 2, no thermo in between) and,
    after a run that ends one step after a collision step that is no output step, a dump
    at the next run's start: auto shows what peratom yes shows."""
    body = dump_commands("d", 4, "dump.txt", ["id"] + STATE + ARRAY)
    body += "run 23\n"  # last collision step 22: neither a dump nor a thermo step
    body += dump_commands("e", 2, "start.txt", ["id"] + ARRAY)
    body += "dump_modify e first yes\nrun 0\n"
    yes = run_mode(tmp_path, "yes", body, nprocs)
    auto = run_mode(tmp_path, "auto", body, nprocs)
    snaps = assert_same_dumps(yes / "dump.txt", auto / "dump.txt")
    assert [s for s, _ in snaps] == [0, 4, 8, 12, 16, 20]
    # the array was written on those steps: every parcel in a cell, u_eq of moving cells
    for step, snap in snaps[1:]:
        assert (snap["f_bgk[1]"] >= 0).all() and (snap["f_bgk[2]"] > 0).all(), step
        assert np.abs(snap["f_bgk[3]"]).max() > 0, step
    # auto wrote on the dump steps 4 ... 20 and on step 22; yes on every collision step
    assert writes(auto) == [6, 0] and writes(yes) == [11, 0]
    start = assert_same_dumps(yes / "start.txt", auto / "start.txt")
    assert [s for s, _ in start] == [23]
    # tau_coll of step 22 (u_rms decays at each collision step), not that of the last dump step 20
    _, last = snaps[-1]
    assert (start[0][1]["f_bgk[2]"] != last["f_bgk[2]"]).all()


def test_fix_reading_between_outputs_sees_every_collision_step(tmp_path):
    """fix ave/atom samples f_ID[2..3] on steps without any output: auto writes the array
    on every collision step for it, so the averages equal those of peratom yes."""
    body = "fix avg all ave/atom 2 3 6 f_bgk[2] f_bgk[3]\n"
    body += dump_commands("d", 12, "dump.txt", ["id", "vx", "f_avg[1]", "f_avg[2]"])
    body += "run 24\n"
    yes = run_mode(tmp_path, "yes", body)
    auto = run_mode(tmp_path, "auto", body)
    snaps = assert_same_dumps(yes / "dump.txt", auto / "dump.txt")
    assert [s for s, _ in snaps] == [0, 12, 24]
    assert (snaps[-1][1]["f_avg[1]"] > 0).all()
    assert writes(auto) == writes(yes) == [12]


def test_runs_without_readers_move_parcels_identically(tmp_path):
    """No reader of the array: auto and no write nothing (auto: only at the last collision
    step), and the parcels end where peratom yes puts them, bitwise."""
    body = "run 30\n" + dump_commands("d", 1, "end.txt", ["id"] + STATE) + "run 0\n"
    yes = run_mode(tmp_path, "yes", body)
    assert writes(yes) == [15, 0]
    for mode, count in (("auto", 1), ("no", 0)):
        other = run_mode(tmp_path, mode, body)
        snaps = assert_same_dumps(yes / "end.txt", other / "end.txt")
        assert [s for s, _ in snaps] == [30]
        assert writes(other) == [count, 0], mode


@pytest.mark.parametrize("reader,words", [
    ("dump d all custom 2 dump.txt id f_bgk[1]\n", ["Dump custom fix does not compute per-atom info"]),
    ("compute tau all reduce ave f_bgk[2]\n", ["Compute reduce fix calculates global values"]),
])
def test_peratom_no_refuses_readers(tmp_path, reader, words):
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(deck(tmp_path, f"{FIX} peratom no", reader + "run 4\n"))
    for w in words:
        assert w in err.value.output, err.value.output[-2000:]


@pytest.mark.parametrize("args,words", [
    ("peratom", ["'peratom' needs 1 value", "auto | yes | no"]),
    ("peratom sometimes", ["peratom = 'sometimes'", "expected 'auto', 'yes' or 'no'"]),
])
def test_bad_peratom_value(tmp_path, args, words):
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(deck(tmp_path, f"{FIX} {args}", "run 4\n"))
    for w in words:
        assert w in err.value.message, err.value.message
