"""Bad input: a clear error naming what is wrong, before any step runs."""

import re
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import LiggghtsError, ParcelScene, run_liggghts

REPO = Path(__file__).resolve().parents[1]

OK = "grid 2 2 2 solid_density 2500 species 1 water 1000"


def scene(nspecies=1, thermal=False, n=20):
    return ParcelScene.random(np.random.default_rng(2), n=n, box=0.01, nspecies=nspecies, thermal=thermal)


def run_bad(tmp_path, fix_args, *, sc=None, edit=lambda text: text, group="all"):
    sc = sc or scene()
    text = edit(sc.commands(tmp_path))
    text += f"fix bgk {group} bgk/collision {fix_args}\n"
    text += "fix integr all nve/sphere\ntimestep 1e-5\nthermo 1\n"
    text += "dump d all custom 1 dump.txt id vx\nrun 5\n"
    (tmp_path / "in.bad").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    # nothing ran: only the scene's own `run 0` printed a thermo header, no snapshot was dumped
    assert err.value.output.count("Step") == 1, "a step ran before the error"
    dump = tmp_path / "dump.txt"
    assert not dump.exists() or "TIMESTEP" not in dump.read_text()
    return err.value.message


KEYWORD_CASES = [
    # (fix arguments, words the message must contain)
    ("solid_density 2500", ["expected 'grid nx ny nz'", "solid_density"]),
    ("grid 2 2", ["'grid' needs 3 values"]),
    ("grid 2 x 2 solid_density 2500", ["grid ny = 'x'", "integer >= 1"]),
    ("grid 0 2 2 solid_density 2500", ["grid nx = '0'", "integer >= 1"]),
    ("grid 2 2 -3 solid_density 2500", ["grid nz = '-3'"]),
    ("grid 2 2 2", ["'solid_density rho_s' is required"]),
    ("grid 2 2 2 solid_density", ["'solid_density' needs 1 value"]),
    ("grid 2 2 2 solid_density 0", ["solid_density rho_s = '0'", "> 0"]),
    ("grid 2 2 2 solid_density -5", ["solid_density rho_s = '-5'"]),
    ("grid 2 2 2 solid_density heavy", ["solid_density rho_s = 'heavy'"]),
    ("grid 2 2 2 solid_density nan", ["solid_density rho_s = 'nan'"]),
    ("grid 2 2 2 solid_density inf", ["solid_density rho_s = 'inf'"]),
    ("grid 2 2 2 solid_density 1e999", ["solid_density rho_s = '1e999'"]),
    ("grid 2 2 2 solid_density 2500 closepack", ["'closepack' needs 1 value"]),
    ("grid 2 2 2 solid_density 2500 closepack 0", ["closepack theta_cp,s = '0'", "(0, 1]"]),
    ("grid 2 2 2 solid_density 2500 closepack 1.2", ["closepack theta_cp,s = '1.2'"]),
    ("grid 2 2 2 solid_density 2500 closepack -0.5", ["closepack theta_cp,s = '-0.5'"]),
    ("grid 2 2 2 solid_density 2500 rate 0.01 0.1", ["'rate' needs 3 values"]),
    ("grid 2 2 2 solid_density 2500 rate 0 0.1 4", ["rate K_S = '0'"]),
    ("grid 2 2 2 solid_density 2500 rate 0.01 -0.1 4", ["rate K_L = '-0.1'"]),
    ("grid 2 2 2 solid_density 2500 rate 0.01 0.1 1", ["rate R = '1'", "> 1"]),
    ("grid 2 2 2 solid_density 2500 rate 0.01 0.1 four", ["rate R = 'four'"]),
    ("grid 2 2 2 solid_density 2500 tau", ["'tau' needs 1 value"]),
    ("grid 2 2 2 solid_density 2500 tau eq13", ["tau = 'eq13'", "'model' or 'fixed'"]),
    ("grid 2 2 2 solid_density 2500 tau fixed 1e-3", ["'tau' needs 3 values"]),
    ("grid 2 2 2 solid_density 2500 tau fixed 0 1e-3", ["tau fixed tau_u = '0'"]),
    ("grid 2 2 2 solid_density 2500 tau fixed 1e-3 -1", ["tau fixed tau_t = '-1'"]),
    ("grid 2 2 2 solid_density 2500 species", ["'species' needs 1 value"]),
    ("grid 2 2 2 solid_density 2500 species -1", ["species NS = '-1'"]),
    ("grid 2 2 2 solid_density 2500 species one water 1000", ["species NS = 'one'"]),
    ("grid 2 2 2 solid_density 2500 species 2 water 1000", ["'species' needs 5 values"]),
    ("grid 2 2 2 solid_density 2500 species 2 water 1000 water 800", ["name 'water' is given twice"]),
    ("grid 2 2 2 solid_density 2500 species 1 water 0", ["species water density = '0'"]),
    ("grid 2 2 2 solid_density 2500 species 1 1000 water", ["name '1000' must start with a letter"]),
    ("grid 2 2 2 solid_density 2500 thermal cp 4180", ["thermal needs at least one film species"]),
    (OK + " thermal cp", ["thermal cp needs one specific heat per species (1), got 0"]),
    (OK + " thermal cp 4180 2000", ["thermal cp needs one specific heat per species (1), got 2"]),
    (OK + " thermal cp 0", ["thermal cp of water = '0'"]),
    (OK + " thermal 4180", ["thermal: expected 'cp', got '4180'"]),
    (OK + " every 0", ["every N = '0'"]),
    (OK + " every -2", ["every N = '-2'"]),
    (OK + " every 1.5", ["every N = '1.5'"]),
    (OK + " every", ["'every' needs 1 value"]),
    (OK + " output cells", ["'output' needs 2 values"]),
    (OK + " output cells 0", ["output M = '0'"]),
    (OK + " colour red", ["unknown keyword 'colour'"]),
]


@pytest.mark.parametrize("args,words", KEYWORD_CASES, ids=[c[0].replace(" ", "_")[-40:] for c in KEYWORD_CASES])
def test_bad_keyword(tmp_path, args, words):
    message = run_bad(tmp_path, args)
    assert "fix bgk/collision" in message
    for w in words:
        assert w in message, f"{w!r} not in {message!r}"


def source_line(path: str, text: str) -> int:
    """Line number of the one line of the repository file `path` holding `text`."""
    lines = [k for k, ln in enumerate((REPO / path).read_text().splitlines(), 1) if text in ln]
    assert len(lines) == 1, (path, text, lines)
    return lines[0]


def test_messages_name_the_raising_line_relative_to_the_repository(tmp_path):
    """"(file:line)" after an error or a warning is the line of the fix that raised it, relative to the
    repository: no path of the machine that built liggghts-bgk, and not a line of checked_args.h, where the
    arguments are parsed."""
    here = "liggghts-fix/src/fix_bgk_collision.cpp"
    message = run_bad(tmp_path, "grid abc 2 2 solid_density 2500")
    grid_nx = source_line(here, 'parse.integer("grid nx"')
    assert message == (f"ERROR: fix bgk/collision: grid nx = 'abc': expected an integer >= 1 and <= 1048576 "
                       f"({here}:{grid_nx})")

    # a warning (FLERR), in a run that goes on
    sc = scene()
    (tmp_path / "cells").mkdir()
    text = sc.commands(tmp_path) + f"fix bgk all bgk/collision {OK} every 2 output cells/c 3\ntimestep 1e-5\nrun 6\n"
    (tmp_path / "in.warn").write_text(text)
    output = run_liggghts(tmp_path / "in.warn").output
    warning = source_line(here, '"fix bgk/collision: output M is not a multiple of every N')
    warnings = [ln for ln in output.splitlines() if ln.startswith("WARNING") and "output M" in ln]
    assert warnings == [f"WARNING: fix bgk/collision: output M is not a multiple of every N; cell files then show "
                        f"states between collision steps ({here}:{warning})"]
    for ln in (message, *warnings):
        assert str(REPO) not in ln and not re.search(r"\(/|\s/", ln), ln


@pytest.mark.parametrize("prop,fix_args,nspecies,thermal", [
    ("parcelCount", OK, 1, False),
    ("solidMass", OK, 1, False),
    ("filmMass", OK, 1, False),
    ("filmTemp", OK + " thermal cp 4180", 1, True),
])
def test_missing_property(tmp_path, prop, fix_args, nspecies, thermal):
    def drop(text):
        lines = [ln for ln in text.splitlines() if prop not in ln]
        return "\n".join(lines) + "\n"
    message = run_bad(tmp_path, fix_args, sc=scene(nspecies, thermal), edit=drop)
    assert f"needs per-atom property '{prop}'" in message
    assert "property/atom" in message


def test_film_vector_of_wrong_length(tmp_path):
    """species 3 with a filmMass vector of 2 values."""
    message = run_bad(tmp_path, "grid 2 2 2 solid_density 2500 species 3 a 1000 b 900 c 800",
                      sc=scene(2, False))
    assert "needs per-atom property 'filmMass' (vector of 3 values)" in message


def test_atom_style_without_radius(tmp_path):
    def atomic(text):
        return text.replace("atom_style granular", "atom_style atomic").replace(
            "set group all diameter 0.0002 density 2500", "mass 1 1.0")
    sc = scene(0)
    text = atomic(sc.commands(tmp_path))
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("set ") or "v_a_v" in ln) + "\n"
    text += "fix bgk all bgk/collision grid 2 2 2 solid_density 2500\nrun 1\n"
    (tmp_path / "in.bad").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad")
    assert "needs per-atom radius and rmass" in err.value.message


def test_group_without_parcels(tmp_path):
    message = run_bad(tmp_path, OK, edit=lambda t: t + "group nobody type 2\n", group="nobody")
    assert "group 'nobody' has no atoms" in message


@pytest.mark.parametrize("what,setter,words", [
    ("nan-solid", lambda s: s.solid_mass.__setitem__(4, np.nan), ["atom 5", "solidMass = nan"]),
    ("negative-solid", lambda s: s.solid_mass.__setitem__(4, -1e-9), ["atom 5", "solidMass = -1e-09"]),
    ("nan-count", lambda s: s.parcel_count.__setitem__(7, np.nan), ["atom 8", "parcelCount = nan"]),
    ("zero-count", lambda s: s.parcel_count.__setitem__(7, 0.0), ["atom 8", "parcelCount = 0"]),
    ("nan-film", lambda s: s.film_mass.__setitem__((2, 0), np.nan), ["atom 3", "filmMass[1] (water) = nan"]),
    ("negative-film", lambda s: s.film_mass.__setitem__((2, 0), -1.0), ["atom 3", "filmMass[1] (water) = -1"]),
    ("no-mass", lambda s: (s.solid_mass.__setitem__(9, 0.0), s.film_mass.__setitem__((9, 0), 0.0)),
     ["atom 10", "solidMass + filmMass = 0"]),
    ("nan-velocity", lambda s: s.velocities.__setitem__((11, 1), np.nan), ["atom 12", "velocity component 1 = nan"]),
])
def test_bad_parcel_data(tmp_path, what, setter, words):
    sc = scene()
    setter(sc)
    message = run_bad(tmp_path, OK, sc=sc)
    for w in words:
        assert w in message, f"{w!r} not in {message!r}"


def test_nan_film_temperature(tmp_path):
    sc = scene(1, thermal=True)
    sc.film_temp[3] = np.nan
    message = run_bad(tmp_path, OK + " thermal cp 4180", sc=sc)
    assert "atom 4: filmTemp = nan" in message


@pytest.mark.mpi
def test_bad_parcel_data_on_two_ranks(tmp_path):
    """The rank holding the bad atom reports it; all ranks stop."""
    sc = scene(n=200)
    sc.positions[150] = [0.009, 0.009, 0.009]  # far corner: not on rank 0 of a 2-rank split
    sc.solid_mass[150] = np.nan
    text = sc.commands(tmp_path) + f"fix bgk all bgk/collision {OK}\ntimestep 1e-5\nrun 5\n"
    (tmp_path / "in.bad").write_text(text)
    with pytest.raises(LiggghtsError) as err:
        run_liggghts(tmp_path / "in.bad", nprocs=2, timeout=120)
    assert "atom 151: solidMass = nan" in err.value.message
