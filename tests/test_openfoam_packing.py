"""Particle-pressure (packing) model of bgkParcelFoam: parcels without contacts.

* unit level (bgkParcelFoam on a static parcel file): the written field
  ``tauPacking`` equals tau_p(theta) = P_s theta^beta / max(theta_cp - theta,
  eps (1 - theta)) of the written ``thetaParcels`` up to the branch switch
  theta_s, and beyond it the linear continuation (default) or the floor
  branch (``denseBranch floor``); with the linear branch the stiffness, and
  with it the stable window, stays bounded in over-packed cells; the gas
  (p, U) is the same with and without packing (the force acts on the
  parcels only); bad coefficients stop with an error naming keyword and
  value;
* coupled (real LIGGGHTS ``pair_style none`` + real bgkParcelFoam): parcels of
  150 um, 1500 kg/m^3 (FCC density; larger than FCC's 70 um so that the bed
  comes to rest within 0.4 s) settle in a closed column of air at rest.
  With ``packingModel none`` they over-pack the bottom cells; with
  ``HarrisCrighton`` the bed stops below theta_cp and the packing force
  carries its buoyant weight.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import read_dump, read_thermo, run_coupled
from bgkcfd._coupled import OPENFOAM_ENV
from bgkcfd.cases import settling

pytestmark = pytest.mark.openfoam
REPO = Path(__file__).resolve().parents[1]
SETTLING = REPO / "cases" / "settling"
PACKED_BED = REPO / "openfoam-solver" / "tests" / "packedBed"

G = 9.81
RHO_F = 1.2
# HarrisCrighton coefficients of both tests: tau(theta_cp) = 180 Pa, above the
# bed's buoyant weight per area (~80 Pa), so the bed can stop below theta_cp
HC = dict(alphaPacked=0.6, pSolid=10.0, beta=2.0, eps=0.05)

# Coupled column: 2 x 2 mm, 20 mm high, 1 x 1 x 20 cells (closed bottom, outlet on top)
COLUMN = dict(d=150e-6, rho=1500.0, n=2000, np=5.3, width=0.002, height=0.02, cells=(1, 1, 20), end=0.4,
              cfd_dt=2e-4, dem_dt=1e-5, interval=20, drag="Gidaspow")
POUR_TOP = 0.016  # parcels start uniformly random in 0 < z < 16 mm (theta ~ 0.30)
DUMP_EVERY = 2000  # DEM steps between snapshots (20 ms)


def tau_hc(theta: np.ndarray, alphaPacked: float, pSolid: float, beta: float, eps: float) -> np.ndarray:
    """Harris-Crighton particle stress [Pa], both branches (``denseBranch floor``)."""
    return pSolid * theta**beta / np.maximum(alphaPacked - theta, eps * (1.0 - theta))


def dense_branch_start(alphaPacked: float, pSolid: float, beta: float, eps: float) -> tuple[float, float]:
    """The switch theta_s between the two branches and the first branch's slope there [Pa]."""
    ts = (alphaPacked - eps) / (1.0 - eps)
    d = alphaPacked - ts
    return ts, pSolid * (beta * ts ** (beta - 1) * d + ts**beta) / d**2


def tau_p(theta: np.ndarray, alphaPacked: float, pSolid: float, beta: float, eps: float) -> np.ndarray:
    """The default stress of openfoam-solver/lib/packingModels/packingModel.H: Harris-Crighton up to the
    switch theta_s, beyond it continued with its slope there."""
    ts, slope = dense_branch_start(alphaPacked, pSolid, beta, eps)
    tau_s = tau_hc(np.array(ts), alphaPacked, pSolid, beta, eps)
    return np.where(theta > ts, tau_s + slope * (theta - ts), tau_hc(theta, alphaPacked, pSolid, beta, eps))


def dtau_p_dtheta(theta: np.ndarray, alphaPacked: float, pSolid: float, beta: float, eps: float) -> np.ndarray:
    """Slope of `tau_p` [Pa]: Harris-Crighton's derivative up to the switch, the switch's slope beyond."""
    ts, slope = dense_branch_start(alphaPacked, pSolid, beta, eps)
    d = np.maximum(alphaPacked - np.minimum(theta, ts), 1e-300)
    first = pSolid * (beta * theta ** (beta - 1) * d + theta**beta) / d**2
    return np.where(theta > ts, slope, first)


def packing_entry(model: str, **extra: str) -> str:
    """couplingProperties lines selecting a packing model (``extra``: more coefficients)."""
    if model == "none":
        return "packingModel none;\n"
    coeffs = " ".join([f"{k} {v!r};" for k, v in HC.items()] + [f"{k} {v};" for k, v in extra.items()])
    return f"packingModel {model};\n{model}Coeffs {{ {coeffs} }}\n"


# ---------------------------------------------------------------- unit level

def read_internal_field(path: Path) -> np.ndarray:
    """internalField of an ascii OpenFOAM volScalarField (uniform or nonuniform)."""
    text = path.read_text()
    m = re.search(r"internalField\s+uniform\s+([^;]+);", text)
    if m:
        return np.array([float(m.group(1))])
    m = re.search(r"internalField\s+nonuniform\s+List<scalar>\s*(\d+)\s*\(([^)]*)\)", text)
    assert m, f"no internalField in {path}"
    values = np.array(m.group(2).split(), dtype=float)
    assert values.size == int(m.group(1))
    return values


def run_static(case: Path, packing: str | None) -> subprocess.CompletedProcess[str]:
    """packedBed with its static parcel file, `packing` appended to couplingProperties."""
    if not case.exists():
        shutil.copytree(PACKED_BED, case)
        subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}" && blockMesh > log.blockMesh 2>&1 && '
                        "python3 generateParcels.py > log.generateParcels"], cwd=case, check=True)
    for d in case.glob("0.*"):
        shutil.rmtree(d)
    shutil.rmtree(case / "postProcessing", ignore_errors=True)
    props = case / "constant" / "couplingProperties"
    # centre kernel: the parcel file is located in ~1 s instead of ~4 s
    base = props.read_text().split("// -- packing --")[0].replace("voidFractionModel   divided;",
                                                                   "voidFractionModel   centre;")
    props.write_text(base + ("// -- packing --\n" + packing if packing else ""))
    # two steps of 5 ms are enough: the parcels are static (writeControl timeStep)
    control = case / "system" / "controlDict"
    control.write_text(re.sub(r"^endTime\s+[^;]+;", "endTime 0.01;", control.read_text(), flags=re.M))
    control.write_text(re.sub(r"^writeInterval\s+[^;]+;", "writeInterval 2;", control.read_text(), flags=re.M))
    return subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}" && exec bgkParcelFoam'], cwd=case,
                          capture_output=True, text=True, timeout=120)


def test_stress_field_matches_formula_and_gas_is_untouched(tmp_path: Path) -> None:
    case = tmp_path / "packedBed"
    default = run_static(case, None)
    assert default.returncode == 0, default.stdout[-2000:]
    assert "packingModel      none" in default.stdout
    p0, u0 = (case / "0.01" / "p").read_text(), (case / "0.01" / "U").read_text()
    assert not (case / "0.01" / "tauPacking").exists()
    assert not (case / "postProcessing" / "bgkParcelCoupling" / "0" / "packing.dat").exists()

    explicit_none = run_static(case, packing_entry("none"))
    assert explicit_none.returncode == 0
    assert (case / "0.01" / "p").read_text() == p0

    hc = run_static(case, packing_entry("HarrisCrighton"))
    assert hc.returncode == 0, hc.stdout[-2000:]
    assert "packingModel      HarrisCrighton (alphaPacked 0.6, pSolid 10 Pa, beta 2, eps 0.05" in hc.stdout
    theta = read_internal_field(case / "0.01" / "thetaParcels")
    tau = read_internal_field(case / "0.01" / "tauPacking")
    assert theta.max() > 0.5 and (theta == 0).any()  # bed cells and empty cells
    ref = tau_p(theta, **HC)
    # both fields are written with 10 digits; d ln(tau)/d ln(theta) is up to ~15 here
    np.testing.assert_allclose(tau, ref, rtol=2e-8, atol=1e-12)
    print(f"\ntau_p: {theta.size} cells, theta {theta.min():.3f}..{theta.max():.3f}, "
          f"tau {tau.min():.4g}..{tau.max():.4g} Pa, max rel. dev. from formula "
          f"{np.max(np.abs(tau - ref) / np.maximum(ref, 1e-300)):.2e}")
    # the packing force acts on the parcels only: gas pressure and velocity unchanged
    assert (case / "0.01" / "p").read_text() == p0
    assert (case / "0.01" / "U").read_text() == u0
    rows = packing_rows(case)
    assert np.all(np.isfinite(rows))
    assert rows[-1, 1] == pytest.approx(theta.max(), rel=1e-9)
    assert rows[-1, 2] == pytest.approx(tau.max(), rel=1e-9)


def packing_rows(case: Path) -> np.ndarray:
    """postProcessing/bgkParcelCoupling/0/packing.dat: time maxTheta maxTau maxDTauDTheta sumF_xyz stableWindow
    nCapped diffusionNumber."""
    return np.loadtxt(case / "postProcessing" / "bgkParcelCoupling" / "0" / "packing.dat", ndmin=2)


def test_diffusion_number_is_stress_slope_over_drag_per_step(tmp_path: Path) -> None:
    """packing.dat's diffusion number, max over cells of theta (dtau/dtheta) / Ksl * deltaT / dx^2: the
    explicit step's number of the diffusion by which the stress spreads theta (parcels at their drag-limited
    slip), from the written theta and Ksl fields with this file's stress formula (2 mm cells, 5 ms step)."""
    case = tmp_path / "packedBed"
    hc = run_static(case, packing_entry("HarrisCrighton"))
    assert hc.returncode == 0, hc.stdout[-2000:]
    theta = read_internal_field(case / "0.01" / "thetaParcels")
    ksl = read_internal_field(case / "0.01" / "Ksl")
    bed = ksl > 0
    assert bed.any() and (~bed).any()  # cells without parcels have no drag and no diffusivity
    diffusivity = theta[bed] * dtau_p_dtheta(theta[bed], **HC) / ksl[bed]
    expected = diffusivity.max() * 0.005 / 0.002**2
    rows = packing_rows(case)
    assert rows.shape[1] == 10
    # theta and Ksl are written with 10 digits
    assert rows[-1, 9] == pytest.approx(expected, rel=1e-7)
    print(f"\ndiffusion number {rows[-1, 9]:.4g} (from the fields {expected:.4g}), diffusivity "
          f"{diffusivity.max():.3g} m^2/s at theta {theta[bed][diffusivity.argmax()]:.3f}")


def over_packed_bed(case: Path) -> None:
    """packedBed with its bed at a solid fraction of 0.85 (beyond close pack, as a cell of a bed run gets when
    a compression overshoots)."""
    shutil.copytree(PACKED_BED, case)
    subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}" && blockMesh > log.blockMesh 2>&1 && '
                    "python3 generateParcels.py --solid-fraction 0.85 > log.generateParcels"], cwd=case, check=True)


def test_dense_branch_bounds_stiffness_beyond_close_pack(tmp_path: Path) -> None:
    """Beyond the branch switch the default stress continues linearly: tauPacking follows that line, its
    stiffness and hence the stable window are those of the switch in every cell; the control ``denseBranch
    floor`` (MPPIC's Harris-Crighton) gives the floor branch, whose stiffness at theta ~ 0.9 exceeds the
    switch's and shrinks the stable window."""
    case = tmp_path / "packedBed"
    over_packed_bed(case)
    ts, slope = dense_branch_start(**HC)
    windows, stiffness = {}, {}
    for branch in ("linear", "floor"):
        run = run_static(case, packing_entry("HarrisCrighton", denseBranch=branch))
        assert run.returncode == 0, run.stdout[-2000:]
        assert f"denseBranch {branch}" in run.stdout
        theta = read_internal_field(case / "0.01" / "thetaParcels")
        tau = read_internal_field(case / "0.01" / "tauPacking")
        assert theta.max() > 0.8, theta.max()   # cells well beyond close pack (0.6)
        ref = tau_p(theta, **HC) if branch == "linear" else tau_hc(theta, **HC)
        np.testing.assert_allclose(tau, ref, rtol=2e-8, atol=1e-12)
        row = packing_rows(case)[-1]
        stiffness[branch], windows[branch] = row[3], row[7]
        print(f"\n{branch}: theta max {theta.max():.3f}, tau max {tau.max():.4g} Pa, max dtau/dtheta "
              f"{row[3]:.4g} Pa, stable window {row[7]:.4g} s")
    # the window is dx/c with c = sqrt(S/rho_p) of the largest stiffness S met: with the linear branch the
    # switch's S; with the floor one larger (that of the densest cell)
    theta_max = read_internal_field(case / "0.01" / "thetaParcels").max()
    d = HC["eps"] * (1 - theta_max)
    floor_slope = HC["pSolid"] * (2 * theta_max * d + theta_max**2 * HC["eps"]) / d**2
    assert floor_slope > 1.5 * slope
    assert stiffness["linear"] == pytest.approx(slope, rel=1e-9)
    # theta is written with 10 digits; d ln(S)/d ln(theta) ~ 2/(1 - theta) ~ 13 on the floor branch
    assert stiffness["floor"] == pytest.approx(floor_slope, rel=1e-7)
    assert windows["floor"] == pytest.approx(windows["linear"] * math.sqrt(slope / floor_slope), rel=1e-6)


def test_unknown_dense_branch_lists_valid_ones(tmp_path: Path) -> None:
    case = tmp_path / "packedBed"
    out = run_static(case, packing_entry("HarrisCrighton", denseBranch="cubic"))
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "cubic" in text and "linear" in text and "floor" in text


def test_packing_gradient_kernel_leaves_out_the_in_cell_variation(tmp_path: Path) -> None:
    """packingGradient kernel (the bubbling bed's choice) is echoed and changes the packing forces of the same
    static bed; the stress field itself does not depend on it; an unknown value names keyword and choices."""
    case = tmp_path / "packedBed"
    forces, taus = {}, {}
    for scheme in ("compact", "kernel"):
        run = run_static(case, packing_entry("HarrisCrighton") + f"packingGradient {scheme};\n")
        assert run.returncode == 0, run.stdout[-2000:]
        assert f"packingGradient   {scheme}" in run.stdout
        forces[scheme] = packing_rows(case)[-1, 4:7]
        taus[scheme] = read_internal_field(case / "0.01" / "tauPacking")
        assert np.all(np.isfinite(forces[scheme]))
    np.testing.assert_array_equal(taus["compact"], taus["kernel"])
    assert np.max(np.abs(forces["compact"] - forces["kernel"])) > 1e-3 * np.max(np.abs(forces["compact"]))
    bad = run_static(case, packing_entry("HarrisCrighton") + "packingGradient cubic;\n")
    assert bad.returncode != 0
    assert "Invalid value for keyword 'packingGradient': cubic (expected compact or kernel)" in bad.stdout + bad.stderr


def test_packing_without_parcels_runs(tmp_path: Path) -> None:
    """A step without parcels (a case that inserts them later) with a packing model: no stable-window bound
    to report, and no floating-point trap (the bound once divided GREAT by VSMALL)."""
    case = tmp_path / "packedBed"
    shutil.copytree(PACKED_BED, case)
    subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}" && blockMesh > log.blockMesh 2>&1'], cwd=case, check=True)
    (case / "constant" / "parcels").write_text("")
    run = run_static(case, packing_entry("HarrisCrighton"))
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "sigFpe" not in run.stdout + run.stderr
    assert read_internal_field(case / "0.01" / "thetaParcels").max() == 0.0


@pytest.mark.parametrize("key,value,expected", [
    ("alphaPacked", "1.5", "(0, 1)"),
    ("pSolid", "-1", "(0, "),
    ("beta", "0.5", "[1, 10]"),
    ("eps", "0", "(0, 1)"),
])
def test_bad_coefficient_is_a_fatal_error(tmp_path: Path, key: str, value: str, expected: str) -> None:
    case = tmp_path / "packedBed"
    bad = packing_entry("HarrisCrighton").replace(f"{key} {HC[key]!r};", f"{key} {value};")
    out = run_static(case, bad)
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert f"Invalid value for keyword '{key}': {value} (expected {expected}" in text
    assert "HarrisCrightonCoeffs" in text


def test_unknown_packing_model_lists_valid_ones(tmp_path: Path) -> None:
    out = run_static(tmp_path / "packedBed", "packingModel Snider;\n")
    assert out.returncode != 0
    assert "Unknown packingModel 'Snider'" in out.stdout + out.stderr
    assert "HarrisCrighton" in out.stdout + out.stderr and "none" in out.stdout + out.stderr


# ---------------------------------------------------------------- coupled

DEM_INPUT = """\
# Parcels without contacts settling in a closed column (tests/test_openfoam_packing.py)
atom_style     granular
atom_modify    map array sort 1000 ${width}
boundary       p p f
newton         off
communicate    single vel yes
units          si
region         box block 0 ${width} 0 ${width} 0 ${height} units box
create_box     1 box
neighbor       ${d} bin
neigh_modify   delay 0
pair_style     none
include        parcels.in
set            group all diameter ${d} density ${rho}
fix pc all property/atom parcelCount scalar yes no no ${np}

fix grav all gravity 9.81 vector 0 0 -1
fix cfd all cfd/coupling every ${interval} endpoint ${endpoint} timeout ${timeout}
fix integr all nve/sphere
# floor: a soft elastic plane (parcels have no contacts); it carries what the gas
# and the packing force do not
region         floorplane plane 0 0 0 0 0 1 units box
fix floor all wall/region floorplane harmonic 1e-1 1.0 7.5e-5
timestep ${dt}

compute vz all reduce ave vz
thermo_style custom step time c_vz f_cfd[1] f_cfd[2] f_cfd[3] f_cfd[4] f_cfd[5] f_cfd[6] f_cfd[7] f_floor[3]
thermo_modify format float %.10g lost error
thermo ${interval}
dump d all custom DUMP_EVERY snap.txt id z vz f_cfd[8] f_cfd[9]
dump_modify d sort id format "%d %.17g %.17g %.17g %.17g"
run ${steps}
"""


def write_column(run_dir: Path, model: str) -> None:
    """The settling case's CFD template as a closed column, this test's DEM input and pour."""
    settling._write_variant(SETTLING, run_dir, COLUMN, seed=15485863)
    props = run_dir / "cfd" / "constant" / "couplingProperties"
    props.write_text(props.read_text() + packing_entry(model))
    (run_dir / "dem" / "in.dem").write_text(DEM_INPUT.replace("DUMP_EVERY", str(DUMP_EVERY)))
    rng = np.random.default_rng(15485863)
    w = COLUMN["width"]
    pos = np.column_stack([rng.random(COLUMN["n"]) * w, rng.random(COLUMN["n"]) * w,
                           (0.01 + 0.98 * rng.random(COLUMN["n"])) * POUR_TOP])
    (run_dir / "dem" / "parcels.in").write_text(
        "".join(f"create_atoms 1 single {x!r} {y!r} {z!r} units box\n" for x, y, z in pos.tolist()))


def cell_theta(snap: dict[str, np.ndarray]) -> np.ndarray:
    """Solid fraction of every CFD cell holding parcels (centre kernel: exact)."""
    vp = math.pi / 6 * COLUMN["d"] ** 3 * COLUMN["np"]
    cells, idx, counts = np.unique(snap["f_cfd[8]"], return_index=True, return_counts=True)
    assert cells.min() >= 0, "parcel outside the CFD mesh"
    return counts * vp / snap["f_cfd[9]"][idx]


def run_column(tmp_path: Path, model: str) -> dict[str, np.ndarray | float]:
    """Run the column; max cell theta per snapshot, forces, packing.dat."""
    run_dir = tmp_path / model
    write_column(run_dir, model)
    run_coupled(run_dir, progress=None)
    snaps = read_dump(run_dir / "dem" / "snap.txt")
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    # f_floor[3]: force on the wall, per DEM atom (one physical particle); the
    # f_cfd sums are over physical particles (x N_p)
    steps = np.array([s for s, _ in snaps])
    max_theta = np.array([cell_theta(s).max() for _, s in snaps])
    solid = COLUMN["n"] * COLUMN["np"] * math.pi / 6 * COLUMN["d"] ** 3
    out: dict[str, np.ndarray | float] = {
        "time": steps * COLUMN["dem_dt"], "max_theta": max_theta,
        "weight": COLUMN["rho"] * G * solid, "buoyant_weight": (COLUMN["rho"] - RHO_F) * G * solid,
        "t": th["Time"], "drag_z": th["cfd[4]"], "explicit_z": th["cfd[7]"], "floor_z": -COLUMN["np"] * th["floor[3]"],
        "vz": th["vz"],
        "final_z": snaps[-1][1]["z"],
    }
    pk = run_dir / "cfd" / "postProcessing" / "bgkParcelCoupling" / "0" / "packing.dat"
    if pk.exists():
        out["packing"] = np.loadtxt(pk, ndmin=2)
    return out


def late_mean(r: dict[str, np.ndarray | float], key: str, fraction: float = 0.75) -> float:
    """Mean of a thermo column over the run's last quarter (bed at rest), per weight."""
    sel = r["t"] > fraction * COLUMN["end"]
    return float(np.mean(r[key][sel]) / r["weight"])


def test_packing_stops_bed_at_close_pack(tmp_path: Path) -> None:
    none = run_column(tmp_path, "none")
    hc = run_column(tmp_path, "HarrisCrighton")
    for name, r in (("none", none), ("HarrisCrighton", hc)):
        print(f"\n{name}: max cell theta at t = {r['time'][-1]:.2f} s: {r['max_theta'][-1]:.3f} "
              f"(largest over 20 ms snapshots {r['max_theta'].max():.3f}); last quarter, per weight: "
              f"F_explicit,z {late_mean(r, 'explicit_z'):.4f}, drag_z {late_mean(r, 'drag_z'):.4f}, "
              f"floor_z {late_mean(r, 'floor_z'):.4f}; mean |vz| "
              f"{np.mean(np.abs(r['vz'][r['t'] > 0.75 * COLUMN['end']])):.1e} m/s, "
              f"bed top {np.max(r['final_z']) * 1e3:.2f} mm")
        for key in ("max_theta", "drag_z", "explicit_z", "floor_z", "vz"):
            assert np.all(np.isfinite(r[key])), (name, key)
        # at rest the weight is carried: explicit (pressure + packing) + drag + floor
        total = late_mean(r, "explicit_z") + late_mean(r, "drag_z") + late_mean(r, "floor_z")
        assert total == pytest.approx(1.0, abs=0.03), name
    # without packing the parcels sink through each other, over-pack the bottom cell
    # and rest on the floor (F_explicit is only buoyancy, rho_f/rho_p of the weight)
    assert none["max_theta"][-1] > HC["alphaPacked"] + 0.2
    assert late_mean(none, "floor_z") > 0.95
    assert late_mean(none, "explicit_z") < 0.01
    # with HarrisCrighton the bed stops below close pack once settled (second half),
    # both in the DEM snapshots and at every exchange on the CFD side
    assert np.all(hc["max_theta"][hc["time"] > 0.5 * COLUMN["end"]] <= HC["alphaPacked"] + 0.01), hc["max_theta"]
    assert hc["max_theta"][-1] > 0.5  # and it did settle (poured at ~0.32)
    pk = hc["packing"]
    assert np.all(np.isfinite(pk))
    half = pk[:, 0] > 0.5 * COLUMN["end"]
    assert pk[half, 1].max() <= HC["alphaPacked"] + 0.01
    # at rest the packing force carries the buoyant weight, the floor only the parcels touching it
    quarter = pk[:, 0] > 0.75 * COLUMN["end"]
    packing_z = float(np.mean(pk[quarter, 6]) / hc["buoyant_weight"])
    print(f"HarrisCrighton: last quarter sum of packing forces / buoyant weight {packing_z:.4f}; "
          f"max theta at exchanges: whole run {pk[:, 1].max():.3f}, second half {pk[half, 1].max():.3f}; "
          f"max tau {pk[half, 2].max():.1f} Pa (tau(theta_cp) {tau_p(np.array(HC['alphaPacked']), **HC):.0f} Pa); "
          f"stable window (second half) >= {pk[half, 7].min():.2e} s vs window "
          f"{COLUMN['interval'] * COLUMN['dem_dt']:.1e} s; capped parcels per exchange: whole run "
          f"{pk[:, 8].mean():.2f}, second half {pk[half, 8].mean():.2f}")
    assert 0.85 < packing_z < 1.02
    assert late_mean(hc, "floor_z") < 0.12
