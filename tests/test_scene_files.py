"""The built-in cases' scenes live in their folders' scene.toml: the drivers read them, a broken file is refused by
name, and a run folder does not carry the scene file (its values are written into the run folder)."""

from __future__ import annotations

import shutil

import pytest

from bgkcfd.cases import _common, channel_injection, fluidized_bed, gas_fluidized_bed, settling
from bgkcfd.cases._common import BUILT_IN, CaseOptionError, load_scene

SCENES = {"channel-injection": channel_injection, "fluidized-bed": fluidized_bed,
          "gas-fluidized-bed": gas_fluidized_bed, "settling": settling}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_each_driver_holds_its_case_folders_scene(name):
    path = BUILT_IN / name / "scene.toml"
    assert path.is_file(), path
    assert SCENES[name].SCENE == load_scene(name)


def test_the_drivers_values_are_the_scene_files():
    fb = load_scene("fluidized-bed")
    assert fluidized_bed.VARIANTS["fine"]["cells"] == fb["variants"]["fine"]["cells"] == (20, 20, 64)
    assert fluidized_bed.U_L1 == fb["tests"]["L1"]["u0"] and fluidized_bed.RHO_P == fb["bed"]["particle_density"]
    assert fluidized_bed.PACKING["alphaPacked"] == fluidized_bed.CLOSEPACK == fb["model"]["closepack"]
    ch = load_scene("channel-injection")
    assert channel_injection.GRIDS["fine"].lag == ch["grids"]["fine"]["lag"] == 1
    assert channel_injection.CASES[3].packing and channel_injection.CASES[3].feed_fraction == ch["cases"]["3"][
        "feed_fraction"]
    # the noise family: the counts, the variants of feed25, every count with the box kernel, then Case 1 with its
    # jet at its counts, in that order
    counts, jet = ch["noise"]["parcels_per_cell"], ch["noise"]["jet"]
    assert list(channel_injection.NOISE_GRIDS) == ([f"feed{n}" for n in counts] + list(ch["noise"]["variants"])
                                                   + [f"feed{n}-box" for n in counts]
                                                   + [f"jet{n}-box" for n in jet["parcels_per_cell"]])
    jet100 = channel_injection.NOISE_GRIDS["jet100-box"]
    assert jet100.jet_start == ch["scene"]["jet_start"] and jet100.kernel == "boxOverlap" and jet100.lag == 1
    assert jet100.jet_parcel_rate == jet["grid"]["jet_parcel_rate"] * 100 / jet["reference_parcels_per_cell"]
    assert channel_injection.NOISE_GRIDS["feed25-div5"].divisions == 5
    assert channel_injection.NOISE_GRIDS["feed100-box"].kernel == "boxOverlap"
    assert "    eps             0.1;\n" in channel_injection.PACKING
    gf = load_scene("gas-fluidized-bed")
    assert gas_fluidized_bed._variants(True)["sweep"]["levels"][0] == gf["quick"]["sweep"]["levels"][0]
    assert settling.VARIANTS["cloud"]["drag"] == load_scene("settling")["variants"]["cloud"]["drag"]


def test_a_broken_or_missing_scene_file_is_refused_by_name(tmp_path, monkeypatch):
    shutil.copytree(BUILT_IN / "settling", tmp_path / "settling")
    monkeypatch.setattr(_common, "BUILT_IN", tmp_path)
    assert load_scene("settling")["variants"]["stokes"]["d"] == 5e-6
    scene = tmp_path / "settling" / "scene.toml"
    scene.write_text(scene.read_text().replace("d = 5e-6", "d = 5e-6 5"))
    with pytest.raises(CaseOptionError, match=r"settling/scene.toml: not valid TOML"):
        load_scene("settling")
    scene.unlink()
    with pytest.raises(CaseOptionError, match=r"settling/scene.toml: cannot read the scene of cases/settling"):
        load_scene("settling")


def test_a_run_folder_does_not_carry_the_scene_file(tmp_path):
    run = tmp_path / "run"
    settling._write_variant(BUILT_IN / "settling", run, settling.VARIANTS["stokes"], seed=1)
    assert (run / "coupled.toml").is_file() and not (run / "scene.toml").exists()
    assert "d = 5e-06" in (run / "coupled.toml").read_text()
