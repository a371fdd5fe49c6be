"""Parcels inserted during a run (fix insert/rate/region with set_property)."""

import numpy as np

from bgkcfd import read_dump, read_thermo, run_liggghts

M_CORE = 2500.0 * 4.0 / 3.0 * np.pi * 1e-4**3

DECK = """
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
# N_p and films from the property defaults, the core from the particle template
fix pc all property/atom parcelCount scalar yes no no 5
fix ms all property/atom solidMass scalar yes no no 0
fix mf all property/atom filmMass scalar yes no no 0
fix dry all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant 0.0001
fix ddry all particledistribution/discrete 32452843 1 dry 1.0
fix wet all particletemplate/sphere 67867967 atom_type 1 density constant 2500 radius constant 0.0001
fix dwet all particledistribution/discrete 86028121 1 wet 1.0
region ins block 0 0.01 0 0.01 0 0.01 units box
fix insdry all insert/rate/region seed 49979687 distributiontemplate ddry nparticles 300 &
    particlerate 3000000 insert_every 50 overlapcheck no vel uniform 0 0 0 1 1 1 region ins
fix inswet all insert/rate/region seed 15485867 distributiontemplate dwet nparticles 200 &
    particlerate 2000000 set_property filmMass 2e-9 insert_every 50 start 60 overlapcheck no &
    vel uniform 0 0 0 1 1 1 region ins
fix bgk all bgk/collision grid 2 2 2 solid_density 2500 species 1 water 1000
fix integr all nve/sphere
timestep 1e-5
thermo_style custom step atoms f_bgk[1] f_bgk[7] f_bgk[9]
thermo_modify format float %.17g
thermo 10
run 400
write_dump all custom final.txt id mass radius f_pc f_ms f_mf modify sort id format "%d %.17g %.17g %.17g %.17g %.17g"
"""


def test_inserted_parcels_get_consistent_data(tmp_path):
    (tmp_path / "in.ins").write_text(DECK)
    run = run_liggghts(tmp_path / "in.ins")
    assert "group 'all' has no atoms yet; parcels are inserted" in run.output
    th = read_thermo(tmp_path / "log.liggghts")[-1]
    (_, snap), = read_dump(tmp_path / "final.txt")
    n = len(snap["id"])
    assert n == 500
    np.testing.assert_allclose(snap["f_ms"], M_CORE, rtol=1e-15)  # core adopted from the template
    assert (snap["f_pc"] == 5).all()
    mass = snap["f_ms"] + snap["f_mf"]
    np.testing.assert_allclose(snap["mass"], mass, rtol=1e-15)
    volume = snap["f_ms"] / 2500 + snap["f_mf"] / 1000
    np.testing.assert_allclose(snap["radius"], np.cbrt(3 * volume / (4 * np.pi)), rtol=1e-14)
    # all film came in with the 200 wet parcels and spread over the dry ones
    np.testing.assert_allclose(th["bgk[1]"][-1], 200 * 5 * 2e-9, rtol=1e-13)
    assert np.count_nonzero(snap["f_mf"]) > 200
    # between insertions the totals are conserved
    done = th["Atoms"] == 500
    np.testing.assert_allclose(th["bgk[9]"][done], 5 * (500 * M_CORE + 200 * 2e-9), rtol=1e-13)
    assert th["bgk[7]"][-1] > 0


def test_parcels_inserted_between_exchanges_with_coupled_cells(tmp_path):
    """`cells coupled`: a parcel inserted between two exchanges has no CFD cell yet;
    it must still get its core from the template (with solidMass 0 its rmass and
    radius would be 0, and its velocity NaN after its first exchange)."""
    import subprocess
    import sys
    import uuid
    from pathlib import Path

    peer_script = Path(__file__).resolve().parent / "peers" / "grid_cfd_peer.py"
    endpoint = f"ipc:///tmp/bgki-{uuid.uuid4().hex[:8]}-ch{{channel}}"
    # exchanges every 20 steps; insertions every 50 steps: steps 50, 150, 250, 350 fall between
    deck = DECK.replace("fix bgk all bgk/collision grid 2 2 2",
                        f"fix cfd all cfd/coupling every 20 endpoint {endpoint} timeout 20\n"
                        "fix bgk all bgk/collision cells coupled cfd")
    (tmp_path / "in.ins").write_text(deck)
    peer = subprocess.Popen([sys.executable, str(peer_script), "--endpoint", endpoint, "--interval", "20",
                             "--box", "0.01", "--grid", "2", "2", "2", "--dem-ranks", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        run_liggghts(tmp_path / "in.ins", timeout=120)
        assert peer.wait(timeout=30) == 0, peer.stdout.read()
    finally:
        peer.kill()
    th = read_thermo(tmp_path / "log.liggghts")[-1]
    (_, snap), = read_dump(tmp_path / "final.txt")
    assert len(snap["id"]) == 500
    np.testing.assert_allclose(snap["f_ms"], M_CORE, rtol=1e-15)
    np.testing.assert_allclose(snap["mass"], snap["f_ms"] + snap["f_mf"], rtol=1e-15)
    assert np.isfinite(th["bgk[9]"]).all() and np.isfinite(th["bgk[1]"]).all()
    np.testing.assert_allclose(th["bgk[1]"][-1], 200 * 5 * 2e-9, rtol=1e-13)  # film conserved
    assert np.count_nonzero(snap["f_mf"]) > 200  # and spread by collisions in coupled cells
