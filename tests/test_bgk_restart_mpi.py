"""Restarts keep all per-parcel data; results do not depend on the rank count."""

import numpy as np
import pytest
from conftest import dump_film

from bgkcfd import ParcelScene, read_dump, run_liggghts
from bgkcfd._scene import dump_commands, property_columns

FIX = "fix bgk all bgk/collision grid 4 3 3 solid_density 2500 species 2 water 1000 ethanol 800 thermal cp 4180 2440"
COLUMNS = ["id", "x", "y", "z", "vx", "vy", "vz", "mass", "radius"] + property_columns(2, True)


def scene():
    return ParcelScene.random(np.random.default_rng(21), n=2000, box=0.01, nspecies=2, thermal=True, max_count=10)


def dynamics(extra=""):
    return (f"{FIX}{extra}\nfix integr all nve/sphere\ntimestep 2e-5\n"
            "thermo 10\n")


def final_state(path):
    (_, snap), = read_dump(path)
    return snap


def test_restart_continues_exactly(tmp_path):
    sc = scene()
    a = tmp_path / "a"
    text = sc.commands(a) + dynamics() + "run 30\nwrite_restart state.restart\nrun 30\n"
    text += "write_dump all custom final.txt " + " ".join(COLUMNS) + ' modify sort id format "' + \
        " ".join("%d" if c == "id" else "%.17g" for c in COLUMNS) + '"\n'
    (a / "in.a").write_text(text)
    run_liggghts(a / "in.a")

    # a new input, as a user writes it: read the restart, re-define fixes with the same IDs
    b = tmp_path / "b"
    b.mkdir()
    props = [ln for ln in sc.commands(b).splitlines() if "property/atom" in ln and ln.startswith("fix ")]
    text = ("atom_modify map array sort 1000 0.001\nread_restart ../a/state.restart\n"
            "neighbor 0.001 bin\nneigh_modify delay 0\ncommunicate single vel yes\npair_style none\n")
    text += "\n".join(props) + "\n" + dynamics() + "run 30\n"
    text += "write_dump all custom final.txt " + " ".join(COLUMNS) + ' modify sort id format "' + \
        " ".join("%d" if c == "id" else "%.17g" for c in COLUMNS) + '"\n'
    (b / "in.b").write_text(text)
    run_liggghts(b / "in.b")

    ref, got = final_state(a / "final.txt"), final_state(b / "final.txt")
    for col in COLUMNS:
        np.testing.assert_allclose(got[col], ref[col], rtol=1e-14, atol=0, err_msg=col)
    # the restart carried films and temperatures that differ between parcels
    assert np.ptp(dump_film(ref, 2)) > 0 and np.ptp(ref["f_tf"]) > 0


def run_ranks(tmp_path, nprocs, processors=""):
    sc = scene()
    text = sc.commands(tmp_path)
    if processors:
        text = text.replace("create_box 1 box", f"processors {processors}\ncreate_box 1 box")
    text += dynamics() + dump_commands("d", 50, "dump.txt", COLUMNS) + "run 100\n"
    (tmp_path / "in.scene").write_text(text)
    run_liggghts(tmp_path / "in.scene", nprocs=nprocs, timeout=300)
    return read_dump(tmp_path / "dump.txt")[-1][1]


@pytest.mark.mpi
@pytest.mark.parametrize("processors", ["2 1 1", "1 1 2"])
def test_same_result_on_one_and_two_ranks(tmp_path, processors):
    one = run_ranks(tmp_path / "one", 1)
    two = run_ranks(tmp_path / "two", 2, processors)
    for col in COLUMNS:
        scale = np.abs(one[col]).max()
        np.testing.assert_allclose(two[col], one[col], rtol=0, atol=1e-12 * scale, err_msg=col)
    assert np.ptp(one["vx"]) > 0
