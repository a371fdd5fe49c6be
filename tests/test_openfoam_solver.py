"""Tests of the OpenFOAM side: bgkParcelFoam on a fixed packed bed.

They run the real solver (built by openfoam-solver/install.sh) on throwaway
copies of openfoam-solver/tests/packedBed and check

* the bed pressure drop per length against Ergun (within 5 %),
* that the momentum the particle source removes from the gas equals the
  sum of the per-parcel drag forces (from the solver's balance file and,
  independently, from the per-parcel output file),
* that bad dictionary input stops the solver with a FatalIOError naming
  the keyword and the value.

Only the Python standard library, numpy and pytest are used.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.openfoam

REPO = Path(__file__).resolve().parents[1]
SOLVER_DIR = REPO / "openfoam-solver"
CASE = SOLVER_DIR / "tests" / "packedBed"
ENV_SH = SOLVER_DIR / "env.sh"
CACHE = Path(os.environ.get("BGK_CFDEM_CACHE", Path.home() / ".cache" / "bgk-cfdem"))
SOLVER_BIN = CACHE / "openfoam-build" / "bin" / "bgkParcelFoam"

# Case parameters (must match the case files / generateParcels.py defaults)
U0 = 0.04            # superficial gas velocity [m/s] (0/U inlet)
NU = 1.5e-5          # [m^2/s]
RHO = 1.2            # [kg/m^3]
G = 9.81             # |g| [m/s^2]
Z_LOW, Z_HIGH = 0.015, 0.035   # measuring planes inside the bed [m]


def _require_solver() -> None:
    if not SOLVER_BIN.exists() or not Path("/usr/share/openfoam/etc/bashrc").exists():
        pytest.fail(
            f"{SOLVER_BIN} or Debian's OpenFOAM missing: run openfoam-solver/install.sh"
        )


def _run_in_env(cmd: str, cwd: Path, log: str, timeout: float = 300) -> subprocess.CompletedProcess:
    script = f'source "{ENV_SH}"\n{cmd} > {log} 2>&1\n'
    return subprocess.run(["bash", "-c", script], cwd=cwd, timeout=timeout)


def _set_keyword(path: Path, key: str, value: str) -> None:
    text = path.read_text()
    new, n = re.subn(rf"^(\s*{re.escape(key)}\s+)[^;]*;", rf"\g<1>{value};", text,
                     count=1, flags=re.M)
    assert n == 1, f"keyword {key} not found in {path}"
    path.write_text(new)


def _prepare_case(tmp_path: Path, **coupling: str) -> Path:
    case = tmp_path / "packedBed"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns(
        "log.*", "postProcessing", "polyMesh", "parcels", "[1-9]*", "0.[0-9]*"))
    for key, value in coupling.items():
        _set_keyword(case / "constant" / "couplingProperties", key, value)
    r = _run_in_env("blockMesh", case, "log.blockMesh")
    assert r.returncode == 0, (case / "log.blockMesh").read_text()[-2000:]
    r = subprocess.run([sys.executable, "generateParcels.py"], cwd=case,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return case


def _read_internal_field(path: Path, ncomp: int) -> np.ndarray:
    text = path.read_text()
    m = re.search(r"internalField\s+nonuniform\s+List<\w+>\s*(\d+)\s*\(", text)
    assert m, f"no nonuniform internalField in {path}"
    n = int(m.group(1))
    body = text[m.end():]
    nums = np.array(re.findall(r"[-+0-9.eE]+", body[: body.index("\n)")]), float)
    assert nums.size == n * ncomp, (path, nums.size, n)
    return nums.reshape(n, ncomp) if ncomp > 1 else nums


def _latest_time(case: Path) -> Path:
    times = [d for d in case.iterdir() if d.is_dir() and re.fullmatch(r"[0-9.eE+-]+", d.name)
             and float(d.name) > 0]
    assert times, f"no time directories in {case}"
    return max(times, key=lambda d: float(d.name))


def _parcels(case: Path) -> np.ndarray:
    return np.loadtxt(case / "constant" / "parcels", comments="#")


def _ergun(eps: float, d: float) -> float:
    mu = NU * RHO
    return (150.0 * mu * (1 - eps) ** 2 * U0 / (eps**3 * d**2)
            + 1.75 * (1 - eps) * RHO * U0**2 / (eps**3 * d))


def _pressure_drop(case: Path) -> tuple[float, float, float]:
    """Return (measured dp/L without hydrostatics [Pa/m], Ergun [Pa/m], eps)."""
    t = _latest_time(case)
    p = _read_internal_field(t / "p", 1) * RHO          # kinematic -> Pa
    cz = _read_internal_field(t / "C", 3)[:, 2]
    lo = np.isclose(cz, Z_LOW, atol=1e-6)
    hi = np.isclose(cz, Z_HIGH, atol=1e-6)
    assert lo.any() and hi.any(), "measuring planes are not cell-centre layers"
    L = Z_HIGH - Z_LOW
    dpdl = (p[lo].mean() - p[hi].mean()) / L - RHO * G

    parc = _parcels(case)
    z, r, npart = parc[:, 3], parc[:, 7], parc[:, 8]
    inside = (z >= Z_LOW) & (z < Z_HIGH)
    vsolid = np.sum(npart[inside] * 4.0 / 3.0 * math.pi * r[inside] ** 3)
    x0, y0, _, x1, y1, _ = _bed_box(case)
    eps = 1.0 - vsolid / ((x1 - x0) * (y1 - y0) * L)
    d = 2.0 * float(np.mean(r))
    return dpdl, _ergun(eps, d), eps


def _bed_box(case: Path) -> list[float]:
    with open(case / "constant" / "parcels") as f:
        for line in f:
            if line.startswith("# box"):
                return [float(v) for v in line.split()[2:8]]
    raise AssertionError("no '# box' header in constant/parcels")


def _check_balance(case: Path) -> None:
    # 1. the solver's balance file: force on gas from the fvMatrix source
    #    vs sum of per-parcel drag, every time step
    bal = np.loadtxt(case / "postProcessing" / "bgkParcelCoupling" / "0" / "coupling.dat",
                     comments="#", ndmin=2)
    fgas, fdrag = bal[:, 5:8], bal[:, 8:11]
    scale = np.linalg.norm(fdrag, axis=1)
    assert np.all(scale > 0), "no drag at all"
    assert np.all(bal[:, 2] == 0), "parcels outside the mesh"
    err = np.linalg.norm(fgas + fdrag, axis=1) / scale
    assert err.max() < 1e-8, f"gas source != -sum(parcel drag): rel. error {err.max():.3e}"

    # 2. independent: sum the per-parcel output file ourselves
    t = _latest_time(case)
    pc = np.loadtxt(t / "parcelCoupling", comments="#", ndmin=2)
    ksl, ugas, fd = pc[:, 4], pc[:, 5:8], pc[:, 8:11]
    parc = _parcels(case)
    # staticParcelFile writes the parcels in file order
    assert np.array_equal(pc[:, 0], parc[:, 0]), "parcel ids differ"
    up = parc[:, 4:7]
    np.testing.assert_allclose(fd, ksl[:, None] * (ugas - up), rtol=1e-9, atol=1e-20)
    last_time = float(t.name)
    row = bal[np.isclose(bal[:, 0], last_time)][0]
    np.testing.assert_allclose(fd.sum(axis=0), row[8:11], rtol=1e-7,
                               atol=1e-9 * np.linalg.norm(row[8:11]))
    # Model A: drag + pressure-gradient force on the parcels carries the bed's
    # pressure drop; the drag alone is the gas-fraction share of it.
    assert np.all(ksl > 0)


def _steady(case: Path) -> None:
    bal = np.loadtxt(case / "postProcessing" / "bgkParcelCoupling" / "0" / "coupling.dat",
                     comments="#", ndmin=2)
    fz = bal[:, 10]
    assert abs(fz[-1] - fz[-2]) < 1e-4 * abs(fz[-1]), "not steady at the end of the run"


@pytest.mark.parametrize("vf", ["divided", "centre", "boxOverlap"])
def test_packed_bed_ergun_and_momentum_balance(tmp_path: Path, vf: str) -> None:
    _require_solver()
    case = _prepare_case(tmp_path, voidFractionModel=vf, dragModel="Gidaspow")
    r = _run_in_env("bgkParcelFoam", case, "log.bgkParcelFoam")
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode == 0, log[-3000:]
    assert f"voidFractionModel {vf}" in log
    assert "alphaMin          0.3" in log and "maxKsl" in log   # echoed at start

    dpdl, ergun, eps = _pressure_drop(case)
    rel = (dpdl - ergun) / ergun
    print(f"\n[{vf}] eps={eps:.4f} dp/L={dpdl:.1f} Pa/m Ergun={ergun:.1f} Pa/m "
          f"error={100 * rel:+.2f} %")
    assert 0.35 < eps < 0.55
    assert abs(rel) < 0.05, f"pressure drop {dpdl:.1f} vs Ergun {ergun:.1f} ({100*rel:+.2f} %)"
    _steady(case)
    _check_balance(case)


def _one_parcel_per_column(case: Path, z_mm: np.ndarray) -> None:
    """constant/parcels: one static parcel at the centre of each of the 4 x 4 cell columns (2 mm cells),
    at the heights z_mm [mm], of 300 um particles, 50 per parcel."""
    rows = ["# box 0 0 0 0.008 0.008 0.05"]
    for k, z in enumerate(map(float, z_mm)):
        i, j = k % 4, k // 4
        rows.append(f"{k + 1} {(2 * i + 1) * 1e-3!r} {(2 * j + 1) * 1e-3!r} {z * 1e-3!r} 0 0 0 1.5e-4 50 2500")
    (case / "constant" / "parcels").write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize("vf", ["boxOverlap", "divided"])
def test_box_overlap_moves_a_parcel_between_cells_continuously(tmp_path: Path, vf: str) -> None:
    """A parcel crossing the face z = 20 mm (kernel half side 1 mm, the cells' half size): with boxOverlap the
    solid volume in the cell above grows linearly with its height, exactly (to the written digits), and every kernel
    keeps the parcel's volume; the divided kernel's sub-points move it in steps (the control)."""
    _require_solver()
    case = _prepare_case(tmp_path, voidFractionModel=vf)
    props = case / "constant" / "couplingProperties"
    props.write_text(re.sub(r"smoothingLength\s+0\.002;", "smoothingLength 0.001;", props.read_text()))
    z = 19.2 + 0.1 * np.arange(16)          # the cube [z - 1, z + 1] mm stays within the cells 18-20, 20-22, 22-24
    _one_parcel_per_column(case, z)
    r = _run_in_env("bgkParcelFoam", case, "log.bgkParcelFoam")
    assert r.returncode == 0, (case / "log.bgkParcelFoam").read_text()[-3000:]
    theta = _read_internal_field(_latest_time(case) / "thetaParcels", 1)
    c = _read_internal_field(_latest_time(case) / "C", 3)
    volume = 8e-9                             # 2 mm cells
    vp = 50 * 4 / 3 * math.pi * 1.5e-4**3
    upper = []
    for k in range(16):
        x, y = (2 * (k % 4) + 1) * 1e-3, (2 * (k // 4) + 1) * 1e-3
        col = np.isclose(c[:, 0], x) & np.isclose(c[:, 1], y)
        assert np.sum(theta[col]) * volume == pytest.approx(vp, rel=1e-9)    # the parcel's volume, all in its column
        upper.append(float(np.sum(theta[col & (c[:, 2] > 0.020)]) * volume / vp))
    # boxOverlap: the share above z = 20 mm is (z + 1 - 20) / 2 for z in [19, 21] mm
    expected = (z + 1 - 20) / 2
    if vf == "boxOverlap":
        np.testing.assert_allclose(upper, expected, rtol=0, atol=1e-9)    # the field is written with 10 digits
    else:
        assert np.max(np.abs(np.array(upper) - expected)) > 0.02      # sub-point steps
        assert len(set(np.round(upper, 12))) < len(upper)             # several heights, one share


def test_box_overlap_refuses_a_mesh_of_other_cells(tmp_path: Path) -> None:
    """A mesh whose cells are not axis-aligned boxes (one vertex of the block moved) stops the solver at the
    first kernel, naming the model, the cell and what to use instead."""
    _require_solver()
    case = _prepare_case(tmp_path, voidFractionModel="boxOverlap")
    mesh = case / "system" / "blockMeshDict"
    mesh.write_text(mesh.read_text().replace("(8 8 50)", "(9 8 50)"))
    r = _run_in_env("blockMesh", case, "log.blockMesh")
    assert r.returncode == 0, (case / "log.blockMesh").read_text()[-2000:]
    r = _run_in_env("bgkParcelFoam", case, "log.bgkParcelFoam")
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode != 0
    assert "voidFractionModel boxOverlap" in log and "axis-aligned box cells: use divided on this mesh" in log


def _beta_hat(law: str, eps: float, ur: float, d: float) -> float:
    """beta/(1-eps) of the drag laws, written independently of the C++ code."""
    mu = NU * RHO
    re_p = eps * RHO * ur * d / mu
    if law == "WenYu":
        cd = 24.0 / re_p * (1 + 0.15 * re_p**0.687) if re_p < 1000 else 0.44
        return 0.75 * cd * RHO * ur / d * eps**-1.65
    if law == "DiFelice":
        cd = (0.63 + 4.8 / math.sqrt(re_p)) ** 2
        chi = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re_p)) ** 2) / 2)
        return 0.75 * cd * RHO * ur / d * eps ** (2 - chi)
    raise ValueError(law)


@pytest.mark.parametrize("law", ["WenYu", "DiFelice"])
def test_packed_bed_other_drag_laws(tmp_path: Path, law: str) -> None:
    """Model A in a uniform fixed bed: -dp/dz = beta(eps, u) u / eps, u = U0/eps.

    Wen-Yu and Di Felice are not Ergun in a dense bed (about -10 % and -14 %
    here), so this checks each law against its own closed form instead.
    """
    _require_solver()
    case = _prepare_case(tmp_path, voidFractionModel="centre", dragModel=law)
    r = _run_in_env("bgkParcelFoam", case, "log.bgkParcelFoam")
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode == 0, log[-3000:]
    assert f"dragModel         {law}" in log
    dpdl, ergun, eps = _pressure_drop(case)
    d = 2.0 * float(np.mean(_parcels(case)[:, 7]))
    u = U0 / eps
    expected = _beta_hat(law, eps, u, d) * (1 - eps) * u / eps
    rel = (dpdl - expected) / expected
    print(f"\n[{law}] dp/L={dpdl:.1f} Pa/m closed form={expected:.1f} Pa/m "
          f"error={100 * rel:+.2f} % (Ergun {ergun:.1f})")
    assert abs(rel) < 0.03
    assert abs(dpdl - ergun) / ergun > 0.05     # really a different law
    _check_balance(case)


@pytest.mark.parametrize(
    "key, value, expect",
    [
        ("alphaMin", "1.5", r"alphaMin'?: 1\.5"),
        ("maxKsl", "-3", r"maxKsl'?: -3"),
        ("dragModel", "Stokes", r"Unknown dragModel 'Stokes'"),
        ("voidFractionModel", "bigCentre", r"Unknown voidFractionModel 'bigCentre'"),
    ],
)
def test_bad_coupling_input_is_fatal(tmp_path: Path, key: str, value: str, expect: str) -> None:
    _require_solver()
    case = tmp_path / "packedBed"
    shutil.copytree(CASE, case)
    _set_keyword(case / "constant" / "couplingProperties", key, value)
    # a tiny parcel file is enough: the error comes while reading the dictionary
    (case / "constant" / "parcels").write_text("0 0.004 0.004 0.02 0 0 0 1.5e-4 1 2500\n")
    r = _run_in_env("blockMesh", case, "log.blockMesh")
    assert r.returncode == 0
    r = _run_in_env("bgkParcelFoam", case, "log.bgkParcelFoam", timeout=60)
    log = (case / "log.bgkParcelFoam").read_text()
    assert r.returncode != 0, "solver accepted bad input"
    assert "FOAM FATAL IO ERROR" in log, log[-2000:]
    assert re.search(expect, log), log[-2000:]
