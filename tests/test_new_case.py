"""`bgkcfd new-case` and `bgkcfd run-case` on any folder: standalone copies of the built-in cases, changed where a
user changes them (coupled.toml's [dem.variables], the DEM-only input's variable lines) and run through the generic
path, with ./Allrun and ./Allclean.

The runs are real and short: the relaxation box (LIGGGHTS only, 600 steps) and the settling case's Stokes parcel
(LIGGGHTS + bgkParcelFoam, 250-500 DEM steps). A copy of every built-in case is compared with the run folder its
driver writes: OpenFOAM (foamDictionary -expand) reads the copy's dictionaries, whose values come from the TOML,
as the driver's, whose values are literal, and LIGGGHTS gets the same variables.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest

from bgkcfd._config import RUNNER_VARIABLES, check_config
from bgkcfd._coupled import OPENFOAM_ENV, load_case
from bgkcfd._liggghts import read_thermo
from bgkcfd.cases import channel_injection, fluidized_bed, gas_fluidized_bed, relaxation_box, settling
from bgkcfd.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
CFD_FILES = ("system/blockMeshDict", "system/controlDict", "0/U", "constant/couplingProperties")


def _digests(folder: Path) -> dict[str, str]:
    """Content hash of every file below ``folder``, by relative path."""
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file()}


def _new(folder: Path, *args: str) -> Path:
    assert main(["new-case", str(folder), *args]) == 0
    return folder


def _set(path: Path, name: str, value: str) -> None:
    """Change one parameter line ``name = ...`` (TOML) or ``variable name index ...`` (LIGGGHTS) as a user would."""
    text = path.read_text()
    pattern = rf"^(variable\s+{name}\s+index\s+)\S+" if path.name.startswith("in.") else rf"^({name}\s*=\s*)\S+"
    text, n = re.subn(pattern, rf"\g<1>{value}", text, count=1, flags=re.M)
    assert n == 1, f"{path}: no parameter {name}"
    path.write_text(text)


def _with_bgkcfd_on_path() -> dict[str, str]:
    """The environment of a shell in which the project's Python environment is active (bgkcfd on PATH)."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def test_relaxation_box_copy_runs_as_a_dem_only_folder_also_renamed(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """A DEM-only copy: its parameters are the input's variable lines; one changed there sets the run."""
    box = _new(tmp_path / "box", "--from", "relaxation-box", "--variant", "fixed", "--quick")
    assert sorted(p.name for p in box.iterdir()) == ["Allclean", "Allrun", "README.md", "in.relaxation-box"]
    text = (box / "in.relaxation-box").read_text()
    assert re.search(r'^variable tau\s+index "fixed 0.02 0.06"$', text, flags=re.M)
    assert re.search(r"^variable steps\s+index 2000$", text, flags=re.M)
    inputs = _digests(box)
    _set(box / "in.relaxation-box", "steps", "600")
    capsys.readouterr()
    assert main(["run-case", str(box), "--quiet"]) == 0
    assert f"box done; log: {box / 'log.liggghts'}" in capsys.readouterr().out
    th = read_thermo(box / "log.liggghts")[-1]
    assert th["Step"][-1] - th["Step"][0] == 600
    assert "tau fixed 0.02 0.06" in (box / "log.liggghts").read_text()
    assert main(["run-case", str(box), "--quick"]) == 2  # a driver's option, refused by name
    assert "--quick: a folder that is not a built-in case takes only" in capsys.readouterr().err
    # renamed, it runs the same
    renamed = tmp_path / "my-relaxation"
    shutil.move(box, renamed)
    (renamed / "log.liggghts").unlink()
    assert main(["run-case", str(renamed)]) == 0
    out, err = capsys.readouterr()
    assert "my-relaxation done" in out and "[my-relaxation] done in" in err
    assert re.search(r"^\[my-relaxation\] step \d+  wall +[\d.]+ s$", err, re.M), err  # no ETA: no known end
    assert read_thermo(renamed / "log.liggghts")[-1]["Step"][-1] == 600
    assert subprocess.run([str(renamed / "Allclean")], timeout=60).returncode == 0
    assert sorted(_digests(renamed)) == sorted(inputs)
    assert not list(renamed.glob("*.vtk"))


def test_settling_copy_runs_the_changes_made_in_its_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The end time and the mesh, changed in coupled.toml only: both codes end at the new time, on the new mesh."""
    case = _new(tmp_path / "stokes-parcel", "--from", "settling")
    toml = case / "coupled.toml"
    params = tomllib.loads(toml.read_text())["dem"]["variables"]
    assert (params["end_time"], params["nz"], params["d"]) == (0.01, 4, 5e-6)
    _set(toml, "end_time", "0.005")
    _set(toml, "nz", "8")
    capsys.readouterr()
    assert main(["run-case", str(case), "--quiet"]) == 0
    assert "stokes-parcel done; logs:" in capsys.readouterr().out
    cfd = case / "cfd"
    assert sorted(d.name for d in cfd.iterdir() if re.fullmatch(r"[0-9.]+", d.name)) == ["0", "0.005"]
    owner = (cfd / "constant" / "polyMesh" / "owner").read_text()
    assert "nCells:32 " in owner  # 2 x 2 x 8
    th = read_thermo(case / "dem" / "log.liggghts")[-1]
    assert th["Step"][-1] == round(0.005 / 2e-5)
    assert "endTime $end_time;" in (cfd / "system" / "controlDict").read_text()  # the file itself unchanged
    # the mesh comes again from the TOML when its values change
    _set(toml, "nz", "4")
    assert main(["run-case", str(case), "--quiet"]) == 0
    assert "caseVariables: the scene's parameters changed: cfd/constant/polyMesh removed, made again by blockMesh" \
        in capsys.readouterr().err
    assert "nCells:16 " in (cfd / "constant" / "polyMesh" / "owner").read_text()


def test_allrun_runs_a_copy_and_allclean_leaves_its_inputs(tmp_path: Path) -> None:
    case = _new(tmp_path / "settle", "--from", "settling", "--variant", "stokes")
    for script in ("Allrun", "Allclean"):
        assert os.access(case / script, os.X_OK), script
    inputs = _digests(case)
    run = subprocess.run([str(case / "Allrun"), "--quiet"], capture_output=True, text=True, timeout=600,
                         env=_with_bgkcfd_on_path())
    assert run.returncode == 0, run.stderr
    assert "settle done; logs:" in run.stdout
    assert (case / "cfd" / "0.01" / "U").exists() and (case / "dem" / "final.txt").exists()
    assert (case / "cfd" / "constant" / "polyMesh").is_dir()
    assert subprocess.run([str(case / "Allclean")], timeout=60).returncode == 0
    assert _digests(case) == inputs
    # Allrun from another directory, of a renamed copy
    renamed = tmp_path / "elsewhere" / "stokes-copy"
    renamed.parent.mkdir()
    shutil.move(case, renamed)
    run = subprocess.run(["./stokes-copy/Allrun", "--quiet"], cwd=renamed.parent, capture_output=True, text=True,
                         timeout=600, env=_with_bgkcfd_on_path())
    assert run.returncode == 0, run.stderr
    assert (renamed / "cfd" / "0.01" / "U").exists()


# ---------------------------------------------------------------------------------------------------------------
# every built-in case: the copy is its driver's run folder

def _driver_run(source: str, args: list[str]) -> Callable[[Path], None]:
    """The driver's own writer of the run folder that ``bgkcfd new-case --from source *args`` copies."""
    templates = CASES / source
    if source == "settling":
        return lambda d: settling._write_variant(templates, d, settling.VARIANTS["stokes"], seed=15485863)
    if source == "gas-fluidized-bed":
        v = gas_fluidized_bed._variants(True)["sweep"]
        return lambda d: gas_fluidized_bed._write_variant(templates, d, v, seed=15485863)
    if source == "channel-injection":
        grid, case = channel_injection.GRIDS[args[1]], channel_injection.CASES[int(args[3])]
        return lambda d: channel_injection.write_run(templates, d, case, grid)
    v = fluidized_bed.VARIANTS[args[1]]
    return lambda d: fluidized_bed._write_variant(templates, d, v, fluidized_bed.U_L3, seed=15485863)


def _expanded(cfd: Path, files: tuple[str, ...], skip: set[str]) -> dict[str, list[str]]:
    """OpenFOAM's reading of dictionaries (foamDictionary -expand: includes and $macros resolved), without the
    top-level entries named in ``skip`` and blank lines."""
    (cfd / "constant" / "couplingRun").write_text("endpoint \"ipc:///nowhere\";\n")  # the runner writes it
    script = "".join(f'echo "=== {f}"; foamDictionary -expand {f} || exit 1\n' for f in files)
    out = subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}"\n{script}'], cwd=cfd, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr
    parts = re.split(r"^=== (\S+)\n", out.stdout, flags=re.M)[1:]
    return {name: [ln for ln in body.splitlines() if ln.strip() and (ln[0].isspace() or ln.split()[0] not in skip)]
            for name, body in zip(parts[::2], parts[1::2])}


@pytest.mark.parametrize("source, args", [
    ("settling", []),
    ("gas-fluidized-bed", ["--variant", "sweep", "--quick"]),
    ("channel-injection", ["--grid", "paper", "--cases", "3"]),
    ("fluidized-bed", ["--variant", "quick"]),
])
def test_coupled_copy_is_its_drivers_run_folder_with_the_values_from_its_toml(
        tmp_path: Path, source: str, args: list[str]) -> None:
    copy = _new(tmp_path / f"my-{source}", "--from", source, *args)
    reference = tmp_path / "driver"
    _driver_run(source, args)(reference)
    cfg = tomllib.loads((copy / "coupled.toml").read_text())
    params = cfg["dem"]["variables"]
    assert cfg["case"]["from"] == source and cfg["case"]["cfd_variables"] == "cfd/constant/caseVariables"
    # the CFD side: OpenFOAM reads the same dictionaries, and the copy's literal values are gone
    assert _expanded(copy / "cfd", CFD_FILES, set(params)) == _expanded(reference / "cfd", CFD_FILES, set())
    edited = [rel for rel in CFD_FILES if (copy / "cfd" / rel).read_text() != (reference / "cfd" / rel).read_text()]
    assert {"system/blockMeshDict", "system/controlDict"} <= set(edited)
    for rel in edited:
        text = (copy / "cfd" / rel).read_text()
        assert '#include "../constant/caseVariables"' in text or '#include "caseVariables"' in text, rel
        assert "$" in text, rel
    # the DEM side: the same -var values, and every ${NAME} of the input defined
    ours = check_config(cfg, "copy")["dem.variables"]
    theirs = check_config(tomllib.loads((reference / "coupled.toml").read_text()), "driver")["dem.variables"]
    changed = {k for k in theirs if ours[k] != theirs[k]}
    # fluidized-bed: the jet's N_p is the default N_p of new parcels (the bed's are set to np at the start)
    assert changed == ({"npj"} if source == "fluidized-bed" else set())
    dem_input = (copy / "dem" / "in.dem").read_text()
    assert dem_input == (reference / "dem" / "in.dem").read_text()
    defined = set(RUNNER_VARIABLES) | set(params) | set(re.findall(r"^\s*variable\s+(\w+)", dem_input, flags=re.M))
    assert set(re.findall(r"\$\{(\w+)\}", dem_input)) <= defined
    for f in (reference / "dem").iterdir():
        assert (copy / "dem" / f.name).read_bytes() == f.read_bytes(), f.name
    # every parameter with what it is, under a group comment; the runner takes the copy as it is
    table = (copy / "coupled.toml").read_text().split("\n[dem.variables]\n")[1].split("\n[")[0]
    lines = [ln for ln in table.splitlines() if ln and not ln.startswith("#")]
    assert len(lines) == len(params) and all(re.fullmatch(r"\w+ = .+  # \S.*", ln) for ln in lines), lines
    assert table.count("\n# ") >= 4
    case = load_case(copy)
    assert case.dem_dt == load_case(reference).dem_dt and case.end_time == load_case(reference).end_time


def test_relaxation_box_copy_is_the_input_with_the_drivers_variables(tmp_path: Path) -> None:
    copy = _new(tmp_path / "box", "--from", "relaxation-box")
    text = (copy / "in.relaxation-box").read_text()
    template = (CASES / "relaxation-box" / "in.relaxation-box").read_text()
    values = dict(re.findall(r"^variable\s+(\w+)\s+index\s+(.+)$", text, flags=re.M))
    assert values == {"tau": relaxation_box.VARIANTS["model"], "every": "1", "steps": "20000", "cells_every": "5000",
                      "out": "model"}
    # the rest of the input is the template's; each group of variables has its comment
    strip: Callable[[str], list[str]] = lambda s: [ln for ln in s.splitlines()
                                                   if not ln.startswith(("variable", "#")) and ln.strip()]
    assert strip(text) == strip(template)
    for name in values:
        assert re.search(rf"^# .*{name}: ", text, flags=re.M), name


# ---------------------------------------------------------------------------------------------------------------
# what is refused, and the messages

def test_run_case_names_what_a_folder_lacks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "mybox"
    assert main(["run-case", str(missing)]) == 2
    assert f"{missing} does not exist" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run-case", str(empty)]) == 2
    assert f"{empty}: not a case folder: no coupled.toml and no in.* LIGGGHTS input" in capsys.readouterr().err
    two = tmp_path / "two"
    two.mkdir()
    for name in ("in.a", "in.b"):
        (two / name).write_text("run 0\n")
    assert main(["run-case", str(two)]) == 2
    assert "several LIGGGHTS inputs (in.a, in.b): expected one in.* file" in capsys.readouterr().err
    assert not (two / "log.liggghts").exists()
    templates = tmp_path / "my-settling"
    shutil.copytree(CASES / "settling", templates, ignore=shutil.ignore_patterns("output", "results"))
    assert main(["run-case", str(templates)]) == 2
    assert "a copy of the templates of the built-in case settling" in capsys.readouterr().err


def test_new_case_refuses_a_folder_or_option_that_does_not_fit(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine\n")
    assert main(["new-case", str(taken), "--from", "settling"]) == 2
    assert f"{taken}: exists and is not empty: expected a new or empty folder" in capsys.readouterr().err
    assert sorted(p.name for p in taken.iterdir()) == ["notes.txt"]
    for args, message in (
            (["--from", "settling", "--cases", "2"], "--cases 2: only channel-injection has Table 1 cases"),
            (["--from", "settling", "--variant", "huge"], "--variant huge: expected one of stokes, finite-re, cloud"),
            (["--from", "channel-injection", "--cases", "7"], "--cases 7: expected one of the grid's Table 1 cases"),
            (["--from", "fluidized-bed", "--quick", "--variant", "full"], "--quick and --variant full")):
        assert main(["new-case", str(tmp_path / "new" / "copy"), *args]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    builtin = tmp_path / "runs" / "settling"
    assert main(["new-case", str(builtin), "--from", "settling"]) == 2
    assert "'settling' is the name of a built-in case" in capsys.readouterr().err
    # an empty folder is taken; renamed to a built-in case's name, the copy is refused by run-case
    empty = tmp_path / "empty"
    empty.mkdir()
    _new(empty, "--from", "settling")
    builtin.parent.mkdir()
    shutil.move(empty, builtin)
    assert main(["run-case", str(builtin)]) == 2
    assert "a copy made by bgkcfd new-case" in capsys.readouterr().err


@pytest.mark.parametrize("source, args, message", [
    ("settling", ["--variant", "stokes"], "--variant stokes: a folder that is not a built-in case takes only"),
    ("settling", ["--quick"], "--quick: a folder that is not a built-in case"),
    ("settling", ["--cases", "1"], "--cases 1: a folder that is not a built-in case"),
    ("settling", ["--tests", "L1"], "--tests L1: a folder that is not a built-in case"),
    ("settling", ["--startup-only"], "--startup-only: a folder that is not a built-in case"),
    ("settling", ["--analyse-only"], "--analyse-only: a folder that is not a built-in case"),
    ("settling", ["--write-results"], "--write-results: a folder that is not a built-in case"),
    ("relaxation-box", ["--cfd-ranks", "2"], "--cfd-ranks 2: a DEM-only folder (in.relaxation-box) has no CFD side"),
    ("relaxation-box", ["--restart"], "--restart: a DEM-only run (in.relaxation-box) has no checkpoints"),
])
def test_options_only_the_drivers_take_are_refused_by_name_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], source: str, args: list[str], message: str) -> None:
    copy = _new(tmp_path / "copy", "--from", source)
    before = _digests(copy)
    assert main(["run-case", str(copy), *args]) == 2
    assert message in capsys.readouterr().err
    assert _digests(copy) == before


def test_a_variable_openfoam_cannot_read_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    copy = _new(tmp_path / "copy", "--from", "settling")
    _set(copy / "coupled.toml", "drag_model", '"WenYu; nu 1"')
    before = _digests(copy)
    assert main(["run-case", str(copy), "--quiet"]) == 1
    assert "dem.variables.drag_model = 'WenYu; nu 1': holds ;" in capsys.readouterr().err
    assert _digests(copy) == before
