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
  the penetration length (the liquid quantile on the moving droplets, and the
  farthest reach of the droplets still carrying liquid at each film threshold)
  is finite and inside the column; the liquid-fraction slices, the droplet
  side views and the pictures exist, and the side views render again from the
  results file alone.
The farthest reach on synthetic liquid dumps (no run): only injected parcels
above the film threshold count, wetted bed parcels and dried droplets do not.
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


def test_a_start_up_that_does_not_carry_the_bed_is_named() -> None:
    """The stages start only from a bed whose pressure drop is its weight: 0.47 of it (a lost bed) is
    refused with the numbers, 0.97 and 1.05 are not, and 1.15 (a bed pressed on by its stress) is refused."""
    startup = {"dp_bed_over_weight": 0.47, "wall_force_z_over_weight": 0.96,
               "max_cell_theta": {"averaging_window": 1.76}}
    why = fb.bed_not_held(startup)
    assert why is not None and "0.47" in why and "0.96" in why and "1.76" in why
    for ratio in (0.97, 1.05):
        assert fb.bed_not_held({**startup, "dp_bed_over_weight": ratio}) is None
    assert fb.bed_not_held({**startup, "dp_bed_over_weight": 1.15}) is not None
    assert issubclass(fb.BedNotHeldError, fb.CoupledRunError)  # the CLI reports it as a failed run


def _write_liquid_dump(path: Path, step: int, rows: list[tuple[int, int, float, float, float, float, float, float]]
                       ) -> None:
    """A liquid dump as in.dem writes it: id type x y z vx f_pc f_mf."""
    head = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(rows)}\nITEM: BOX BOUNDS ff ff ff\n"
            "0 0.2\n0 0.2\n0 0.65\nITEM: ATOMS id type x y z vx f_pc f_mf\n")
    path.write_text(head + "".join("%d %d %.8g %.8g %.8g %.6g %.10g %.10g\n" % r for r in rows))


def test_farthest_penetration_on_synthetic_snapshots(tmp_path: Path) -> None:
    """Known droplets in liquid dumps every 0.1 s over a 1 s injection from t = 1 s: the farthest reach per
    film threshold, the droplets that must not count, the statistics window and the side-view picture data."""
    start, inject = 1.0, 1.0
    jet = fb.jet_settings("L3", 1000.0, 0.02, start)
    film, x0, y, z = jet["mfilm"], fb.NOZZLE[0], fb.NOZZLE[1], 0.06
    # f_mf is per droplet (in.dem: liquid = sum of f_pc x f_mf; the jet's set_property filmMass is mfilm)
    assert jet["npj"] * film * jet["ratej"] == pytest.approx(fb.TESTS["L3"]["flow"], rel=1e-12)
    # before the injection: a far droplet that must be ignored
    _write_liquid_dump(tmp_path / "liquid.3600.txt", 3600, [(9, 2, 0.19, y, z, 1.0, 1.0, film)])
    for k in range(11):
        step = round((start + 0.1 * k) / fb.DEM_DT)
        _write_liquid_dump(tmp_path / f"liquid.{step}.txt", step, [
            (1, 2, x0 + 0.02, y, z, 10.0, jet["npj"], film),               # a fresh droplet, full film
            (2, 2, x0 + 0.05 + 0.001 * k, y, z + 0.01, 2.0, jet["npj"], 0.3 * film),   # 0.3 of its film
            (3, 2, x0 + 0.09, y, z, 0.1, jet["npj"], 0.05 * film),         # dried below 0.1, above 0.01
            (4, 1, x0 + 0.15, y, z, 0.0, 1e4, 10.0 * film),                # a wetted bed parcel: never counts
            (5, 2, x0 + 0.12, y, z, 0.0, jet["npj"], 1e-3 * film),         # dried below every threshold
        ])
    res = fb.penetration_farthest(tmp_path, jet, start, inject)
    series = res["series"]
    assert len(series["t"]) == 11 and series["t"][0] == pytest.approx(start)
    assert series["farthest_0.1"] == pytest.approx([0.05 + 0.001 * k for k in range(11)], abs=1e-9)
    assert series["farthest_0.01"] == pytest.approx([0.09] * 11, abs=1e-9)
    assert series["farthest_0.5"] == pytest.approx([0.02] * 11, abs=1e-9)
    assert series["droplets_0.1"] == [2] * 11 and series["droplets_0.01"] == [3] * 11
    assert series["droplets_0.5"] == [1] * 11
    # statistics from t >= start + inject / 10: the snapshots k = 1..10
    main = res["farthest"]["0.1"]
    assert res["main_threshold"] == fb.FILM_THRESHOLD == 0.1 and main["samples"] == 10
    assert main["mean"] == pytest.approx(0.05 + 0.0055, abs=1e-9) and main["empty_snapshots"] == 0
    assert res["farthest"]["0.01"]["mean"] == pytest.approx(0.09, abs=1e-9)
    assert res["farthest"]["0.5"]["mean"] == pytest.approx(0.02, abs=1e-9)
    q = res["quantile"]["0.1"]["mean"]      # the 99 % quantile of two droplets: 99 % of the way to the farther
    assert q == pytest.approx(0.02 + 0.99 * (0.05 + 0.0055 - 0.02), abs=1e-9) and q < main["mean"]
    assert res["droplets_mean"] == {"0.1": 2.0, "0.01": 3.0, "0.5": 1.0}
    assert "0.1 x the injected film" in res["definition"]

    pics = fb.droplet_pictures(tmp_path, jet, start, inject)
    assert [p["fraction"] for p in pics["pictures"]] == list(fb.PICTURE_FRACTIONS)
    assert [p["after_start"] for p in pics["pictures"]] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0], abs=1e-9)
    first = pics["pictures"][0]       # k = 2: droplets 1 and 2, at 0.1 mm
    assert first["droplets"] == first["stored"] == 2
    assert first["x"] == [round((x0 + 0.02) / 1e-4), round((x0 + 0.052) / 1e-4)] == [600, 920]
    assert first["z"] == [600, 700] and first["y"] == [1000, 1000] and first["film_permille"] == [1000, 300]
    few = fb.droplet_pictures(tmp_path, jet, start, inject, max_droplets=1)["pictures"][0]
    assert few["droplets"] == 2 and few["stored"] == len(few["x"]) == 1


def test_quick_bed_and_jets(tmp_path: Path) -> None:
    case = tmp_path / "fluidized-bed"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    res = fb.run(case, quick=True, quiet=True)
    saved = json.loads((case / "output" / "results" / "results-quick.json").read_text())
    assert saved["variants"].keys() == {"quick"}
    for png in ("fluidized-bed-quick.png", "jet-quick.png", "jet-droplets-quick.png"):
        assert (case / "output" / "results" / png).stat().st_size > 10_000
    # the droplet side views from the results file alone
    fb.plot_droplets(saved, tmp_path / "again.png")
    assert (tmp_path / "again.png").stat().st_size > 10_000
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
        assert j["parcels_missing_max"] == 0  # at every thermo row, not only at the end
        assert j["liquid_injected"] / j["jet_parcels"] == pytest.approx(fb.TESTS[test]["flow"] * window, rel=1e-12)
        assert j["liquid_balance_max_error"] < 1e-12
        assert 0 < pen["mean"] <= fb.WIDTH - fb.NOZZLE[0]
        # the droplets leave the nozzle at the jet speed and slow down along the jet
        vx = np.array(j["droplet_velocity_profile"]["vx"])
        assert vx[0] == pytest.approx(fb.TESTS[test]["speed"], rel=0.1) and np.nanmin(vx) < 0.2 * vx[0]
        field = np.array(j["slice"]["field"])
        assert field.shape == (rv["settings"]["cells"][2], rv["settings"]["cells"][0]) and field.max() > 0
        # the farthest reach of the droplets still carrying liquid, per film threshold
        far = j["penetration_farthest"]
        print(f"quick {test}: farthest droplet " + ", ".join(
            f"film > {k}: {far['farthest'][k]['mean'] * 100:.2f} cm (sem {far['farthest'][k]['sem'] * 100:.2f}, "
            f"99 % {far['quantile'][k]['mean'] * 100:.2f} cm, {far['droplets_mean'][k]:.0f} droplets)"
            for k in ("0.1", "0.01", "0.5")))
        assert rv[f"{test}_penetration_farthest_mean"] == far["farthest"]["0.1"]["mean"]
        assert far["farthest"]["0.1"]["samples"] == pen["samples"]
        for k in ("0.1", "0.01", "0.5"):
            for m in ("farthest", "quantile"):
                assert math.isfinite(far[m][k]["mean"]) and 0 < far[m][k]["mean"] <= fb.WIDTH - fb.NOZZLE[0]
            assert far["quantile"][k]["mean"] <= far["farthest"][k]["mean"]
        # a lower threshold counts more droplets: it reaches at least as far, in every snapshot
        s = j["series"]
        assert np.all(np.array(s["farthest_0.01"]) >= np.array(s["farthest_0.1"]))
        assert np.all(np.array(s["farthest_0.1"]) >= np.array(s["farthest_0.5"]))
        pics = j["droplet_pictures"]["pictures"]
        assert [p["after_start"] for p in pics] == pytest.approx(
            [f * rv["settings"]["inject"] for f in fb.PICTURE_FRACTIONS],
            abs=rv["settings"]["liquid_every"] / 2 + 1e-9)
        for p in pics:
            assert 0 < p["stored"] == len(p["x"]) == len(p["z"]) <= fb.PICTURE_DROPLETS
            x = np.array(p["x"]) * fb.PICTURE_UNIT
            assert x.min() >= 0 and x.max() <= fb.WIDTH and min(p["film_permille"]) > 1000 * fb.FILM_THRESHOLD - 1


def test_collision_cells_against_the_model_equations() -> None:
    """Two parcels of the bed and one droplet in one cell, one bed parcel alone in another: u_eq (Eq. 4),
    u_rms (Eq. 14), phi (Eq. 8), K_u + K_t (Eq. 61), r_32 (Eq. 19), theta_p (Eq. 15) and tau_coll (Eq. 13)
    by hand; a cell without droplet is a bed cell only at theta_p >= 0.1."""
    cells = (10, 10, 32)
    dx, dz = fb.WIDTH / 10, fb.HEIGHT / 32
    film = 3e-8
    rb, rd = fb.D / 2, fb.D_DROP / 2
    mb = fb.RHO_P * 4 / 3 * math.pi * rb**3
    md_core, md = 1e-9, 1e-9 + 0.8 * film
    nb = 0.05 * dx * dx * dz / (4 / 3 * math.pi * rb**3)     # each bed parcel: theta 0.05 in its cell
    c = {"type": np.array([1, 1, 2, 1]), "x": np.array([0.5, 0.7, 0.6, 5.5]) * dx,
         "y": np.array([0.5, 0.5, 0.5, 0.5]) * dx, "z": np.array([0.5, 0.5, 0.5, 0.5]) * dz,
         "vx": np.array([0.1, -0.1, 5.0, 0.2]), "vy": np.zeros(4), "vz": np.array([0.0, 0.2, 0.0, 0.0]),
         "radius": np.array([rb, rb, rd, rb]), "mass": np.array([mb, mb, md, mb]),
         "pc": np.array([nb, nb, 100.0, nb]), "mf": np.array([0.0, 0.0, 0.8 * film, 0.0])}
    res = fb.collision_cells(c, cells, film)
    assert res is not None and res["jet_cells"] == 1
    w = c["pc"][:3] * c["mass"][:3]
    ueq = np.array([np.sum(w * c[k][:3]) / w.sum() for k in ("vx", "vy", "vz")])
    du2 = sum((c[k][:3] - ueq[j]) ** 2 for j, k in enumerate(("vx", "vy", "vz")))
    urms = math.sqrt(np.sum(w * du2) / w.sum())
    phi = 100.0 * 0.8 * film / (2 * nb * mb + 100.0 * md_core)
    r32 = (2 * nb * rb**3 + 100 * rd**3) / (2 * nb * rb**2 + 100 * rd**2)
    volume = dx * dx * dz
    theta_p = (2 * nb * rb**3 + 100 * rd**3) * 4 / 3 * math.pi / volume
    theta_s = (2 * nb * mb + 100 * md_core) / fb.RHO_P / volume
    theta_cp = min(fb.CLOSEPACK * theta_p / theta_s, 1.0)
    tau = 1 / (urms / r32 * theta_p * theta_cp / (theta_cp - theta_p))
    jet = res["jet"]
    assert jet["u_eq_x"] == pytest.approx(ueq[0], rel=1e-12) and jet["u_rms"] == pytest.approx(urms, rel=1e-12)
    assert jet["phi"] == pytest.approx(phi, rel=1e-12)
    assert jet["efficiency"] == pytest.approx((fb.RATE[0] + phi * fb.RATE[1]) / (1 + phi), rel=1e-12)
    assert jet["r32"] == pytest.approx(r32, rel=1e-12) and jet["theta_p"] == pytest.approx(theta_p, rel=1e-12)
    assert jet["tau_coll_median"] == pytest.approx(tau, rel=1e-12)
    assert jet["jet_mass_share"] == pytest.approx(100 * md / (2 * nb * mb + 100 * md), rel=1e-12)
    # the lone bed parcel's cell: theta_p 0.05 < 0.1 is not a bed cell; at 0.1 it is, with u_rms 0
    assert res["bed"]["cells"] == 0
    c["pc"][3] = 2 * nb
    bed = fb.collision_cells(c, cells, film)["bed"]
    assert bed["cells"] == 1 and bed["u_rms"] == 0.0 and bed["theta_p"] == pytest.approx(0.1, rel=1e-9)
    assert bed["tau_coll_median"] is None      # u_rms = 0: no collisions (tau infinite)
    # no droplet carrying liquid: no jet cell
    c["mf"][2] = 0.0
    assert fb.collision_cells(c, cells, film) is None
