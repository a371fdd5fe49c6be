"""cases/channel-injection through `bgkcfd run-case --quick`: LIGGGHTS + bgkParcelFoam, two-way,
real sockets, fix bgk/collision on the CFD cells (smoke size: Cases 1 and 5, coarse grid, jet from 0.2 s).

Checks that the pipeline produces every profile, picture and number, and the
physical invariants: liquid injected = liquid in the domain + liquid that left
(round-off of the bookkeeping), the jet's centreline velocity approaches u_eq
monotonically (within 3 standard errors per cell), the liquid spread falls
downstream."""

import json
import shutil
from pathlib import Path

import pytest

from bgkcfd.cli import main

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "channel-injection"
PROFILES = ("u_liquid", "u_jet", "u_eq", "u_rms", "tau_coll", "sigma_hat", "jet_liquid_fraction", "theta_p")
PICTURES = ("velocity-smoke", "tau_coll-smoke", "sigma_hat-smoke", "jet_liquid-smoke", "history-smoke",
            "slice-smoke-case1", "slice-smoke-case5", "slices")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    case = tmp_path_factory.mktemp("channel") / "channel-injection"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("output", "results"))
    assert main(["run-case", str(case), "--quick"]) == 0
    return case, json.loads((case / "output" / "results" / "quick" / "results.json").read_text())


def reached(run, q):
    """Profile values of the cells the jet reached in the averaging window."""
    p = run["profiles"]
    n = len(p["times"])
    return [v for v, s in zip(p[q]["mean"], p["u_jet"]["samples"]) if s >= 0.9 * n]


def test_pipeline_produces_every_profile_picture_and_number(smoke):
    case, res = smoke
    assert set(res["runs"]) == {"smoke-case1", "smoke-case5"}
    assert res["machine"]["cpu"] and res["machine"]["node"] and len(res["commit"]) == 40
    for name in PICTURES:
        assert (case / "output" / "results" / "quick" / f"{name}.png").stat().st_size > 10_000, name
    for name, run in res["runs"].items():
        assert (case / "output" / "results" / "quick" / f"{name}.json").exists()
        assert run["command"] == "bgkcfd run-case cases/channel-injection --quick"
        assert run["machine"]["cpu"] and run["machine"]["node"] and len(run["commit"]) == 40
        assert run["jet_reached_cells"] >= 6, name
        liquid = run["case"]["injected"] == "liquid"
        for q in PROFILES:
            values = reached(run, q)
            if q in ("u_liquid", "sigma_hat", "jet_liquid_fraction") and not liquid:
                assert all(v is None for v in values), (name, q)
                continue
            assert len(values) >= 6 and all(v is not None for v in values), (name, q)
        # tau_coll > 0 where the jet collides with the feed; more parcels than in the jet alone
        assert all(v > 0 for v in reached(run, "tau_coll"))
        assert 0.1 < reached(run, "theta_p")[3] < 0.35
        # the harness' u_eq (Eq. 4 from the dumped parcels) is the fix's, cell by cell: the dump holds
        # every parcel of the centreline cells and the collision step conserves momentum
        assert run["profiles"]["u_eq_fix_max_error"] < 1e-9
        assert run["slice_parcels"] > 500
        # the jet's mass flow is the stated one (inserted parcels x N_p x particle mass)
        assert run["jet_mass_flow_measured"] == pytest.approx(run["case"]["jet_mass_flow"], rel=0.02)


def test_liquid_injected_equals_liquid_in_domain_plus_liquid_left(smoke):
    _, res = smoke
    bal = res["runs"]["smoke-case1"]["liquid_balance"]
    final = bal["final"]
    assert final["injected"] > 0 and final["in_domain"] > 0
    # some liquid has left through the outlet only if the jet got there; never negative
    assert final["left"] >= 0
    assert bal["max_relative_error"] < 1e-12
    assert final["injected"] == pytest.approx(final["in_domain"] + final["left"], rel=1e-12)


@pytest.mark.parametrize("name", ["smoke-case1", "smoke-case5"])
def test_jet_velocity_approaches_u_eq_monotonically(smoke, name):
    run = smoke[1]["runs"][name]
    a = run["approach_to_u_eq"]
    # the jet enters at 5 m/s into a 1.25 m/s feed: faster than its cell's u_eq at first
    assert a["first_gap"] > 1.0
    assert a["violations"] == 0, a["gap"]
    assert abs(a["last_gap"]) < 0.05 * a["first_gap"]
    assert run["equilibrium_distance"] is not None and run["equilibrium_distance"] < 0.3


def test_liquid_spread_decreases_downstream(smoke):
    run = smoke[1]["runs"]["smoke-case1"]
    s = run["sigma_hat_decrease"]
    assert s["violations"] == 0
    sig = reached(run, "sigma_hat")
    # sigma-hat has fallen where the velocities have equilibrated (after that the film freezes: u_rms -> 0)
    k = round(run["equilibrium_distance"] / (0.6 / run["grid"]["cells"][0]) - 0.5)
    assert sig[k] < 0.8 * sig[0]
    # the droplets only give liquid away: their share of the cell's liquid falls downstream
    f = run["jet_liquid_fraction_decrease"]
    assert f["violations"] == 0 and f["last"] < f["first"]


@pytest.fixture(scope="module")
def no_liquid_exchange(tmp_path_factory):
    """Case 1 of the smoke run again with liquid exchange switched off: R = (K_u + K_t)/K_t = 1e9 makes
    K_t, the film-exchange efficiency of Eq. 36, 1e9 times smaller (velocities still relax)."""
    from bgkcfd import run_coupled
    from bgkcfd.cases import channel_injection as ch

    run_dir = tmp_path_factory.mktemp("channel-control") / "smoke-case1-no-exchange"
    grid, case = ch.GRIDS["smoke"], ch.CASES[1]
    ch.write_run(CASE, run_dir, case, grid)
    toml = run_dir / "coupled.toml"
    text = toml.read_text()
    assert f"rr = {ch.R_RATIO!r}" in text
    toml.write_text(text.replace(f"rr = {ch.R_RATIO!r}", "rr = 1000000000.0"))
    run_coupled(run_dir, progress=None)
    return ch.analyse(run_dir, case, grid)


def test_liquid_leaves_the_droplets_only_by_exchange(smoke, no_liquid_exchange):
    """sigma-hat and the droplets' share of the liquid fall downstream because of the film exchange:
    with it switched off (same run otherwise) the droplets keep their liquid and sigma-hat falls less."""
    on, off = smoke[1]["runs"]["smoke-case1"], no_liquid_exchange
    share_on, share_off = reached(on, "jet_liquid_fraction"), reached(off, "jet_liquid_fraction")
    # without exchange the droplets hold all the liquid everywhere; with it they have given a part away
    assert min(share_off) > 0.99
    assert share_on[-1] < share_off[-1] - 0.05
    sig_on, sig_off = reached(on, "sigma_hat"), reached(off, "sigma_hat")
    n = min(len(sig_on), len(sig_off))
    assert sig_on[n - 1] / sig_on[0] < sig_off[n - 1] / sig_off[0]
