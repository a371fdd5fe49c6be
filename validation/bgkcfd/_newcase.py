"""Standalone copies of the built-in cases: ``bgkcfd new-case DIR --from NAME [--variant V] [--cases N] [--quick]``.

A built-in case folder (``cases/<name>``) is a set of templates that only its
driver (``bgkcfd.cases.<name>``) fills in, one run folder per variant. A copy
is one such run folder, made by the driver's own writer (``_write_variant``,
``write_run``; relaxation-box has none: its input is copied here with its
``variable`` lines set), and then turned into a case a user edits:

* coupled cases: coupled.toml's ``[dem.variables]`` holds the scene's
  parameters (mesh, particles, feed, injection, model, schedule), grouped, with
  a comment on what each name is and its unit; LIGGGHTS gets them as ``-var``,
  and the CFD dictionaries that used literal values (blockMeshDict,
  controlDict, the inlet of 0/U, couplingProperties) ``#include``
  ``cfd/constant/caseVariables`` and use ``$NAME`` instead. ``bgkcfd run-case``
  writes that file from coupled.toml before every run (`write_cfd_variables`),
  so that a change in coupled.toml is the only change a user makes;
* relaxation-box (LIGGGHTS only, no coupled.toml): the parameters are the
  ``variable ... index`` lines at the top of ``in.relaxation-box``, grouped and
  commented the same way;
* ``Allrun`` (``bgkcfd run-case .``, options pass on) and ``Allclean`` (removes
  what a run writes: `RUN_OUTPUTS`), and a README.md.

A copy runs through the generic path of ``bgkcfd run-case`` (``bgkcfd._case_folder``):
the built-in case's analysis is not part of it. A copy cannot take the name of
a built-in case (a folder of that name runs the built-in driver).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import textwrap
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._case_folder import CFD_VARIABLES_KEY, TEMPLATES, write_cfd_variables
from ._coupled import CoupledRunError, load_case
from .cases import BUILTIN, driver

CFD_VARIABLES = "cfd/constant/caseVariables"   # where run-case writes [dem.variables] for the CFD dictionaries

# What a run writes into a copy, relative to it (``./Allclean`` removes these and the CFD time directories
# other than 0; new-case removes them from what the driver copied from its template, e.g. a mesh made there)
RUN_OUTPUTS = (".bgkcfd.lock", "log.*", "*.vtk",
               "dem/log.*", "dem/screen.*", "dem/restart.*", "dem/*.txt", "dem/*.vtk",
               "cfd/log.*", "cfd/processor*", "cfd/postProcessing", "cfd/VTK", "cfd/constant/polyMesh",
               "cfd/constant/couplingRun", "cfd/system/decomposeParDict")


class NewCaseError(ValueError):
    """A ``bgkcfd new-case`` that cannot be made: the folder, the source or an option; nothing is written."""


# a group of parameters: (title, ((name, what it is [unit]), ...))
Group = tuple[str, tuple[tuple[str, str], ...]]


@dataclass
class _Scene:
    """What a case's writer made in the staging folder and what new-case does with it.

    Attributes
    ----------
    variant, number
        The variant (channel-injection: the grid) and the Table 1 case (channel-injection only).
    groups
        The parameters of coupled.toml's [dem.variables], in order, with what each is.
    box
        The names of blockMeshDict's box extents x, y, z (a hex from the origin); None: they stay numbers
        (the cell counts are always nx, ny, nz).
    control
        controlDict entry -> the name of its value.
    placeholders
        Template file (relative) -> {placeholder: name}: the driver's filled-in values become $name.
    extra
        Values of names no file holds literally (new-case sets them).
    """

    variant: str
    number: int | None = None
    groups: tuple[Group, ...] = ()
    box: tuple[str, str, str] | None = None
    control: dict[str, str] = field(default_factory=dict)
    placeholders: dict[str, dict[str, str]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class NewCase:
    """A copy ``bgkcfd new-case`` wrote.

    Attributes
    ----------
    folder
        The new case folder.
    source, variant, number
        What it is a copy of: the built-in case, its variant (channel-injection: the grid), the Table 1 case.
    parameters
        The file that holds the scene's parameters (coupled.toml, or the LIGGGHTS input of a DEM-only case).
    """

    folder: Path
    source: str
    variant: str
    number: int | None
    parameters: Path


# ---------------------------------------------------------------------------------------------------------------
# the groups of parameters of each case (names as the drivers and the templates' inputs have them)

_SCHEDULE_CFD = (("end_time", "end of the run [s] (CFD endTime; the DEM runs end_time / [dem] timestep steps)"),
                 ("cfd_dt", "CFD time step [s]; [coupling] interval x [dem] timestep must be a whole number of it"))
_CELLS = (("nx", "CFD cells along x [-]"), ("ny", "CFD cells along y [-]"), ("nz", "CFD cells along z [-]"))

_SETTLING_GROUPS: tuple[Group, ...] = (
    ("mesh: the column, the box of cfd/system/blockMeshDict from the origin and the DEM box",
     (("width", "side of the square cross-section [m]"), ("height", "height of the column [m]"), *_CELLS)),
    ("particles (dem/parcels.in holds their positions)",
     (("d", "particle diameter [m]"), ("rho", "particle density [kg/m^3]"), ("np", "particles per parcel [-]"))),
    ("model", (("drag_model", "drag law of bgkParcelFoam: WenYu, Gidaspow or DiFelice"),)),
    ("schedule (the CFD writes its fields at end_time)", _SCHEDULE_CFD),
)

_GAS_BED_GROUPS: tuple[Group, ...] = (
    ("mesh: the column, the box of cfd/system/blockMeshDict from the origin and the DEM box (periodic in x, y); "
     "the probes in cfd/system/controlDict are at the cell centres of this mesh",
     (("width", "side of the square cross-section [m]"), ("height", "height of the column [m]"), *_CELLS,
      ("zdist", "height of the distributor plate, the DEM floor (the plenum below it has no parcels) [m]"),
      ("ztop", "height of the lid [m]"), ("skin", "neighbour-list skin [m]"))),
    ("particles (dem/particles.in holds their initial positions)",
     (("d", "particle diameter [m]"), ("rho", "particle density [kg/m^3]"))),
    ("contacts (Hertz with friction)",
     (("youngs", "Young's modulus [Pa]"), ("poisson", "Poisson's ratio [-]"),
      ("rest", "coefficient of restitution [-]"), ("fric", "coefficient of friction [-]"))),
    ("feed: the gas through the inlet (cfd/0/U)",
     (("inlet_table", "superficial gas velocity at the inlet: rows (time [s] (0 0 U0 [m/s])), linear between "
                      "rows, held after the last"),)),
    ("schedule (the CFD clock starts when the coupling starts, after the pour; it writes at end_time)",
     (("pour", "DEM steps without gas before the coupling starts: the bed comes to rest [steps]"),
      *_SCHEDULE_CFD)),
)

_CHANNEL_GROUPS: tuple[Group, ...] = (
    ("mesh: the duct, the box of cfd/system/blockMeshDict from the origin; x is the flow",
     (("lx", "length of the duct [m]"), ("ly", "height of the duct [m]"), ("lz", "width of the duct [m]"),
      *_CELLS)),
    ("DEM box",
     (("xlo", "DEM box start in x, behind the inlet [m]"),
      ("xhi", "DEM box end in x, beyond the outlet: parcels past lx are counted and deleted [m]"),
      ("blo", "DEM box start in y and z [m]"), ("byhi", "DEM box end in y [m]"), ("bzhi", "DEM box end in z [m]"),
      ("dx0", "side walls' region start in x (beyond the DEM box: inlet and outlet are open) [m]"),
      ("dx1", "side walls' region end in x [m]"), ("skin", "neighbour-list skin [m]"),
      ("sortbin", "bin size of the atom sort [m]"))),
    ("particles",
     (("r", "radius of the feed particles and of the jet's droplets [m]"), ("rhos", "solid density [kg/m^3]"),
      ("rhol", "liquid (water) density [kg/m^3]"))),
    ("feed: dry solids through the inlet face (us is also the gas inlet velocity of cfd/0/U)",
     (("npb", "particles per bulk parcel [-]"), ("rateb", "bulk parcels inserted per second [1/s]"),
      ("us", "feed speed of the solids and of the gas at the inlet [m/s]"),
      ("slabb", "depth of the feed's insertion slab, us x insevery x [dem] timestep [m]"),
      ("iy0", "feed face start in y (the inlet less the walls' range) [m]"), ("iy1", "feed face end in y [m]"),
      ("iz0", "feed face start in z [m]"), ("iz1", "feed face end in z [m]"))),
    ("injection: the jet at the centre of the inlet face, from jetstart",
     (("npj", "particles per jet parcel [-]"), ("ratej", "jet parcels inserted per second [1/s]"),
      ("uj", "jet speed [m/s]"), ("slabj", "depth of the jet's insertion slab, uj x insevery x [dem] timestep [m]"),
      ("rhojt", "density of the jet's particle template: the core's mass over the droplet's volume [kg/m^3]"),
      ("mfilm", "liquid film of one jet particle (0: a solid jet) [kg]"),
      ("ny0", "nozzle start in y [m]"), ("ny1", "nozzle end in y [m]"), ("nz0", "nozzle start in z [m]"),
      ("nz1", "nozzle end in z [m]"))),
    ("model",
     (("ks", "collision constant K_S [-]"), ("kl", "collision constant K_L [-]"),
      ("rr", "collision constant R [-]"), ("closepack", "close pack of pure solids theta_cp,s [-]"),
      ("smoothing_length", "radius of bgkParcelFoam's divided volume-fraction kernel [m]"))),
    ("walls: harmonic side walls",
     (("wallk", "stiffness per particle [N/m]"), ("wallrc", "range from the duct's faces [m]"))),
    ("schedule (steps: DEM steps of [dem] timestep; insertions half way between two exchanges)",
     (("insevery", "DEM steps between two insertions [steps]"), ("insstart", "first insertion [steps]"),
      ("jetstart", "first jet insertion [steps]"),
      ("chunk", "DEM steps per LIGGGHTS run between two outlet deletions; a whole number of windows [steps]"),
      ("dumpevery", "DEM steps between two centreline dumps [steps]"),
      ("sliceevery", "DEM steps between two slice dumps [steps]"), *_SCHEDULE_CFD,
      ("write_interval", "time between two CFD writes, the checkpoints (a whole number of chunks; end_time a "
                         "whole number of it) [s]"))),
    ("output",
     (("cy0", "centreline cell column dumped, start in y [m]"), ("cy1", "its end in y [m]"),
      ("cz0", "its start in z [m]"), ("cz1", "its end in z [m]"),
      ("sz0", "slice through the jet axis dumped, start in z [m]"), ("sz1", "its end in z [m]"))),
)

_FLUIDIZED_BED_GROUPS: tuple[Group, ...] = (
    ("mesh: the column 0.2 x 0.2 x 0.65 m (the box of cfd/system/blockMeshDict and of dem/parcels.data); "
     "dem/parcels.data (the warm start) and the probes in cfd/system/controlDict were made for these cells",
     (*_CELLS, ("zdist", "DEM floor: the top of the plenum cell layer, 0.65 m / nz [m]"),
      ("skin", "neighbour-list skin [m]"))),
    ("bed parcels (dem/parcels.data)",
     (("np", "particles per bed parcel [-]"), ("ms", "solid mass of one FCC particle [kg]"),
      ("rho", "solid density [kg/m^3]"))),
    ("feed: the fluidizing gas through the distributor (cfd/0/U)",
     (("inlet_table", "superficial gas velocity at the inlet: rows (time [s] (0 0 U0 [m/s])), linear between "
                      "rows, held after the last"),)),
    ("injection: the ethanol jet, a point source pointing +x (off in the start-up: jet = 0; the values are the "
     "L3 test's)",
     (("jet", "1: inject, 0: no jet [-]"), ("npj", "particles per jet parcel, also the N_p of every new parcel [-]"),
      ("ratej", "jet parcels inserted per second [1/s]"), ("uj", "jet speed [m/s]"),
      ("rhojt", "density of the droplets' template: the core's mass over the droplet's volume [kg/m^3]"),
      ("rjet", "droplet radius [m]"), ("mfilm", "ethanol on one droplet [kg]"),
      ("rhol", "ethanol density [kg/m^3]"),
      ("jx0", "nozzle's insertion slab, start in x [m]"), ("jx1", "its end in x, jx0 + uj x insevery x [dem] "
                                                                  "timestep [m]"),
      ("jy0", "its start in y [m]"), ("jy1", "its end in y [m]"), ("jz0", "its start in z [m]"),
      ("jz1", "its end in z [m]"), ("insevery", "DEM steps between two jet insertions [steps]"),
      ("jetstart", "first jet insertion, a multiple of [coupling] interval (here after end_time) [steps]"))),
    ("model",
     (("closepack", "close pack theta_cp (fix bgk/collision and HarrisCrighton's alphaPacked) [-]"),
      ("ks", "collision constant K_S [-]"), ("kl", "collision constant K_L [-]"),
      ("rr", "collision constant R [-]"),
      ("smoothing_length", "radius of the divided volume-fraction kernel, half a cell [m]"),
      ("n_divisions", "sub-cubes per axis of the divided kernel [-]"),
      ("p_solid", "HarrisCrighton pSolid [Pa]"), ("packing_beta", "HarrisCrighton beta [-]"),
      ("packing_eps", "HarrisCrighton eps [-]"), ("max_acceleration", "HarrisCrighton maxAcceleration [m/s^2]"))),
    ("schedule", (*_SCHEDULE_CFD,
                  ("write_interval", "time between two CFD writes and DEM restart files, the checkpoints [s]"))),
    ("output (DEM steps)",
     (("thermoevery", "DEM steps between two thermo lines [steps]"),
      ("snapevery", "DEM steps between two parcel snapshots [steps]"),
      ("liqevery", "DEM steps between two dumps of the liquid-carrying parcels [steps]"))),
)

_RELAXATION_GROUPS: tuple[Group, ...] = (
    ("model", (("tau", "collision times: model (Eq. 13), or fixed TAU_U TAU_T [s]"),
               ("every", "time steps between two collision steps [steps]"))),
    ("schedule", (("steps", "time steps of 1e-5 s [steps]"),
                  ("cells_every", "time steps between two per-cell files [steps]"))),
    ("output", (("out", "prefix of the per-cell files OUT_cells_STEP.vtk"),)),
)


# ---------------------------------------------------------------------------------------------------------------
# the writers: each calls its driver's function that writes a run folder

def copy_variants(source: str) -> tuple[list[str], str, str | None]:
    """The variants a copy of ``source`` can be of: (names, the default, the one ``--quick`` picks or None)."""
    from .cases import channel_injection, fluidized_bed, gas_fluidized_bed, relaxation_box, settling

    return {
        "relaxation-box": (list(relaxation_box.VARIANTS), "model", None),
        "settling": (list(settling.VARIANTS), "stokes", None),
        "gas-fluidized-bed": (list(gas_fluidized_bed._variants(False)), "packed-bed", None),
        "channel-injection": ([*channel_injection.GRIDS, *channel_injection.NOISE_GRIDS], "coarse", "smoke"),
        "fluidized-bed": (list(fluidized_bed.VARIANTS), "coarse", "quick"),
    }[source]


def _pick(source: str, variant: str | None, quick: bool) -> str:
    """The variant of a copy: ``variant``, else the quick one with ``quick``, else the default."""
    names, default, quick_variant = copy_variants(source)
    if variant is not None and quick and quick_variant is not None:
        raise NewCaseError(f"--from {source}: --quick and --variant {variant}: expected one of them (--quick is the "
                           f"{quick_variant} variant)")
    chosen = variant or (quick_variant if quick and quick_variant else default)
    if chosen not in names:
        raise NewCaseError(f"--from {source}: --variant {chosen}: expected one of {', '.join(names)}")
    return chosen


def _no_number(source: str, number: int | None) -> None:
    if number is not None:
        raise NewCaseError(f"--from {source}: --cases {number}: only channel-injection has Table 1 cases")


def _write_settling(template: Path, run_dir: Path, variant: str | None, number: int | None,
                    quick: bool) -> _Scene:
    from .cases import settling as d

    _no_number("settling", number)
    name = _pick("settling", variant, quick)
    d._write_variant(template, run_dir, d.VARIANTS[name], seed=15485863 + list(d.VARIANTS).index(name))
    return _Scene(name, groups=_SETTLING_GROUPS, box=("width", "width", "height"),
                  control={"endTime": "end_time", "deltaT": "cfd_dt", "writeInterval": "end_time"},
                  placeholders={"cfd/constant/couplingProperties": {"DRAG_MODEL": "drag_model"}})


def _write_gas_fluidized_bed(template: Path, run_dir: Path, variant: str | None, number: int | None,
                             quick: bool) -> _Scene:
    from .cases import gas_fluidized_bed as d

    _no_number("gas-fluidized-bed", number)
    plans = d._variants(quick)
    name = _pick("gas-fluidized-bed", variant, quick)
    d._write_variant(template, run_dir, plans[name], seed=15485863)
    return _Scene(name, groups=_GAS_BED_GROUPS, box=("width", "width", "height"),
                  control={"endTime": "end_time", "deltaT": "cfd_dt", "writeInterval": "end_time"},
                  placeholders={"cfd/0/U": {"INLET_TABLE": "inlet_table"}})


def _write_channel_injection(template: Path, run_dir: Path, variant: str | None, number: int | None,
                             quick: bool) -> _Scene:
    from .cases import channel_injection as d

    grids = {**d.GRIDS, **d.NOISE_GRIDS}
    name = _pick("channel-injection", variant, quick)
    grid = grids[name]
    if number is not None and number not in grid.cases:
        raise NewCaseError(f"--from channel-injection --variant {name}: --cases {number}: expected one of the "
                           f"grid's Table 1 cases {', '.join(map(str, grid.cases))}")
    case = d.CASES[number if number is not None else grid.cases[0]]
    d.write_run(template, run_dir, case, grid)
    return _Scene(name, case.number, groups=_CHANNEL_GROUPS, box=("lx", "ly", "lz"),
                  control={"endTime": "end_time", "deltaT": "cfd_dt", "writeInterval": "write_interval"},
                  placeholders={"cfd/0/U": {"U_INLET": "us"},
                                "cfd/constant/couplingProperties": {"SMOOTHING_LENGTH": "smoothing_length"}})


def _write_fluidized_bed(template: Path, run_dir: Path, variant: str | None, number: int | None,
                         quick: bool) -> _Scene:
    """The start-up stage of a variant (the injection tests continue it from its checkpoint, which a copy does not
    have); the L3 test's jet settings are in its TOML, switched off."""
    from .cases import fluidized_bed as d

    _no_number("fluidized-bed", number)
    name = _pick("fluidized-bed", variant, quick)
    v = d.VARIANTS[name]
    lay = d._write_variant(template, run_dir, v, d.U_L3, seed=15485863)
    # L3 injects from the first exchange after the start-up (the driver's inject_at)
    jet = d.jet_settings("L3", v["jet_rate"], lay["zdist"], v["startup"] + d.INTERVAL * d.DEM_DT)
    return _Scene(name, groups=_FLUIDIZED_BED_GROUPS, box=None,
                  control={"endTime": "end_time", "deltaT": "cfd_dt", "writeInterval": "write_interval"},
                  placeholders={"cfd/0/U": {"INLET_TABLE": "inlet_table"},
                                "cfd/constant/couplingProperties": {
                                    "SMOOTHING": "smoothing_length", "NDIV": "n_divisions",
                                    "ALPHA_PACKED": "closepack", "P_SOLID": "p_solid", "BETA": "packing_beta",
                                    "EPS": "packing_eps", "MAX_ACCELERATION": "max_acceleration"}},
                  extra={**jet, "jet": 0})


_COUPLED_WRITERS: dict[str, Callable[[Path, Path, str | None, int | None, bool], _Scene]] = {
    "settling": _write_settling,
    "gas-fluidized-bed": _write_gas_fluidized_bed,
    "channel-injection": _write_channel_injection,
    "fluidized-bed": _write_fluidized_bed,
}


# ---------------------------------------------------------------------------------------------------------------
# turning a driver's literal values into $NAME

def _number_or_word(text: str) -> int | float | str:
    """A value the driver wrote, as TOML holds it: an integer, a number, else the text on one line."""
    text = " ".join(text.split())
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def _add(values: dict[str, Any], name: str, value: Any, where: str) -> None:
    """Record ``name = value``; a name met twice must have the same value both times."""
    if name in values and values[name] != value:
        raise RuntimeError(f"{where}: {name} = {value!r}, but {values[name]!r} elsewhere in the driver's run folder")
    values[name] = value


def _include(text: str, file: Path, cfd: Path) -> str:
    """``text`` with ``#include`` of the variables file after its FoamFile header."""
    rel = os.path.relpath(cfd / "constant" / "caseVariables", file.parent)
    m = re.search(r"FoamFile\s*\{[^}]*\}[ \t]*\n", text)
    if m is None:
        raise RuntimeError(f"{file}: no FoamFile header")
    line = f'#include "{rel}"   // the scene\'s parameters (coupled.toml [dem.variables], written by bgkcfd run-case)\n'
    return text[:m.end()] + line + text[m.end():]


def _unfill_mesh(path: Path, names: tuple[str, str, str] | None, values: dict[str, Any]) -> None:
    """blockMeshDict: the cell counts as $nx $ny $nz, and with ``names`` the box's extents x, y, z as $NAME."""
    text = path.read_text()
    if names is not None:
        text = _unfill_vertices(path, text, names, values)
    cells = re.search(r"(hex\s*\([\d\s]+\)\s*)\((\d+)\s+(\d+)\s+(\d+)\)", text)
    if cells is None:
        raise RuntimeError(f"{path}: no hex block with its cell counts")
    for name, word in zip(("nx", "ny", "nz"), cells.groups()[1:]):
        _add(values, name, int(word), str(path))
    text = text[:cells.start()] + cells.group(1) + "($nx $ny $nz)" + text[cells.end():]
    path.write_text(text)


def _unfill_vertices(path: Path, text: str, names: tuple[str, str, str], values: dict[str, Any]) -> str:
    """The vertices of a box from the origin with its extents x, y, z as $NAME."""
    m = re.search(r"^vertices\s*\((.*?)\);", text, flags=re.M | re.S)
    if m is None:
        raise RuntimeError(f"{path}: no vertices list")
    points = [p.split() for p in re.findall(r"\(([^()]*)\)", m.group(1))]
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    if len(points) != 8 or any(len(p) != 3 for p in points):
        raise RuntimeError(f"{path}: expected 8 vertices of a box, found {m.group(1)!r}")
    for point, corner in zip(points, corners):
        for axis, (word, at_end) in enumerate(zip(point, corner)):
            if at_end:
                _add(values, names[axis], _number_or_word(word), str(path))
            elif float(word) != 0.0:
                raise RuntimeError(f"{path}: vertex ({' '.join(point)}): expected a box from the origin")
    macro = " ".join("(" + " ".join(f"${names[a]}" if c else "0" for a, c in enumerate(corner)) + ")"
                     for corner in corners)
    return text[:m.start()] + f"vertices ({macro});" + text[m.end():]


def _unfill_control(path: Path, control: dict[str, str], values: dict[str, Any]) -> None:
    """controlDict: the top-level entries of ``control`` as $NAME."""
    text = path.read_text()
    for key, name in control.items():
        found = list(re.finditer(rf"^{key}(\s+)([^;\n]+);", text, flags=re.M))
        if len(found) != 1:
            raise RuntimeError(f"{path}: expected one top-level '{key}' entry, found {len(found)}")
        _add(values, name, _number_or_word(found[0].group(2)), str(path))
        text = text[:found[0].start()] + f"{key}{found[0].group(1)}${name};" + text[found[0].end():]
    path.write_text(text)


_PLACEHOLDER = re.compile(r"\b[A-Z][A-Z0-9]*(?:_[A-Z0-9]+)*\b")  # a template's words in capitals: U_INLET, NDIV


def _unfill_placeholders(template: Path, path: Path, names: dict[str, str], values: dict[str, Any]) -> None:
    """A template file the driver filled in: the placeholders of ``names`` as $NAME, their values from the driver's
    copy; any other placeholder (a word in capitals of the template that the driver's copy lacks) keeps the
    driver's text."""
    text, filled_text = template.read_text(), path.read_text()
    found = set(_PLACEHOLDER.findall(text)) - set(_PLACEHOLDER.findall(filled_text))
    if not set(names) <= found:
        raise RuntimeError(f"{template}: no placeholder {', '.join(sorted(set(names) - found))} filled in by the "
                           f"driver (in {path})")
    order = sorted(found, key=len, reverse=True)
    split = re.split(r"\b(" + "|".join(map(re.escape, order)) + r")\b", text)
    pattern = "".join("(.*?)" if k % 2 else re.escape(piece) for k, piece in enumerate(split))
    m = re.fullmatch(pattern, filled_text, flags=re.S)
    if m is None:
        raise RuntimeError(f"{path}: not the template {template} with {', '.join(sorted(found))} filled in")
    out = []
    for k, piece in enumerate(split):
        if k % 2 == 0:
            out.append(piece)
            continue
        filled = m.group((k + 1) // 2)
        if piece in names:
            _add(values, names[piece], _number_or_word(filled), str(path))
            out.append(f"${names[piece]}")
        else:
            out.append(filled)
    path.write_text("".join(out))


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    return repr(value)


def _variables_table(groups: tuple[Group, ...], values: dict[str, Any]) -> str:
    """coupled.toml's [dem.variables]: a comment per group, each name with what it is and its unit."""
    named = [n for _, params in groups for n, _ in params]
    missing, unknown = sorted(set(values) - set(named)), sorted(set(named) - set(values))
    if missing or unknown or len(named) != len(set(named)):
        raise RuntimeError(f"parameter groups out of date: no group for {missing}, no value for {unknown}")
    width = min(36, max(len(f"{n} = {_toml_value(values[n])}") for n in named))
    lines = ["[dem.variables]",
             "# The scene's parameters. LIGGGHTS gets each as -var NAME VALUE; bgkcfd run-case writes them",
             f"# into {CFD_VARIABLES}, which the CFD dictionaries include and use as $NAME."]
    for title, params in groups:
        lines += ["", *("# " + ln for ln in textwrap.wrap(title, 110, subsequent_indent="  "))]
        lines += [f"{f'{n} = {_toml_value(values[n])}':<{width}}  # {what}" for n, what in params]
    return "\n".join(lines) + "\n"


def _coupled_toml(text: str, table: str, header: str, case_table: dict[str, Any]) -> str:
    """The driver's coupled.toml with its header replaced, its inline ``variables`` line replaced by ``table``
    (before the table after [dem]) and a [case] table at the end."""
    body = text[text.index("[dem]"):]
    body, n = re.subn(r"^variables = \{.*\}\n", "", body, count=1, flags=re.M)
    if n != 1:
        raise RuntimeError("the driver's coupled.toml has no [dem] variables line")
    nxt = re.search(r"^\[(?!dem\])", body, flags=re.M)
    at = nxt.start() if nxt else len(body)
    body = body[:at].rstrip("\n") + "\n\n" + table + "\n" + body[at:]
    case_lines = "\n".join(f"{k} = {_toml_value(v)}" for k, v in case_table.items())
    return header + body.rstrip("\n") + "\n\n[case]\n# what this folder is a copy of (information), and where " \
        "bgkcfd run-case writes the [dem.variables] for the CFD side\n" + case_lines + "\n"


# ---------------------------------------------------------------------------------------------------------------
# the scripts and the README of a copy

def _allrun() -> str:
    return ("#!/bin/sh\n"
            "# Runs this case with the project's runner: bgkcfd run-case on this folder. Options pass on, e.g.\n"
            "#   ./Allrun --dem-ranks 2 --cfd-ranks 2    ./Allrun --restart    ./Allrun --quiet\n"
            'cd "${0%/*}" || exit 1\n'
            "if ! command -v bgkcfd > /dev/null 2>&1; then\n"
            '    echo "Allrun: bgkcfd not found: activate the project\'s Python environment" >&2\n'
            "    exit 127\n"
            "fi\n"
            'exec bgkcfd run-case . "$@"\n')


def _allclean(coupled: bool) -> str:
    patterns = [p for p in RUN_OUTPUTS if coupled or "/" not in p]
    lines = ["#!/bin/sh",
             "# Removes what a run wrote (logs, dumps, restart files" + (", the mesh, the CFD times after 0" if coupled
                                                                         else "") + "); the inputs stay.",
             'cd "${0%/*}" || exit 1',
             "rm -rf " + " ".join(patterns)]
    if coupled:
        lines += ["for t in cfd/*/; do",
                  "    t=${t#cfd/}; t=${t%/}",
                  '    case "$t" in 0|*[!0-9.eE+-]*) continue ;; esac',
                  '    rm -rf "cfd/$t"',
                  "done"]
    return "\n".join(lines) + "\n"


def remove_run_outputs(folder: Path) -> None:
    """What ``./Allclean`` removes (`RUN_OUTPUTS`, the CFD time directories other than 0)."""
    for pattern in RUN_OUTPUTS:
        for p in folder.glob(pattern):
            shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
    cfd = folder / "cfd"
    if cfd.is_dir():
        for d in cfd.iterdir():
            if d.is_dir() and d.name != "0" and re.fullmatch(r"[0-9.eE+-]+", d.name):
                shutil.rmtree(d)


def _readme(source: str, variant: str, number: int | None, coupled: bool, command: str) -> str:
    what = f"{source}, {'grid' if source == 'channel-injection' else 'variant'} {variant}" + (
        f", Table 1 case {number}" if number is not None else "")
    info = driver(source).CASE
    text = [f"# A copy of the built-in case {what}", "",
            f"Made by `{command}`: {info.summary}.", "",
            "    ./Allrun      # bgkcfd run-case on this folder; options pass on (--dem-ranks N, "
            + ("--cfd-ranks N, --restart, " if coupled else "") + "--quiet)",
            "    ./Allclean    # removes what a run wrote; the inputs stay", ""]
    if coupled:
        text += ["The scene's parameters are coupled.toml's `[dem.variables]`, one comment per group saying what",
                 "each name is and its unit: change them there and nowhere else. LIGGGHTS gets them as `-var`;",
                 f"`bgkcfd run-case` writes them into `{CFD_VARIABLES}` before every run, and",
                 "blockMeshDict, controlDict, 0/U and couplingProperties use them as `$NAME`.", "",
                 "Files: `coupled.toml` (the run: codes, ranks, time step, coupling, the parameters), `dem/in.dem`",
                 "(the LIGGGHTS input) and its initial parcels, `cfd/` (the OpenFOAM case for bgkParcelFoam).",
                 "A run writes its logs, dumps and restart files into `dem/`, its mesh, times and logs into `cfd/`.",
                 "Where the comments of the copied files speak of the case driver, which fills in these values",
                 "for the built-in case's runs, read coupled.toml's `[dem.variables]`."]
    else:
        text += ["The scene's parameters are the `variable ... index` lines at the top of the LIGGGHTS input,",
                 "one comment per group saying what each name is and its unit (`-var NAME VALUE` overrides one).",
                 "A run writes `log.liggghts` and the per-cell files into this folder."]
    text += ["", "The built-in case's analysis (results, pictures) is not part of a copy:",
             f"`bgkcfd run-case cases/{source}` runs it."]
    return "\n".join(text) + "\n"


def _write_executable(path: Path, text: str) -> None:
    path.write_text(text)
    path.chmod(0o755)


# ---------------------------------------------------------------------------------------------------------------

def _relaxation_box(template: Path, run_dir: Path, variant: str | None, number: int | None,
                    quick: bool) -> tuple[str, Path]:
    """The relaxation box's input with the ``variable`` lines of one variant (the driver's -var values); the
    driver has no writer of a run folder: it runs the template input with -var."""
    from .cases import relaxation_box as d

    _no_number("relaxation-box", number)
    name = _pick("relaxation-box", variant, quick)
    steps = 2000 if quick else 20000
    values = {"tau": d.VARIANTS[name], "every": None, "steps": steps,
              "cells_every": min(5000, max(1, steps // 2)), "out": name}
    source = template / "in.relaxation-box"
    text = source.read_text()
    block = list(re.finditer(r"^variable\s+(\w+)\s+index\s+(.*?)[ \t]*\n", text, flags=re.M))
    found = {m.group(1): m.group(2) for m in block}
    if set(found) != set(values) or block[-1].end() - block[0].start() != sum(len(m.group(0)) for m in block):
        raise RuntimeError(f"{source}: expected one block of 'variable NAME index' lines for {', '.join(values)}, "
                           f"found {', '.join(found)}")
    values["every"] = _number_or_word(found["every"])
    lines = ["# The scene's parameters (a copy's: bgkcfd new-case); -var NAME VALUE overrides one."]
    for title, params in _RELAXATION_GROUPS:
        lines += ["# " + ln for ln in textwrap.wrap(f"{title}: " + "; ".join(f"{n}: {what}" for n, what in params),
                                                    110, subsequent_indent="  ")]
        for n, _ in params:
            v = str(values[n])
            lines.append(f"variable {n:<11s} index {json.dumps(v) if ' ' in v else v}")
    run_dir.mkdir()
    (run_dir / source.name).write_text(text[:block[0].start()] + "\n".join(lines) + "\n" + text[block[-1].end():])
    return name, run_dir / source.name


def new_case(folder: Path, source: str, *, variant: str | None = None, number: int | None = None,
             quick: bool = False, command: str | None = None) -> NewCase:
    """Write a standalone copy of a built-in case (module docstring).

    Parameters
    ----------
    folder
        The new case folder: must not exist, or be empty; its name must not be a built-in case's.
    source
        The built-in case (a key of `bgkcfd.cases.BUILTIN`).
    variant
        The variant (channel-injection: the grid, also a noise-floor feed; fluidized-bed: whose start-up);
        default: the driver's (relaxation-box model, settling stokes, gas-fluidized-bed packed-bed,
        channel-injection coarse, fluidized-bed coarse).
    number
        channel-injection: the Table 1 case (default: the grid's first).
    quick
        The driver's small version (relaxation-box 2000 steps, gas-fluidized-bed the short schedules,
        channel-injection the smoke grid, fluidized-bed the quick variant; settling is small already).
    command
        The command line recorded in the copy's README.md.

    Returns
    -------
    NewCase

    Raises
    ------
    NewCaseError
        The folder exists and is not empty, or has a built-in case's name; an unknown source, variant or case.
        Nothing is written then.
    """
    if source not in BUILTIN:
        raise NewCaseError(f"--from {source}: expected one of {', '.join(BUILTIN)}")
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise NewCaseError(f"{folder}: exists and is not empty: expected a new or empty folder")
    if folder.resolve().name in BUILTIN:
        raise NewCaseError(f"{folder}: '{folder.resolve().name}' is the name of a built-in case, whose folder runs "
                           "the built-in driver (bgkcfd run-case): expected another name")
    template = TEMPLATES / source
    # written aside and moved into place at the end: a refused option or a failed check leaves nothing behind
    stage = Path(tempfile.mkdtemp(prefix="bgkcfd-new-case-"))
    run_dir = stage / "case"
    shown = command or f"bgkcfd new-case {folder} --from {source}"
    try:
        if source == "relaxation-box":
            name, parameters = _relaxation_box(template, run_dir, variant, number, quick)
            number_out: int | None = None
            coupled = False
        else:
            scene = _COUPLED_WRITERS[source](template, run_dir, variant, number, quick)
            name, number_out, coupled = scene.variant, scene.number, True
            parameters = _finish_coupled(template, run_dir, source, scene, shown)
        _write_executable(run_dir / "Allrun", _allrun())
        _write_executable(run_dir / "Allclean", _allclean(coupled))
        (run_dir / "README.md").write_text(_readme(source, name, number_out, coupled, shown))
        if folder.exists():
            folder.rmdir()
        folder.resolve().parent.mkdir(parents=True, exist_ok=True)
        shutil.move(run_dir, folder)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return NewCase(folder=folder, source=source, variant=name, number=number_out,
                   parameters=folder / parameters.relative_to(run_dir))


def _finish_coupled(template: Path, run_dir: Path, source: str, scene: _Scene, command: str) -> Path:
    """Turn the driver's run folder into a copy: its literal CFD values as $NAME, coupled.toml with the
    parameters; checked by loading it as the runner does. Returns coupled.toml."""
    remove_run_outputs(run_dir)  # what the template folder held from runs made in it
    toml_path = run_dir / "coupled.toml"
    text = toml_path.read_text()
    values: dict[str, Any] = dict(tomllib.loads(text)["dem"].get("variables", {}))
    for name, value in scene.extra.items():
        values[name] = value
    cfd = run_dir / "cfd"
    edited: list[Path] = []
    _unfill_mesh(cfd / "system" / "blockMeshDict", scene.box, values)
    edited.append(cfd / "system" / "blockMeshDict")
    _unfill_control(cfd / "system" / "controlDict", scene.control, values)
    edited.append(cfd / "system" / "controlDict")
    for rel, names in scene.placeholders.items():
        _unfill_placeholders(template / rel, run_dir / rel, names, values)
        edited.append(run_dir / rel)
    for path in edited:
        path.write_text(_include(path.read_text(), path, cfd))
    which = "grid" if source == "channel-injection" else "variant"
    what = f"{source}, {which} {scene.variant}" + (f", Table 1 case {scene.number}" if scene.number else "")
    header = (f"# A copy of the built-in case {what} ({command}).\n"
              "# Run it with ./Allrun (bgkcfd run-case on this folder); ./Allclean removes what a run wrote.\n"
              "# The scene's parameters are [dem.variables] below: change them here and nowhere else.\n")
    case_table: dict[str, Any] = {"from": source, which: scene.variant}
    if scene.number is not None:
        case_table["table1_case"] = scene.number
    case_table[CFD_VARIABLES_KEY] = CFD_VARIABLES
    toml_path.write_text(_coupled_toml(text, _variables_table(scene.groups, values), header, case_table))
    written = write_cfd_variables(run_dir)
    assert written is not None
    try:
        load_case(run_dir)
    except CoupledRunError as e:
        raise RuntimeError(f"the copy of {source} does not load as a coupled case: {e}") from None
    return toml_path
