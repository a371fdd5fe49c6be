"""cases/fluidized-bed through its driver (quick variant, ~3 min): the FCC bed of
O'Rourke, Zhao & Snider (2009) section 7 with its horizontal ethanol jet. Real
LIGGGHTS parcels without contacts (``pair_style none``, ``fix bgk/collision``
with one liquid on the CFD cells) + real bgkParcelFoam (Wen-Yu drag,
HarrisCrighton packing), two-way, real sockets; L1 and L3 restart from the
shared start-up (a coupled restart) and run side by side.

Start-up (before injection):
* the coupled run completes, every parcel stays in the column and in the mesh,
  no NaN in the probes, the packing log or the DEM thermo;
* once fluidized the bed's mean pressure drop equals its buoyant weight per
  area within 10 %;
* the largest cell solid fraction (CFD side, every exchange) stays at or below
  alphaPacked + 0.02 once fluidized;
* the bed height is reported, above the fill height of the warm start and below
  the column top.
Injection (L1, L3):
* one jet parcel per coupling window, each carrying the stated liquid flow x
  window; liquid injected = liquid in the column (nothing leaves) to round-off
  at every thermo row;
* the droplets leave the nozzle at the jet speed and slow down along the jet;
  the penetration length is finite and inside the column; the liquid-fraction
  slices and the pictures exist.
"""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from bgkcfd.cases import fluidized_bed as fb

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "fluidized-bed"


def test_reference_values() -> None:
    """The closed forms the case is set up and measured with (independent numbers)."""
    # 9.3 kg on 0.2 x 0.2 m, less the gas buoyancy (1.2/1500)
    assert fb.weight_per_area() == pytest.approx(9.3 * 9.81 * (1 - 1.2 / 1500) / 0.04, rel=1e-12)
    # FCC 70 um in air: Ar = 18.7, U_mf (Wen-Yu) = 2.4 mm/s, far below the L3 gas (4.2 cm/s)
    assert fb.wen_yu_umf() == pytest.approx(2.42e-3, rel=0.01)
    # warm start of the quick grid: 8 filled layers of 4.0625 cm, exact inventory
    lay = fb.layout((5, 5, 16), 24)
    assert lay["layers"] == 8 and lay["parcels"] == 4800
    assert lay["np"] * lay["parcels"] * 1500 * math.pi / 6 * 70e-6**3 == pytest.approx(9.3, rel=1e-12)
    # the surface finder: linear between layer centres, from the densest layer up
    z = np.array([0.5, 1.5, 2.5, 3.5])
    assert fb.bed_surface(np.array([[0.4, 0.4, 0.1, 0.0]]), z, 0.2)[0] == pytest.approx(1.5 + 2 / 3, rel=1e-12)


def test_quick_bed_and_jets(tmp_path: Path) -> None:
    case = tmp_path / "fluidized-bed"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    res = fb.run(case, quick=True, quiet=True)
    saved = json.loads((case / "output" / "results" / "results-quick.json").read_text())
    assert saved["variants"].keys() == {"quick"}
    for png in ("fluidized-bed-quick.png", "jet-quick.png"):
        assert (case / "output" / "results" / png).stat().st_size > 10_000
    rv = res["variants"]["quick"]
    r = rv["startup"]
    print(f"\nquick start-up: dP_bed {r['dp_bed']['mean']:.1f} Pa (sem {r['dp_bed']['sem']:.1f}, std "
          f"{r['dp_bed']['std']:.1f}) vs buoyant weight {res['weight_per_area']:.1f} Pa: {rv['weight_error'] * 100:+.2f} %; "
          f"bed height (theta 0.15) {r['bed_height']['theta_0.15']['mean'] * 100:.1f} cm, "
          f"(theta 0.05) {r['bed_height']['theta_0.05']['mean'] * 100:.1f} cm; max cell theta "
          f"{r['max_cell_theta']['averaging_window']:.3f} (whole run {r['max_cell_theta']['whole_run']:.3f}); "
          f"wall {rv['wall_time']}")
    assert r["finite"]
    assert r["parcels_end"] == rv["layout"]["parcels"] and r["outside_mesh_max"] == 0
    assert abs(rv["weight_error"]) < 0.10, r["dp_bed"]
    assert r["max_cell_theta"]["averaging_window"] <= fb.PACKING["alphaPacked"] + 0.02
    fill = rv["layout"]["layers"] * rv["layout"]["dz"]
    height = r["bed_height"]["theta_0.15"]["mean"]
    assert fill < height < fb.HEIGHT - rv["layout"]["zdist"]

    window = fb.INTERVAL * fb.DEM_DT
    for test in ("L1", "L3"):
        j = rv[test]
        pen = j["penetration"]["moving"]
        print(f"quick {test}: {j['jet_parcels']} jet parcels, liquid balance {j['liquid_balance_error']:.2e} "
              f"(max {j['liquid_balance_max_error']:.2e}), penetration {pen['mean'] * 100:.2f} cm (sem "
              f"{pen['sem'] * 100:.2f}, {pen['samples']} snapshots), liquid still on droplets at the end "
              f"{j['liquid_on_droplets_end']:.2f}, slice max {j['slice']['max']:.2e}")
        assert j["finite"] and j["outside_mesh_max"] == 0
        assert j["jet_parcels"] == round(rv["settings"]["inject"] / window) + 1     # both ends included
        assert j["parcels_end"] == rv["layout"]["parcels"] + j["jet_parcels"]
        assert j["liquid_injected"] / j["jet_parcels"] == pytest.approx(fb.TESTS[test]["flow"] * window, rel=1e-12)
        assert j["liquid_balance_max_error"] < 1e-12
        assert 0 < pen["mean"] <= fb.WIDTH - fb.NOZZLE[0]
        # the droplets leave the nozzle at the jet speed and slow down along the jet
        vx = np.array(j["droplet_velocity_profile"]["vx"])
        assert vx[0] == pytest.approx(fb.TESTS[test]["speed"], rel=0.1) and np.nanmin(vx) < 0.2 * vx[0]
        field = np.array(j["slice"]["field"])
        assert field.shape == (rv["settings"]["cells"][2], rv["settings"]["cells"][0]) and field.max() > 0
