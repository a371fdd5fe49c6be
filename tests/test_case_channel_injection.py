"""cases/channel-injection through `bgkcfd run-case --quick`: LIGGGHTS + bgkParcelFoam, two-way,
real sockets, fix bgk/collision on the CFD cells (smoke size: Cases 1 and 5, coarse grid, jet from 0.2 s).

Checks that the pipeline produces every profile, picture and number, and the
physical invariants: liquid injected = liquid in the domain + liquid that left
(round-off of the bookkeeping), the jet's centreline velocity approaches u_eq
monotonically (within 3 standard errors per cell), the liquid spread falls
downstream (no step up beyond 3 standard errors, and no fitted rise over the
downstream half of the jet), and falls faster than in the same run without
liquid exchange; u_rms and tau_coll next to the nozzle are the committed smoke
run's within its noise."""

import json
import math
import re
import shutil
from pathlib import Path

import pytest

from bgkcfd._channel import decreasing
from bgkcfd._profile_fits import fitted_trend
from bgkcfd.cli import main

pytestmark = pytest.mark.openfoam
CASE = Path(__file__).resolve().parents[1] / "cases" / "channel-injection"
COMMITTED = CASE / "results" / "quick"  # the committed smoke results
PROFILES = ("u_liquid", "u_jet", "u_eq", "u_rms", "tau_coll", "sigma_hat", "jet_liquid_fraction", "theta_p")
PICTURES = ("velocity-smoke", "tau_coll-smoke", "sigma_hat-smoke", "jet_liquid-smoke", "history-smoke",
            "slice-smoke-case1", "slice-smoke-case5")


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


def reached_cells(run):
    """Indices of the cells the jet reached in the averaging window (jet parcels in >= 90 % of the snapshots)."""
    p = run["profiles"]
    return [i for i, s in enumerate(p["u_jet"]["samples"]) if s >= 0.9 * len(p["times"])]


def trend(run, q, cells):
    """fitted_trend of ln(q) over the given cells."""
    p = run["profiles"]
    return fitted_trend([p["x"][i] for i in cells], [p[q]["mean"][i] for i in cells], [p[q]["sem"][i] for i in cells])


def ratio_trend(on, off, q, cells):
    """fitted_trend of ln(q_on / q_off): its slope is the difference of the two runs' fitted log-slopes
    (one set of weights for both); the runs' standard errors combined as if independent (they share the
    insertion seeds: where their noise is correlated, the true error of the ratio is smaller)."""
    a, b = on["profiles"][q], off["profiles"][q]
    ratio = [a["mean"][i] / b["mean"][i] for i in cells]
    sem = [r * math.hypot(a["sem"][i] / a["mean"][i], b["sem"][i] / b["mean"][i]) for r, i in zip(ratio, cells)]
    return fitted_trend([on["profiles"]["x"][i] for i in cells], ratio, sem)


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
    # over all the reached cells the fitted decay is beyond noise, not only the first against the last cell
    cells = reached_cells(run)
    for q in ("sigma_hat", "jet_liquid_fraction"):
        t = trend(run, q, cells)
        assert t["falls"], (q, t)


def test_liquid_spread_does_not_rise_over_the_downstream_half(smoke):
    """The per-cell step check passes a profile that rises by many small steps; a weighted fit of ln q over
    the downstream half of the reached cells sees their sum. Downstream the velocities have equilibrated
    (u_rms ~ 5 mm/s), so exchange has stopped: sigma-hat and the droplets' share may stay level, not rise."""
    run = smoke[1]["runs"]["smoke-case1"]
    cells = reached_cells(run)
    downstream = cells[len(cells) // 2:]
    assert len(downstream) >= 3
    for q in ("sigma_hat", "jet_liquid_fraction"):
        t = trend(run, q, downstream)
        assert not t["rises"], (q, t)


def _smooth_profile(first: float, step: float, cells: int = 10, sem: float = 0.01):
    """x [m], values first * (1 + step)^i and standard errors sem * value (relative noise sem)."""
    x = [0.015 + 0.03 * i for i in range(cells)]
    values = [first * (1.0 + step) ** i for i in range(cells)]
    return x, values, [sem * v for v in values]


def test_trend_check_flags_a_smooth_rise_the_step_check_passes():
    # +1 % per cell with 1 % noise per cell: each step is 0.7 combined standard errors (no step violation),
    # the nine steps together 9 % of the first value
    x, values, sems = _smooth_profile(9.2e-4, 0.01)
    assert decreasing(values, sems)["violations"] == 0
    t = fitted_trend(x, values, sems)
    assert t["rises"] and not t["falls"], t
    assert t["slope"] == pytest.approx(math.log(1.01) / 0.03, rel=1e-9)
    assert t["z"] > 5.0
    # the same rise on the linear scale
    assert fitted_trend(x, values, sems, log=False)["rises"]


def test_trend_check_passes_a_falling_profile():
    x, values, sems = _smooth_profile(1.7e-3, -0.03)
    t = fitted_trend(x, values, sems)
    assert t["falls"] and not t["rises"], t
    assert t["change"] == pytest.approx(0.97**9, rel=1e-9)
    # a level profile with noise neither rises nor falls
    level = [1e-3 * (1.0 + 0.005 * (-1) ** i) for i in range(10)]
    t = fitted_trend(x, level, [1e-5] * 10)
    assert not t["rises"] and not t["falls"], t


def test_trend_check_refuses_zero_errors_negative_logs_and_fewer_than_three_cells():
    x, values, sems = _smooth_profile(1e-3, 0.0, cells=4)
    with pytest.raises(ValueError, match="standard error 0.0"):
        fitted_trend(x, values, [*sems[:3], 0.0])
    with pytest.raises(ValueError, match="value -1.0"):
        fitted_trend(x, [*values[:3], -1.0], sems)
    with pytest.raises(ValueError, match="2 cells"):
        fitted_trend(x, [values[0], None, None, values[3]], sems)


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
    with it switched off (same run otherwise) the droplets keep their liquid and sigma-hat falls less.

    Compared by the fitted decay of ln(q) over the cells both runs' jets reached: the slope of ln(q_on /
    q_off) (the with-exchange slope less the without) must be negative beyond 3 standard errors."""
    on, off = smoke[1]["runs"]["smoke-case1"], no_liquid_exchange
    cells = sorted(set(reached_cells(on)) & set(reached_cells(off)))
    assert len(cells) >= 6
    # without exchange the droplets hold all the liquid everywhere; with it they have given a part away
    assert min(off["profiles"]["jet_liquid_fraction"]["mean"][i] for i in cells) > 0.99
    for q in ("sigma_hat", "jet_liquid_fraction"):
        with_exchange, without = trend(on, q, cells), trend(off, q, cells)
        difference = ratio_trend(on, off, q, cells)
        assert difference["falls"], (q, difference, with_exchange, without)
        assert with_exchange["slope"] < without["slope"], (q, with_exchange, without)


def _set_dem_variables(run_dir: Path, **values: float) -> None:
    """Change DEM variables in a written run folder's coupled.toml (its inline ``[dem] variables`` table)."""
    toml = run_dir / "coupled.toml"
    text = toml.read_text()
    for name, value in values.items():
        text, n = re.subn(rf"(?<=[{{,] ){name} = [^,}}]+", f"{name} = {value!r}", text)
        assert n == 1, name
    toml.write_text(text)


def _feed_start(tmp_path: Path, windows_per_insertion: int) -> dict:
    """The first 0.176 s of the smoke Case 1 (the feed alone) with one insertion every ``windows_per_insertion``
    windows, half way between two exchanges, in slabs as deep as the feed (and jet) move between two
    insertions; the force of the parcels on the gas over its last 0.096 s (48 CFD steps)."""
    from dataclasses import replace

    from bgkcfd import run_coupled
    from bgkcfd.cases import channel_injection as ch

    grid, case = replace(ch.GRIDS["smoke"], end=0.176), ch.CASES[1]
    run_dir = tmp_path / f"feed-every-{windows_per_insertion}"
    ch.write_run(CASE, run_dir, case, grid)
    variables = ch.dem_variables(case, grid)
    assert variables["insevery"] == grid.interval and 0 < variables["insstart"] < grid.interval
    _set_dem_variables(run_dir, **{name: variables[name] * windows_per_insertion
                                   for name in ("insevery", "slabb", "slabj")})
    run_coupled(run_dir, progress=None)
    return ch.gas_force_steadiness(run_dir / "cfd", t_from=0.08)


def test_gas_force_is_steady_with_one_insertion_per_window(tmp_path):
    """The feed inserted every window gives the gas the same inflow every CFD step: the force of the parcels
    on the gas has parcel noise only (lag-1 autocorrelation near 0). Control: the same feed inserted every
    second window makes the inlet cells' volume fraction jump every second step, and the force alternates
    (autocorrelation -0.95, its spread 25 times larger)."""
    every_window, every_second = _feed_start(tmp_path, 1), _feed_start(tmp_path, 2)
    assert every_second["lag1_autocorrelation"] < -0.8, every_second
    assert every_window["lag1_autocorrelation"] > -0.5, every_window
    assert every_window["std_x"] < 0.2 * every_second["std_x"], (every_window, every_second)


def _feed_upstream(tmp_path: Path, inlet_wall: bool) -> tuple[dict, float]:
    """0.088 s of the smoke Case 5 with its feed inserted moving upstream at the feed speed (the gas flows
    downstream), with or without the inlet's reflecting wall: the parcel balance and the inlet's momentum."""
    from dataclasses import replace

    from bgkcfd import run_coupled
    from bgkcfd._channel import parcel_balance, read_thermo_runs
    from bgkcfd.cases import channel_injection as ch

    grid, case = replace(ch.GRIDS["smoke"], end=0.088), ch.CASES[5]
    run_dir = tmp_path / ("with-inlet-wall" if inlet_wall else "without")
    ch.write_run(CASE, run_dir, case, grid)
    _set_dem_variables(run_dir, us=-case.feed_speed)
    if not inlet_wall:
        dem = run_dir / "dem" / "in.dem"
        text = dem.read_text()
        for line, without in (("fix inlet all wall/reflect xlo 0.0 units box\n", ""),
                              ("f_cfd[10] f_inlet[1]", "f_cfd[10]")):
            assert text.count(line) == 1, line
            text = text.replace(line, without)
        dem.write_text(text)
    run_coupled(run_dir, progress=None)
    log = run_dir / "dem" / "log.liggghts"
    momentum = float(read_thermo_runs(log)[-1]["inlet[1]"][-1]) if inlet_wall else 0.0
    return parcel_balance(log), momentum


def test_parcels_pushed_back_across_the_inlet_are_reflected_not_lost(tmp_path):
    """A parcel that crosses the inlet upstream is outside the mesh (no drag) and would fly out of the DEM box,
    which LIGGGHTS does without an error. The inlet's reflecting wall sends it back: every parcel inserted is
    in the box or was deleted past the outlet, and the wall gave the particles downstream momentum. Control:
    without the wall the parcel balance finds the parcels that left."""
    (with_wall, momentum), (without, _) = _feed_upstream(tmp_path, True), _feed_upstream(tmp_path, False)
    assert without["max_missing"] > 100, without["missing"]
    assert with_wall["max_missing"] == 0 and with_wall["first_missing_time"] is None, with_wall["missing"]
    assert momentum > 0


def test_no_parcel_leaves_the_box_but_through_the_outlet(smoke):
    for name, run in smoke[1]["runs"].items():
        assert run["parcel_balance"]["max_missing"] == 0, (name, run["parcel_balance"]["missing"])


@pytest.mark.parametrize("q", ["u_rms", "tau_coll"])
@pytest.mark.parametrize("cell", [0, 1])
def test_collision_magnitude_next_to_the_nozzle_as_committed(smoke, q, cell):
    """u_rms and tau_coll in the first two cells (0-6 cm) of Case 1, where the 5 m/s jet meets the feed,
    against the committed smoke run's: within 3 standard errors of the difference of two runs (each run's
    from its 5 batch means, combined as independent). Next to the nozzle the jet's slowing sets u_rms, and
    the slowing is set by the collision rate: doubling K_S and K_L (1/tau_u and 1/tau_t doubled) moved
    u_rms of the second cell by -6.5 and tau_coll there by +4.6 of these errors, halving them u_rms by +3.7;
    a factor 2 on the rate of Eq. 13 itself also halves or doubles the tau_coll reported (first cell -6.9 /
    +6.9). Runs of this scene at two commits of the same model differed by <= 0.2 of these errors."""
    run = smoke[1]["runs"]["smoke-case1"]["profiles"][q]
    committed = json.loads((COMMITTED / "smoke-case1.json").read_text())["profiles"][q]
    assert run["sem"][cell] > 0 and committed["sem"][cell] > 0
    noise = math.hypot(run["sem"][cell], committed["sem"][cell])
    assert abs(run["mean"][cell] - committed["mean"][cell]) < 3.0 * noise, (run["mean"][cell], committed["mean"][cell],
                                                                           noise)


@pytest.mark.openfoam
@pytest.mark.parametrize("number", [1, 3])
def test_particle_stress_is_written_for_the_dense_feed_only(tmp_path, number):
    """Case 3 (feed 0.4) runs with HarrisCrighton, the others without, as OpenFOAM reads the written dictionary
    (a placeholder left in a comment once hid the block from the solver)."""
    import subprocess

    from bgkcfd._coupled import OPENFOAM_ENV
    from bgkcfd.cases.channel_injection import CASES, CLOSEPACK, GRIDS, write_run

    run = tmp_path / "run"
    write_run(Path(__file__).resolve().parents[1] / "cases" / "channel-injection", run, CASES[number], GRIDS["coarse"])
    (run / "cfd" / "constant" / "couplingRun").write_text('endpoint "ipc";\n')  # written by the runner at run time
    props = run / "cfd" / "constant" / "couplingProperties"
    assert "PACKING_MODEL" not in props.read_text() and "SMOOTHING_LENGTH" not in props.read_text()

    def entry(name: str) -> str:
        out = subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}" && foamDictionary -entry {name} -value "{props}"'],
                             capture_output=True, text=True, check=True)
        return out.stdout.strip()

    if number == 3:
        assert entry("packingModel") == "HarrisCrighton"
        assert float(entry("HarrisCrightonCoeffs/alphaPacked")) == CLOSEPACK
    else:
        assert entry("packingModel") == "none"
