"""cases/fluidized-bed through its driver (quick variant, ~2 min): the FCC bed of
O'Rourke, Zhao & Snider (2009) section 7 before injection. Real LIGGGHTS parcels
without contacts (``pair_style none``, ``fix bgk/collision`` dry on the CFD cells)
+ real bgkParcelFoam (Wen-Yu drag, HarrisCrighton packing), two-way, real sockets.

* the coupled run completes, every parcel stays in the column and in the mesh,
  no NaN in the probes, the packing log or the DEM thermo;
* once fluidized (from 1.25 s) the bed's mean pressure drop equals its buoyant
  weight per area within 10 %;
* the largest cell solid fraction (CFD side, every exchange) stays at or below
  alphaPacked + 0.02 once fluidized;
* the bed height is reported, above the fill height of the warm start and below
  the column top.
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


def test_quick_bed_before_injection(tmp_path: Path) -> None:
    case = tmp_path / "fluidized-bed"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    res = fb.run(case, quick=True, quiet=True)
    saved = json.loads((case / "results" / "results-quick.json").read_text())
    assert saved["variants"].keys() == {"quick"}
    assert (case / "results" / "fluidized-bed-quick.png").stat().st_size > 10_000
    r = res["variants"]["quick"]
    print(f"\nquick: dP_bed {r['dp_bed']['mean']:.1f} Pa (sem {r['dp_bed']['sem']:.1f}, std {r['dp_bed']['std']:.1f}) "
          f"vs buoyant weight {res['weight_per_area']:.1f} Pa: {r['weight_error'] * 100:+.2f} %; "
          f"bed height (theta 0.15) {r['bed_height']['theta_0.15']['mean'] * 100:.1f} cm, "
          f"(theta 0.05) {r['bed_height']['theta_0.05']['mean'] * 100:.1f} cm; max cell theta "
          f"{r['max_cell_theta']['averaging_window']:.3f} (whole run {r['max_cell_theta']['whole_run']:.3f}); "
          f"wall {r['wall_time']:.0f} s")
    assert r["finite"]
    assert r["parcels_end"] == r["layout"]["parcels"] and r["outside_mesh_max"] == 0
    assert abs(r["weight_error"]) < 0.10, r["dp_bed"]
    assert r["max_cell_theta"]["averaging_window"] <= fb.PACKING["alphaPacked"] + 0.02
    fill = r["layout"]["layers"] * r["layout"]["dz"]
    height = r["bed_height"]["theta_0.15"]["mean"]
    assert fill < height < fb.HEIGHT - r["layout"]["zdist"]
