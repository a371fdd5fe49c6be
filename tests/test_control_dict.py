"""The runner reads the CFD controlDict with OpenFOAM's foamDictionary (``bgkcfd._coupled.read_control``):
includes, macros and comments mean what they mean to the solver, times keep all their digits, and a file
OpenFOAM cannot read is an error naming it.

Real foamDictionary (``openfoam-solver/env.sh``) on copies of cases/settling's stokes variant.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bgkcfd import CoupledRunError, load_case
from bgkcfd._coupled import read_control
from bgkcfd.cases import settling

pytestmark = pytest.mark.openfoam

CASE = Path(__file__).resolve().parents[1] / "cases" / "settling"
HEADER = "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"


def stokes(tmp_path: Path) -> Path:
    run_dir = tmp_path / "stokes"
    settling._write_variant(CASE, run_dir, settling.VARIANTS["stokes"], seed=1)
    return run_dir


def test_includes_macros_and_nested_entries_are_read_as_openfoam_reads_them(tmp_path: Path) -> None:
    """endTime from an #include, deltaT through a $macro, a commented-out endTime and a function object's own
    writeInterval before the top-level one: a line-by-line reading would take the wrong value of each."""
    run_dir = stokes(tmp_path)
    system = run_dir / "cfd" / "system"
    (system / "times").write_text("endTime 0.01000004;\n")  # 7 digits: 0.4 us past the 10th window
    (system / "controlDict").write_text(
        HEADER + "application bgkParcelFoam;\nstep 1e-3;\n// endTime 5;\n"
        "functions\n{\n    probes\n    {\n        type probes;\n        writeControl timeStep;\n"
        "        writeInterval 1;\n    }\n}\n"
        "startFrom startTime;\nstartTime 0;\nstopAt endTime;\n#include \"times\"\ndeltaT $step;\n"
        "writeControl runTime;\nwriteInterval 0.005;\nrunTimeModifiable false;\n")
    control = read_control(run_dir / "cfd")
    assert sorted(control) == sorted(["deltaT", "endTime", "writeControl", "writeInterval", "startFrom",
                                      "startTime"])
    assert {k: float(control[k]) for k in ("deltaT", "endTime", "writeInterval", "startTime")} == {
        "deltaT": 1e-3, "endTime": 0.01000004, "writeInterval": 0.005, "startTime": 0.0}
    assert (control["writeControl"], control["startFrom"]) == ("runTime", "startTime")
    # the 7th digit is kept (foamDictionary's default precision, 6, gives 0.01): the end is not a whole number
    # of windows
    with pytest.raises(CoupledRunError, match=r"endTime 0.01000004 s is not a whole number of coupling windows"):
        load_case(run_dir)
    (system / "times").write_text("endTime 0.01;\n")
    case = load_case(run_dir)
    assert (case.cfd_dt, case.end_time, case.write_interval) == (1e-3, 0.01, 0.005)
    assert case.checkpoint_steps == round(0.005 / settling.VARIANTS["stokes"]["dem_dt"])


def test_absent_entries_are_absent_and_named(tmp_path: Path) -> None:
    run_dir = stokes(tmp_path)
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(HEADER + "deltaT 1e-3;\nwriteControl timeStep;\nwriteInterval 5;\n")
    assert read_control(run_dir / "cfd") == {"deltaT": "0.001", "writeControl": "timeStep", "writeInterval": "5"}
    assert read_control(run_dir / "cfd", ("endTime",)) == {}
    with pytest.raises(CoupledRunError, match=f"{control}: no 'endTime' entry"):
        load_case(run_dir)


def test_a_file_openfoam_cannot_read_is_an_error_with_its_message(tmp_path: Path) -> None:
    run_dir = stokes(tmp_path)
    control = run_dir / "cfd" / "system" / "controlDict"
    control.write_text(HEADER + "deltaT 1e-3;\nendTime 0.01;\nfunctions\n{\n    probes\n    {\n")
    with pytest.raises(CoupledRunError) as e:
        load_case(run_dir)
    message = str(e.value)
    assert message.startswith(f"{control}: OpenFOAM cannot read it (foamDictionary")
    assert "FOAM FATAL" in message
