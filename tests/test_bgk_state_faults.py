"""State that goes wrong during or between runs: fix bgk/collision stops with a clear error.

Positions and velocities that no cell can hold, boxes that move under a fixed
grid, grids that cannot fit in memory, fix order, inserted parcels across run
boundaries and restarts, and restart files read into a different input. All
on real liggghts-bgk runs.
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import LiggghtsError, LiggghtsRun, ParcelScene, read_dump, read_thermo, run_liggghts

FIX = "fix bgk all bgk/collision grid 4 4 4 solid_density 2500 species 1 water 1000"
DYNAMICS = "fix integr all nve/sphere\ntimestep 1e-5\nthermo 1\n"
BOX = "[0, 0.01] x [0, 0.01] x [0, 0.01]"
M_CORE = 2500.0 * 4.0 / 3.0 * np.pi * 1e-4**3  # core of the particle templates below


def scene(n: int = 20, nspecies: int = 1) -> ParcelScene:
    return ParcelScene.random(np.random.default_rng(2), n=n, box=0.01, nspecies=nspecies)


def deck(workdir: Path, body: str, *, sc: ParcelScene | None = None,
         edit: Callable[[str], str] = lambda text: text, fix: str = FIX) -> str:
    """The scene's commands (through `edit`), `fix`, nve/sphere, then `body` (the runs)."""
    sc = sc or scene()
    return edit(sc.commands(workdir)) + fix + "\n" + DYNAMICS + body


def run_fails(workdir: Path, text: str, nprocs: int = 1) -> LiggghtsError:
    """Run `text`, which must stop with an error of this fix."""
    (workdir / "in.deck").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(workdir / "in.deck", nprocs=nprocs, timeout=120)
    assert "fix bgk/collision" in err.value.message, err.value.output[-3000:]
    return err.value


def run_ok(workdir: Path, text: str, nprocs: int = 1) -> LiggghtsRun:
    (workdir / "in.deck").write_text(text)
    return run_liggghts(workdir / "in.deck", nprocs=nprocs, timeout=300)


def steps_run(output: str) -> list[int]:
    """Steps of the thermo rows printed by the last run (thermo 1: the steps done)."""
    header = output.rfind("Step")
    steps = []
    for line in output[header:].splitlines()[1:] if header >= 0 else []:
        if not re.match(r"\s*\d+(\s+\S+)*\s*$", line) or not line.split()[0].isdigit():
            break
        steps.append(int(line.split()[0]))
    return steps


# ---------------------------------------------------------------- positions and velocities


def test_non_finite_position_at_the_start_of_a_run(tmp_path):
    """A NaN coordinate (set from an atom-style variable) is an error naming the atom, before
    any step; binning it (static_cast<int>(NaN)) would be undefined behaviour."""
    body = "variable bad atom (1e308*10)-(1e308*10)\nset atom 5 x v_bad\nrun 5\n"
    err = run_fails(tmp_path, deck(tmp_path, body))
    assert "atom 5: position (" in err.message and "nan" in err.message
    assert f"is not finite (box {BOX})" in err.message
    assert steps_run(err.output) == [0], "no step may run"


def test_runaway_position_during_a_run(tmp_path):
    """A parcel ten metres outside a 1 cm box (no re-neighboring in between) is an error
    naming its position and velocity, not clamped or wrapped into some cell to collide there."""
    body = "neigh_modify every 100 check no\nset atom 5 vx 1e6\nrun 5\n"
    err = run_fails(tmp_path, deck(tmp_path, body))
    assert "atom 5 at step 1: position (10.00" in err.message
    assert f"lies more than one box length outside the box {BOX}" in err.message
    assert "velocity (1e+06," in err.message


def test_infinite_force_during_a_run(tmp_path):
    """From step 3 on, atom 5 feels an infinite force (two 1e308 halves): its
    velocity becomes inf at step 3, an error at that step (the cell's tau would be
    NaN and silently take the cell out of the collisions)."""
    body = ("group one id 5\nvariable fx equal (step>=3)*1e308+(step>=3)*1e308\n"
            "fix push one addforce v_fx 0 0\nrun 6\n")
    err = run_fails(tmp_path, deck(tmp_path, body))
    assert "atom 5 at step 3: velocity (inf, " in err.message
    assert "is not finite" in err.message
    assert max(steps_run(err.output)) == 2, "the error comes at the step the velocity became inf"


# ---------------------------------------------------------------- boxes under a fixed grid


@pytest.mark.parametrize("boundary", ["m m m", "p p s", "p fm p"])
def test_shrink_wrapped_boundaries_refused(tmp_path, boundary):
    """Shrink-wrapping re-fits the box to the atoms at every re-neighboring, which would
    move the "fixed" grid and change its cell size during the run: refused."""
    text = deck(tmp_path, "run 5\n", edit=lambda t: t.replace("boundary p p p", f"boundary {boundary}"))
    err = run_fails(tmp_path, text)
    assert f"shrink-wrapped boundaries ('boundary {boundary}')" in err.message
    assert "grid cells need a fixed box" in err.message
    assert steps_run(err.output) == [0]


def test_box_made_triclinic_between_runs_refused(tmp_path):
    err = run_fails(tmp_path, deck(tmp_path, "run 2\nchange_box all triclinic\nrun 2\n"))
    assert "does not support triclinic boxes" in err.message
    assert "change_box" in err.message


def test_box_changed_between_runs_refused(tmp_path):
    err = run_fails(tmp_path, deck(tmp_path, "run 2\nchange_box all x final 0 0.02 units box\nrun 2\n"))
    assert (f"the box changed from {BOX} (the fix's first run) to [0, 0.02] x [0, 0.01] x [0, 0.01] "
            "at step 2") in err.message
    assert "unfix" in err.message


def test_box_changing_fix_refused(tmp_path):
    err = run_fails(tmp_path, deck(tmp_path, "fix grow all deform 1 x final 0 0.02 units box\nrun 2\n"))
    assert "fix grow (deform) changes the box during the run" in err.message


# ---------------------------------------------------------------- memory


def test_grid_too_large_for_memory_refused(tmp_path):
    """2e9 cells (the largest grid accepted) need hundreds of GB on one rank:
    refused with the memory they need, before any step (not std::bad_alloc at the
    first step)."""
    fix = FIX.replace("grid 4 4 4", "grid 2000 1000 1000")
    err = run_fails(tmp_path, deck(tmp_path, "run 2\n", fix=fix))
    m = re.search(r"grid 2000 1000 1000 \(2000000000 cells\) does not fit in memory: rank 0 stores "
                  r"2000000000 cells of (\d+) bytes, ([\d.e+]+) GB.* of the ([\d.e+]+) GB available", err.message)
    assert m, err.message
    per_cell, needed, available = int(m[1]), float(m[2]), float(m[3])
    assert per_cell > 200 and needed == pytest.approx(2e9 * per_cell * 1e-9, rel=1e-2) and needed > available
    assert steps_run(err.output) == [0]


def test_cell_files_beyond_mpi_int_counts_refused(tmp_path):
    """Rank 0 gathers the cell files with MPI's int counts: a grid whose files need more than INT_MAX values is
    refused at setup with the count (2e8 cells x 14 values), before any step and before the memory check."""
    fix = FIX.replace("grid 4 4 4", "grid 1000 1000 200") + " output cells 10"
    err = run_fails(tmp_path, deck(tmp_path, "run 2\n", fix=fix))
    assert ("output: per-cell files of 200000000 cells need 2800000000 values gathered on one rank, more than "
            "MPI's int counts (2147483647) allow: use a coarser grid or no 'output'") in err.message, err.message
    assert steps_run(err.output) == [0]


def memory_lines(output: str) -> list[float]:
    """'Memory usage per processor' of rank 0 at each run's setup [MB]."""
    return [float(x) for x in re.findall(r"Memory usage per processor = ([\d.e+]+) Mbytes", output)]


@pytest.mark.mpi
def test_cell_window_shrinks_after_parcels_wrap_a_periodic_seam(tmp_path):
    """Rank 0 owns the low-x half of a periodic 100 x 20 x 20 grid. Its parcels
    drift across x = 0: until LIGGGHTS wraps them to rank 1 at the next
    re-neighboring they sit in cells of the far end, so rank 0's dense window
    grows to the whole grid. It shrinks back within 50 passes, and does not stay
    that large for the rest of the simulation."""
    rng = np.random.default_rng(5)
    n = 200
    positions = np.column_stack([rng.uniform(2e-4, 4e-4, n), rng.uniform(0, 0.01, n), rng.uniform(0, 0.01, n)])
    sc = ParcelScene(box_lo=(0.0, 0.0, 0.0), box_hi=(0.01, 0.01, 0.01), positions=positions,
                     velocities=np.tile([-1.0, 0.0, 0.0], (n, 1)), parcel_count=np.ones(n),
                     solid_mass=np.full(n, M_CORE))
    text = sc.commands(tmp_path).replace("create_box 1 box", "processors 2 1 1\ncreate_box 1 box")
    text += "fix bgk all bgk/collision grid 100 20 20 solid_density 2500\n" + DYNAMICS.replace("thermo 1", "thermo 0")
    # window of owned cells; parcels across the seam (steps 20-50); after re-neighboring moved them
    text += "run 1\nrun 0\nrun 39\nrun 0\nrun 200\nrun 0\n"
    run = run_ok(tmp_path, text, nprocs=2)
    mem = memory_lines(run.output)
    owned, wrapped, after = mem[2], mem[4], mem[6]  # at the setups of the three 'run 0'
    slot_bytes = 304  # a dry scene: 35 doubles, a cell id, an owner rank, a pass stamp, an active and a first-parcel entry per cell
    grown = (100 - 52) * 20 * 20 * slot_bytes / 2**20  # 52 = rank 0's 50 columns and the margin of 2
    assert wrapped - owned == pytest.approx(grown, rel=0.05), mem
    assert after == pytest.approx(owned, abs=0.05 * grown), mem


# ---------------------------------------------------------------- diagnostics


@pytest.mark.mpi
def test_exchange_traffic_counted_once_per_collision_step(tmp_path):
    """f_ID[NS+9] (doubles moved by the cell exchange in the last collision
    step) counts that step's exchange only, not the exchanges of the measure
    passes (thermo) since: thermo 1 and thermo 10 read the same value."""
    sc = ParcelScene.random(np.random.default_rng(21), n=2000, box=0.01, nspecies=1, max_count=10)
    values = {}
    for every in (1, 10):
        d = tmp_path / f"thermo{every}"
        text = sc.commands(d).replace("create_box 1 box", "processors 2 1 1\ncreate_box 1 box")
        text += FIX.replace("grid 4 4 4", "grid 6 3 3") + "\n"
        text += DYNAMICS.replace("thermo 1", f"thermo {every}")
        text += "thermo_style custom step f_bgk[10] f_bgk[11]\nthermo_modify format float %.17g\nrun 40\n"
        run_ok(d, text, nprocs=2)
        th = read_thermo(d / "log.liggghts")[-1]
        values[every] = dict(zip(th["Step"].astype(int), th["bgk[10]"]))
    common = [s for s in values[10] if s > 0]
    assert all(values[10][s] > 0 for s in common), values[10]
    assert [values[1][s] for s in common] == [values[10][s] for s in common]


# ---------------------------------------------------------------- fix order


def test_coupling_fix_defined_after_coupled_cells_refused(tmp_path):
    """fix cfd/coupling exchanges at end_of_step, as this fix collides: defined
    after it, the collisions used the cells of the exchange before. Refused at
    init, before the coupling's handshake (no CFD peer is needed)."""
    endpoint = f"ipc:///tmp/bgks-{uuid.uuid4().hex[:8]}-ch{{channel}}"
    fix = FIX.replace("grid 4 4 4", "cells coupled cfd")
    body = f"fix cfd all cfd/coupling every 10 endpoint {endpoint} timeout 5\nrun 5\n"
    err = run_fails(tmp_path, deck(tmp_path, body, fix=fix))
    assert "fix cfd (cfd/coupling) is defined after this fix bgk" in err.message
    assert "define fix cfd before fix bgk" in err.message


# ---------------------------------------------------------------- inserted parcels

INSERTION = """
atom_style granular
atom_modify map array sort 1000 0.001
boundary p p p
newton off
communicate single vel yes
units si
region box block 0 0.01 0 0.01 0 0.01 units box
create_box 1 box
neighbor 0.001 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 5e6
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.9
fix m4 all property/global coefficientFriction peratomtypepair 1 0.05
pair_style none
fix pc all property/atom parcelCount scalar yes no no 5
fix ms all property/atom solidMass scalar yes no no 0
fix mf all property/atom filmMass scalar yes no no 0
fix wet all particletemplate/sphere 67867967 atom_type 1 density constant 2500 radius constant 0.0001
fix dwet all particledistribution/discrete 86028121 1 wet 1.0
region ins block 0 0.01 0 0.01 0 0.01 units box
# all 200 wet parcels at step 51, between the collision steps 50 and 55
fix inswet all insert/rate/region seed 15485867 distributiontemplate dwet nparticles 200 &
    particlerate 2000000 set_property filmMass 2e-9 insert_every 50 start 51 overlapcheck no &
    vel uniform 0 0 0 1 1 1 region ins
fix bgk all bgk/collision grid 2 2 2 solid_density 2500 species 1 water 1000 every 5
fix integr all nve/sphere
timestep 1e-5
thermo_style custom step atoms
thermo 10
run 53
"""
FINAL = 'write_dump all custom final.txt id mass f_ms f_mf modify sort id format "%d %.17g %.17g %.17g"\n'
RESTARTED = """
atom_modify map array sort 1000 0.001
read_restart ../a/state.restart
neighbor 0.001 bin
neigh_modify delay 0
communicate single vel yes
pair_style none
fix pc all property/atom parcelCount scalar yes no no 5
fix ms all property/atom solidMass scalar yes no no 0
fix mf all property/atom filmMass scalar yes no no 0
fix bgk all bgk/collision grid 2 2 2 solid_density 2500 species 1 water 1000 every 5
fix integr all nve/sphere
timestep 1e-5
thermo 10
run 10
"""


@pytest.mark.parametrize("boundary", ["next run", "restart"])
def test_parcel_inserted_after_the_last_collision_step_gets_its_core(tmp_path, boundary):
    """With every 5, parcels inserted at step 51 of a 53-step run meet no pass
    before the run ends. Their new-parcel mark survives the next run's setup
    and restart files, so that setup gives them their core (else they would
    keep solidMass 0 and go on as coreless droplets)."""
    a = tmp_path / "a"
    a.mkdir()
    if boundary == "next run":
        (a / "in.ins").write_text(INSERTION + "run 10\n" + FINAL)
        run_liggghts(a / "in.ins", timeout=120)
        final = a / "final.txt"
    else:
        (a / "in.ins").write_text(INSERTION + "write_restart state.restart\n")
        run_liggghts(a / "in.ins", timeout=120)
        b = tmp_path / "b"
        b.mkdir()
        (b / "in.b").write_text(RESTARTED + FINAL)
        run_liggghts(b / "in.b", timeout=120)
        final = b / "final.txt"
    (_, snap), = read_dump(final)
    assert len(snap["id"]) == 200
    np.testing.assert_allclose(snap["f_ms"], M_CORE, rtol=1e-15)
    np.testing.assert_allclose(snap["mass"], snap["f_ms"] + snap["f_mf"], rtol=1e-15)
    np.testing.assert_allclose(snap["f_mf"].sum(), 200 * 2e-9, rtol=1e-12)


# ---------------------------------------------------------------- restart files read into another input


def write_restart(workdir: Path) -> None:
    """A 20-parcel scene with distinct per-parcel data, 10 steps, a restart file."""
    sc = scene()
    sc.parcel_count[:] = np.arange(1, 21)
    run_ok(workdir, deck(workdir, "run 10\nwrite_restart state.restart\n", sc=sc))


def restarted(workdir: Path, *, props: str, fix: str = FIX, steps: int = 5) -> str:
    """An input that reads ../a/state.restart, defines `props` and `fix`, and runs."""
    workdir.mkdir()
    text = ("atom_modify map array sort 1000 0.001\nread_restart ../a/state.restart\n"
            "neighbor 0.001 bin\nneigh_modify delay 0\ncommunicate single vel yes\npair_style none\n")
    text += props + fix + "\n" + DYNAMICS + f"run {steps}\n"
    return text


PROPS = {
    "parcelCount": "fix pc all property/atom parcelCount scalar yes no no 1\n",
    "solidMass": "fix ms all property/atom solidMass scalar yes no no 0\n",
    "filmMass": "fix mf all property/atom filmMass scalar yes no no 0\n",
}


@pytest.mark.parametrize("prop,fix_id", [("filmMass", "mf"), ("solidMass", "ms"), ("parcelCount", "pc")])
def test_property_fix_under_another_id_after_restart_refused(tmp_path, prop, fix_id):
    """LIGGGHTS restores per-atom values only into a fix property/atom of the
    same ID: under another ID the property holds its default (the film mass
    would read 0 and the run go on). The totals in this fix's restart record
    show it: refused."""
    write_restart(tmp_path / "a")
    props = "".join(line.replace(f"fix {fix_id} ", f"fix {fix_id}2 ") if name == prop else line
                    for name, line in PROPS.items())
    err = run_fails(tmp_path / "b", restarted(tmp_path / "b", props=props))
    assert f"after read_restart: per-atom property '{prop}" in err.message
    assert f"(fix {fix_id}2) sums to" in err.message and f"(fix {fix_id})." in err.message
    assert f"define it as 'fix {fix_id} ...'" in err.message
    assert steps_run(err.output) == [], "no step may run"


def test_restart_with_the_same_ids_passes_the_totals_check(tmp_path):
    write_restart(tmp_path / "a")
    run = run_ok(tmp_path / "b", restarted(tmp_path / "b", props="".join(PROPS.values())))
    assert "WARNING" not in run.output


def test_property_values_set_after_the_first_run_pass(tmp_path):
    """The totals are compared once, at the first run after read_restart
    (LIGGGHTS allows no `set property/atom` before a run): values set after a
    `run 0` are the input's choice."""
    write_restart(tmp_path / "a")
    text = restarted(tmp_path / "b", props="".join(PROPS.values()))
    text = text.replace("run 5\n", "run 0\nset group all property/atom filmMass 0\nrun 5\n")
    run_ok(tmp_path / "b", text)


def test_bgk_fix_under_another_id_keeps_its_layout_check(tmp_path):
    """The restart record of fix 'bgk' (one species) read by a fix 'other'
    with two species: the layout check runs also when the IDs differ (records
    are matched by ID)."""
    write_restart(tmp_path / "a")
    props = (PROPS["parcelCount"] + PROPS["solidMass"] +
             "fix mf2 all property/atom filmMass vector yes no no 0 0\n")
    fix = "fix other all bgk/collision grid 4 4 4 solid_density 2500 species 2 water 1000 ethanol 800"
    err = run_fails(tmp_path / "b", restarted(tmp_path / "b", props=props, fix=fix))
    assert "taking the restart record of fix bgk (same style, another ID)" in err.output
    assert "restart file has species 1 without thermal, this input has species 2 without thermal" in err.message


def test_bgk_fix_under_another_id_keeps_the_totals_check(tmp_path):
    write_restart(tmp_path / "a")
    props = PROPS["parcelCount"] + PROPS["solidMass"] + PROPS["filmMass"].replace("fix mf ", "fix mf2 ")
    fix = FIX.replace("fix bgk ", "fix other ")
    err = run_fails(tmp_path / "b", restarted(tmp_path / "b", props=props, fix=fix))
    assert "per-atom property 'filmMass (water)' (fix mf2)" in err.message


def test_every_changed_on_restart_warns(tmp_path):
    write_restart(tmp_path / "a")
    run = run_ok(tmp_path / "b", restarted(tmp_path / "b", props="".join(PROPS.values()), fix=FIX + " every 2"))
    assert "restart file used every 1, this input every 2" in run.output


# ---------------------------------------------------------------- values the range checks let through


def test_subnormal_density_refused(tmp_path):
    """1e-320 is > 0, but 1/rho_s overflows to inf."""
    err = run_fails(tmp_path, deck(tmp_path, "run 1\n", fix=FIX.replace("solid_density 2500",
                                                                         "solid_density 1e-320")))
    assert "solid_density rho_s = '1e-320': expected a real number >= 2.2250738585072014e-308" in err.message


def test_film_vector_longer_than_the_species_refused(tmp_path):
    """LIGGGHTS hands out a 3-vector filmMass for 2 species: the third value
    would be film no species owns."""
    def three_values(text):
        text = text.replace("filmMass vector yes no no 0 0", "filmMass vector yes no no 0 0 0")
        return re.sub(r"(set atom \d+ property/atom filmMass \S+ \S+)\n", r"\1 0\n", text)

    fix = FIX.replace("species 1 water 1000", "species 2 water 1000 ethanol 800")
    text = deck(tmp_path, "run 1\n", sc=scene(nspecies=2), fix=fix, edit=three_values)
    err = run_fails(tmp_path, text)
    assert "'filmMass' (fix mf) has 3 values per atom, 'species' gives 2" in err.message


def test_output_folder_missing_refused_before_the_first_step(tmp_path):
    fix = FIX + " output no/such/folder/cells 10"
    err = run_fails(tmp_path, deck(tmp_path, "run 20\n", fix=fix))
    assert "output: folder 'no/such/folder' of FILE-PREFIX 'no/such/folder/cells' does not exist" in err.message
    assert steps_run(err.output) == [0]
