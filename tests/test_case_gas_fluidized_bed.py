"""cases/gas-fluidized-bed through its driver (quick variant): LIGGGHTS with Hertz
contacts + bgkParcelFoam, two-way, real sockets.

* packed bed below U_mf: -dp/dz in the bed interior within 5 % of Ergun;
* decreasing U0 sweep: U_mf within 15 % of Wen & Yu; above U_mf the bed's
  pressure drop equals the buoyant weight per area within 3 % (all fluidized
  levels pooled; each level within 3 % plus twice its standard error: the
  quick variant averages over 0.4 s of a bubbling bed), and the pressure drop
  plus the distributor's force on the bed equals the weight within 3 %;
* serial and 2 OpenFOAM x 2 LIGGGHTS ranks: the same time-mean bed pressure
  drop within 3 standard errors (batch means) of their difference.
"""

import json
import math
import shutil
from pathlib import Path

import pytest

from bgkcfd.cases import gas_fluidized_bed as gfb

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "gas-fluidized-bed"


def _copy(tmp_path: Path) -> Path:
    case = tmp_path / "gas-fluidized-bed"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    return case


def test_reference_values():
    """The closed forms the case is measured against (independent numbers)."""
    # Wen-Yu for 1 mm glass in air: Ar = 9.08e4, Re_mf = 35.9
    assert gfb.wen_yu_umf() == pytest.approx(0.538, rel=2e-3)
    # Ergun at voidage 0.4, 0.3 m/s: 150 mu U (0.6)^2/(0.064 d^2) + 1.75 rho U^2 0.6/(0.064 d)
    assert gfb.ergun_gradient(0.4, 0.3) == pytest.approx(4556.25 + 1771.875, rel=1e-12)
    eps = 0.4
    assert gfb.ergun_gradient(eps, gfb.ergun_umf(eps)) == pytest.approx((1 - eps) * (2500 - 1.2) * 9.81, rel=1e-12)
    # the U_mf fit recovers a synthetic intersection exactly
    u = [0.2, 0.3, 0.4, 0.6, 0.7, 0.8]
    dp = [min(400.0 * x + 300.0 * x * x, 350.0) for x in u]
    fit = gfb.fit_umf(__import__("numpy").array(u), __import__("numpy").array(dp))
    assert fit["umf"] == pytest.approx((-400 + math.sqrt(400**2 + 4 * 300 * 350)) / 600, rel=1e-9)


def test_packed_bed_and_fluidization_sweep(tmp_path):
    case = _copy(tmp_path)
    res = gfb.run(case, quick=True, variants=["packed-bed", "sweep"], quiet=True)
    saved = json.loads((case / "output" / "results" / "results.json").read_text())
    assert saved["variants"].keys() == res["variants"].keys() == {"packed-bed", "sweep"}
    assert (case / "output" / "results" / "gas-fluidized-bed.png").stat().st_size > 10_000
    packed = res["variants"]["packed-bed"]
    assert len(packed["ergun_errors"]) == 3
    assert packed["ergun_max_abs_error"] < 0.05, packed["ergun_errors"]
    # below U_mf the contacts carry the rest of the weight; the bed does not over-pack
    for lv, frac in zip(packed["runs"][0]["levels"], packed["dp_bed_over_weight"]):
        assert 0.05 < frac < 0.9
        assert 0.33 < lv["slab"]["voidage"] < 0.45
        assert lv["distributor_force_per_area"] > 0.05 * res["weight_per_area"]
    sweep = res["variants"]["sweep"]
    assert len(sweep["fluidized_levels"]) >= 3
    assert abs(sweep["umf_wen_yu_error"]) < 0.15, sweep["umf_measured"]
    assert abs(sweep["weight_error_pooled"]) < 0.03, sweep["weight_errors"]
    for err, sem in zip(sweep["weight_errors"], sweep["weight_error_sems"]):
        assert abs(err) < 0.03 + 2 * sem, (sweep["weight_errors"], sweep["weight_error_sems"])
    for lv in sweep["runs"][0]["levels"]:
        assert min(lv["alpha_layers"]) > 0.33  # theta <= theta_cp everywhere
        if lv["u0"] in sweep["fluidized_levels"]:
            assert abs(lv["balance_error"]) < 0.03  # dP A + distributor force = buoyant weight


@pytest.mark.mpi
def test_serial_and_2x2_ranks_agree(tmp_path):
    case = _copy(tmp_path)
    res = gfb.run(case, quick=True, variants=["parallel"], quiet=True)
    par = res["variants"]["parallel"]
    ranks = [(r["cfd_ranks"], r["dem_ranks"]) for r in par["runs"]]
    assert ranks == [(1, 1), (2, 2)]
    assert (case / "output" / "parallel-2x2" / "cfd" / "processor1").is_dir()
    assert par["noise_sem_combined"] > 0
    assert par["difference_over_noise"] < 3.0, par
    for err in par["weight_errors"]:
        assert abs(err) < 0.03 + 2 * par["noise_sem_combined"] / res["weight_per_area"]
    for r in par["runs"]:
        assert abs(r["levels"][0]["balance_error"]) < 0.03
