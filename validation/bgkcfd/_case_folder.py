"""Running a case folder that no built-in driver knows: ``bgkcfd run-case DIR`` on any folder.

What the folder holds decides how it runs:

* ``coupled.toml``: a coupled LIGGGHTS + OpenFOAM run, through the runner of
  ``bgkcfd run-coupled`` (``bgkcfd._coupled.run_coupled``);
* else one LIGGGHTS input ``in.*`` (a file directly in the folder, e.g.
  ``in.relaxation-box``): a DEM-only run of ``liggghts-bgk`` in the folder,
  log ``log.liggghts``; several ``in.*`` files are refused (which one is meant
  is not clear);
* else it is not a case folder (refused, naming both).

The scene's parameters of a coupled folder live in one place, coupled.toml's
``[dem.variables]``: LIGGGHTS gets each as ``-var NAME VALUE`` from the runner,
and with ``[case] cfd_variables = "cfd/constant/caseVariables"`` `write_cfd_variables`
writes them before every run as OpenFOAM entries (``NAME VALUE;``) into that
file, which the CFD dictionaries ``#include`` and use as ``$NAME``. A change of
them remakes the mesh (the old one came from other values).
"""

from __future__ import annotations

import shutil
import sys
import tomllib
import warnings
from pathlib import Path
from typing import Literal

from ._config import ConfigError, check_config
from ._coupled import CoupledRunError, CoupledRunWarning, run_coupled
from ._liggghts import run_liggghts
from ._progress import ThermoProgress
from .cases import BUILTIN
from .cases._common import BUILT_IN, RunOptions

TEMPLATES = BUILT_IN  # the built-in case folders

INPUT_GLOB = "in.*"               # a DEM-only folder's LIGGGHTS input
DEM_LOG = "log.liggghts"          # its log, in the folder
CFD_VARIABLES_KEY = "cfd_variables"  # [case] key: the OpenFOAM file the [dem.variables] are written into
DEM_ONLY_TIMEOUT = 365 * 86400.0  # s: a user's run has no time limit of its own; this one only keeps a hung
                                  # run from waiting forever

FolderKind = Literal["coupled", "dem"]


class CaseFolderError(ValueError):
    """A folder that is not a case folder, or an option it does not take; raised before anything runs."""


def _template_of(folder: Path) -> str | None:
    """The built-in case whose templates a folder is a copy of (its coupled.toml is that case's), else None."""
    text = (folder / "coupled.toml").read_bytes()
    for name in BUILTIN:
        template = TEMPLATES / name / "coupled.toml"
        if template.is_file() and template.read_bytes() == text:
            return name
    return None


def liggghts_input(folder: Path) -> Path | None:
    """The LIGGGHTS input of a DEM-only folder: its one file ``in.*`` (None if it has none).

    Raises
    ------
    CaseFolderError
        More than one ``in.*`` file.
    """
    found = sorted(p for p in folder.glob(INPUT_GLOB) if p.is_file())
    if len(found) > 1:
        raise CaseFolderError(f"{folder}: several LIGGGHTS inputs ({', '.join(p.name for p in found)}): expected "
                              f"one {INPUT_GLOB} file")
    return found[0] if found else None


def folder_kind(folder: Path) -> FolderKind:
    """How ``bgkcfd run-case`` runs a folder that is not a built-in case: ``coupled`` or ``dem`` (module docstring).

    Raises
    ------
    CaseFolderError
        Neither a coupled.toml nor an ``in.*`` input, or several inputs.
    """
    if (folder / "coupled.toml").is_file():
        template = _template_of(folder)
        if template is not None:
            raise CaseFolderError(f"{folder}: a copy of the templates of the built-in case {template} (its "
                                  f"coupled.toml is cases/{template}'s), which only its driver fills in: expected "
                                  f"the folder under the name {template} (the driver runs it), or a runnable copy "
                                  f"made by bgkcfd new-case DIR --from {template}")
        return "coupled"
    if liggghts_input(folder) is not None:
        return "dem"
    raise CaseFolderError(f"{folder}: not a case folder: no coupled.toml and no {INPUT_GLOB} LIGGGHTS input")


def check_options(folder: Path, kind: FolderKind, opts: RunOptions) -> None:
    """Raise `CaseFolderError` for an option of ``bgkcfd run-case`` that a folder of ``kind`` does not take, named
    with its value; a folder without a driver takes --dem-ranks, --quiet and, coupled, --cfd-ranks and --restart."""
    given = [("--quick", opts.quick), ("--variant " + " ".join(opts.variants), bool(opts.variants)),
             ("--cases " + " ".join(map(str, opts.cases)), bool(opts.cases)),
             ("--tests " + " ".join(opts.tests) if opts.tests else "--startup-only", opts.tests is not None),
             ("--analyse-only", opts.analyse_only), ("--write-results", opts.write_results)]
    for shown, present in given:
        if present:
            raise CaseFolderError(f"{folder}: {shown}: a folder that is not a built-in case takes only "
                                  "--dem-ranks, --cfd-ranks, --restart and --quiet (the others belong to the "
                                  "built-in cases' drivers: bgkcfd list)")
    if kind == "dem":
        source = liggghts_input(folder)
        assert source is not None
        if opts.cfd_ranks is not None:
            raise CaseFolderError(f"{folder}: --cfd-ranks {opts.cfd_ranks}: a DEM-only folder ({source.name}) has no "
                                  "CFD side")
        if opts.restart:
            raise CaseFolderError(f"{folder}: --restart: a DEM-only run ({source.name}) has no checkpoints the "
                                  "runner continues from: run it again")


def _openfoam_value(name: str, value: str, where: str) -> str:
    """``value`` as the tokens of an OpenFOAM entry: numbers and words as they are; refused if it would end the
    entry or open a dictionary, comment or directive."""
    bad = [c for c in (";", "{", "}", '"', "#", "$", "//", "/*") if c in value]
    depth = 0
    for c in value:
        depth += {"(": 1, ")": -1}.get(c, 0)
        if depth < 0:
            break
    if bad or depth != 0:
        why = f"holds {' '.join(bad)}" if bad else "has unbalanced parentheses"
        raise CoupledRunError(f"{where}: dem.variables.{name} = {value!r}: {why}: expected numbers, words and "
                              "balanced ( ) only, to be written as an OpenFOAM entry")
    return value


def write_cfd_variables(folder: Path) -> Path | None:
    """Write coupled.toml's ``[dem.variables]`` into the OpenFOAM file its ``[case] cfd_variables`` names.

    Entries ``NAME VALUE;``, one per variable, for the CFD dictionaries that ``#include`` the file and use
    ``$NAME``. The file is rewritten only when its text changes; then a mesh of the CFD case
    (``constant/polyMesh``) is removed, so that the run makes it again from the new values
    (``cfd.prepare``, with a `CoupledRunWarning`).

    Parameters
    ----------
    folder
        The case folder (with coupled.toml).

    Returns
    -------
    Path or None
        The file written (or already up to date); None if coupled.toml names none.

    Raises
    ------
    CoupledRunError
        Invalid coupled.toml (as the runner says it), a ``cfd_variables`` that is not a relative path inside the
        folder, or a variable that cannot be an OpenFOAM entry.
    """
    cfg_path = folder / "coupled.toml"
    try:
        values = check_config(tomllib.loads(cfg_path.read_text()), str(cfg_path))
    except tomllib.TOMLDecodeError as e:
        raise CoupledRunError(f"{cfg_path}: not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise CoupledRunError(f"{cfg_path}: not UTF-8 text: {e}") from None
    except ConfigError as e:
        raise CoupledRunError(str(e)) from None
    target = values["case.*"].get(CFD_VARIABLES_KEY)
    if target is None:
        return None
    where = f"{cfg_path}: case.{CFD_VARIABLES_KEY}"
    if not isinstance(target, str) or not target or Path(target).is_absolute() or ".." in Path(target).parts:
        raise CoupledRunError(f"{where} = {target!r}: expected a path relative to the case folder, inside it")
    path = folder / target
    if not path.parent.is_dir():
        raise CoupledRunError(f"{where} = {target!r}: the folder {path.parent} does not exist")
    text = ("// The scene's parameters: coupled.toml's [dem.variables], written by bgkcfd run-case before every\n"
            "// run. Edit them in coupled.toml, not here. Included by the CFD dictionaries that use them ($NAME).\n"
            + "".join(f"{name:<20s}{_openfoam_value(name, value, str(cfg_path))};\n"
                      for name, value in values["dem.variables"].items()))
    if path.is_file() and path.read_text() == text:
        return path
    path.write_text(text)
    mesh = Path(values["cfd.case"]) / "constant" / "polyMesh"
    if (folder / mesh).is_dir():
        shutil.rmtree(folder / mesh)
        warnings.warn(f"{path}: the scene's parameters changed: {mesh} removed, made again by "
                      f"{' and '.join(values['cfd.prepare']) or 'cfd.prepare'}", CoupledRunWarning, stacklevel=2)
    return path


def run_folder(folder: Path, kind: FolderKind, *, dem_ranks: int | None = None, cfd_ranks: int | None = None,
               restart: bool = False, quiet: bool = False) -> str:
    """Run a folder that is not a built-in case; returns the line saying where its logs are.

    Parameters
    ----------
    folder
        The case folder.
    kind
        `folder_kind` of it.
    dem_ranks, cfd_ranks
        MPI ranks of LIGGGHTS and OpenFOAM (None: coupled.toml's; a DEM-only run 1).
    restart
        Coupled: continue from the latest complete checkpoint (``bgkcfd run-coupled --restart``).
    quiet
        No progress lines.

    Raises
    ------
    CoupledRunError, LiggghtsError
        The run failed.
    """
    if kind == "coupled":
        write_cfd_variables(folder)
        case = run_coupled(folder, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, restart=restart,
                           progress=None if quiet else sys.stderr)
        return (f"bgkcfd: {case.folder.name} done; logs: {case.cfd_case / 'log.bgkParcelFoam'}, "
                f"{case.dem_input.parent / 'log.liggghts'}")
    source = liggghts_input(folder)
    assert source is not None
    progress = None if quiet else ThermoProgress(None, label=f"[{folder.resolve().name}] ", every_seconds=5.0)
    run_liggghts(source, workdir=folder, nprocs=dem_ranks or 1, log=DEM_LOG, on_line=progress,
                 timeout=DEM_ONLY_TIMEOUT)
    if progress is not None:
        progress.finish()
    return f"bgkcfd: {folder.resolve().name} done; log: {folder / DEM_LOG}"

