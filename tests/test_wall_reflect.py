"""fix wall/reflect (LAMMPS' reflecting walls, which LIGGGHTS 3.8 lacks), on the real
LIGGGHTS through liggghts-bgk:

* a parcel bouncing between two walls follows the mirror path exactly, speeds
  and kinetic energy are unchanged;
* the fix's momentum output equals the total momentum change of the atoms
  (no other force acts), N_p-weighted through parcelCount, the same on 1 and 2
  ranks;
* a run continued from a restart file continues the momentum sum (written on
  2 ranks, read on 1 and 2) as the uninterrupted run has it;
* bad input stops before any step, naming the argument and what was expected.
"""

from __future__ import annotations

import numpy as np
import pytest

from bgkcfd import LiggghtsError, read_dump, read_thermo, run_liggghts

# id x y z vx vy vz: one parcel bounces in x between 0.2 and 0.8, others hit every wall
ATOMS = [(1, 0.5, 0.5, 0.5, 1.0, 0.0, 0.0), (2, 0.3, 0.7, 0.4, -2.5, 1.7, 3.1),
         (3, 0.7, 0.1, 0.2, 0.4, -3.3, -1.9), (4, 0.6, 0.4, 0.95, -1.1, 0.3, 2.7)]
NP = 3.0
MASS = 1000.0 * np.pi / 6 * 0.01**3


def scene(walls: str, steps: int = 1000, boundary: str = "f f f") -> str:
    lines = ["atom_style granular", "atom_modify map array sort 0 0", f"boundary {boundary}", "newton off",
             "communicate single vel yes", "units si", "region box block 0 1 0 1 0 1 units box", "create_box 1 box"]
    for i, x, y, z, *_ in ATOMS:
        lines.append(f"create_atoms 1 single {x} {y} {z} units box")
    lines += ["set group all diameter 0.01 density 1000"]
    lines += [f"set atom {i} vx {vx} vy {vy} vz {vz}" for i, *_, vx, vy, vz in ATOMS]
    lines += ["neighbor 0.01 bin", "pair_style none", f"fix pc all property/atom parcelCount scalar yes no no {NP}",
              "timestep 1e-3", "fix integr all nve/sphere", f"fix walls all wall/reflect {walls}",
              "compute px all reduce sum vx", "compute py all reduce sum vy", "compute pz all reduce sum vz",
              "compute ke all ke", "thermo_style custom step c_px c_py c_pz c_ke f_walls[1] f_walls[2] f_walls[3]",
              "thermo_modify format float %.17g", "thermo 100",
              "dump d all custom 100 dump.txt id x y z vx vy vz", "dump_modify d sort id format "
              "\"%d %.17g %.17g %.17g %.17g %.17g %.17g\"", f"run {steps}"]
    return "\n".join(lines) + "\n"


WALLS = "xlo 0.2 xhi 0.8 ylo EDGE yhi EDGE zlo 0.1 zhi EDGE"


@pytest.mark.parametrize("nprocs", [1, 2])
def test_reflection_and_momentum(tmp_path, nprocs) -> None:
    (tmp_path / "in.walls").write_text(scene(WALLS))
    run_liggghts(tmp_path / "in.walls", nprocs=nprocs)
    th = read_thermo(tmp_path / "log.liggghts")[-1]
    snaps = read_dump(tmp_path / "dump.txt")
    v0 = np.array([a[4:] for a in ATOMS])
    for step, c in snaps:
        pos = np.column_stack([c["x"], c["y"], c["z"]])
        vel = np.column_stack([c["vx"], c["vy"], c["vz"]])
        assert np.all(pos[:, 0] >= 0.2) and np.all(pos[:, 0] <= 0.8) and np.all(pos[:, 2] >= 0.1)
        assert np.all((pos >= 0) & (pos <= 1))
        # reflection only flips signs: |v| per component unchanged, exactly
        assert np.array_equal(np.abs(vel), np.abs(v0))
        # parcel 1: 1 m/s from 0.5 between 0.2 and 0.8 (period 1.2 s); the mirror path
        t = step * 1e-3
        s = (0.5 - 0.2 + t) % 1.2
        assert c["x"][0] == pytest.approx(0.2 + (s if s <= 0.6 else 1.2 - s), abs=1e-12)
    assert np.allclose(th["ke"], th["ke"][0], rtol=1e-14)
    # momentum from the walls = change of the atoms' momentum (per particle sums x N_p x m)
    for d, name in enumerate(("px", "py", "pz")):
        change = NP * MASS * (th[name] - th[name][0])
        assert np.allclose(th[f"walls[{d + 1}]"], change, rtol=1e-12, atol=1e-18)
    assert np.abs(th["walls[1]"]).max() > 0 and np.abs(th["walls[3]"]).max() > 0


def restart_scene(walls: str, *, first: int, second: int) -> tuple[str, str]:
    """The scene run for ``first`` steps and written to a restart file; its continuation for ``second`` steps."""
    head = scene(walls, steps=first).replace(f"run {first}\n", f"run {first}\nwrite_restart restart.*\n")
    cont = "\n".join([
        "atom_modify map array sort 0 0", "newton off", "communicate single vel yes", "units si",
        f"read_restart restart.{first}", "neighbor 0.01 bin", "pair_style none",
        f"fix pc all property/atom parcelCount scalar yes no no {NP}", "timestep 1e-3",
        "fix integr all nve/sphere", f"fix walls all wall/reflect {walls}",
        "thermo_style custom step f_walls[1] f_walls[2] f_walls[3]", "thermo_modify format float %.17g",
        "thermo 100", f"run {second}"]) + "\n"
    return head, cont


@pytest.mark.parametrize("nprocs_after", [1, 2])
def test_restart_continues_the_momentum_sum(tmp_path, nprocs_after) -> None:
    whole, part = tmp_path / "whole", tmp_path / "part"
    whole.mkdir(), part.mkdir()
    (whole / "in.walls").write_text(scene(WALLS, steps=1000))
    run_liggghts(whole / "in.walls", nprocs=2)
    head, cont = restart_scene(WALLS, first=600, second=400)
    (part / "in.head").write_text(head)
    (part / "in.cont").write_text(cont)
    run_liggghts(part / "in.head", nprocs=2)
    run_liggghts(part / "in.cont", nprocs=nprocs_after, log="log.cont")
    at_600 = read_thermo(part / "log.liggghts")[-1]
    after = read_thermo(part / "log.cont")[-1]
    ref = read_thermo(whole / "log.liggghts")[-1]
    assert after["Step"][0] == 600 and after["Step"][-1] == 1000
    for d in (1, 2, 3):
        name = f"walls[{d}]"
        # the continued run starts from the sum written at step 600, not from 0
        assert after[name][0] == pytest.approx(at_600[name][-1], rel=1e-14, abs=1e-20)
        assert after[name][-1] == pytest.approx(ref[name][-1], rel=1e-12, abs=1e-18)
    assert np.abs(at_600["walls[1]"][-1]) > 0 and after["walls[1]"][-1] != after["walls[1]"][0]


ERRORS = [
    ("", "needs at least one wall"),
    ("xlo", "keyword 'xlo' needs 1 value (EDGE or a position), got 0"),
    ("xlo 0.2 xlo 0.3", "xlo given twice"),
    ("xlo 0.7 xhi 0.3", "xlo = 0.7 must be below xhi = 0.3"),
    ("zhi 1.5", "zhi = '1.5': expected a real number in [0, 1]"),
    ("ylo abc", "ylo = 'abc': expected a real number in [0, 1]"),
    ("xlo EDGE units lattice", "units = 'lattice': not supported, positions are in box units"),
    ("xlo EDGE sides 2", "unknown keyword 'sides' (expected xlo, xhi, ylo, yhi, zlo, zhi or units)"),
]


@pytest.mark.parametrize("walls,words", ERRORS)
def test_bad_input(tmp_path, walls, words) -> None:
    (tmp_path / "in.bad").write_text(scene(walls, steps=10))
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    assert f"fix wall/reflect: {words}" in err.value.message
    assert "Step" not in err.value.output


def test_periodic_dimension_refused(tmp_path) -> None:
    (tmp_path / "in.bad").write_text(scene("xlo EDGE zlo 0.1", steps=10, boundary="f f p"))
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    assert "fix wall/reflect: zlo: the box is periodic in z, a wall needs a fixed boundary" in err.value.message
