"""What every built-in case driver shares: its description for the command line, the options of
``bgkcfd run-case``, and where a run writes.

A run writes its run folders into ``<case>/output/`` and its results (JSON,
pictures) into ``<case>/output/results/``, both ignored by git; the committed
results in ``<case>/results/`` change only with ``write_results=True``
(``bgkcfd run-case ... --write-results``).
"""

from __future__ import annotations

import re
import shutil
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._coupled import CoupledRunError, latest_checkpoint, load_case, run_logs


class CaseOptionError(ValueError):
    """An option a case does not take, or a run folder the option needs that is missing; raised before
    anything runs."""


BUILT_IN = Path(__file__).resolve().parents[3] / "cases"  # the built-in case folders
# what a run folder does not take from its built-in case folder: the case's outputs, results, README and scene
# (the driver writes the scene's values into the run folder)
TEMPLATE_IGNORE = shutil.ignore_patterns("output", "results", "README.md", "scene.toml")


def _frozen(value: Any) -> Any:
    """TOML arrays as tuples (inside tables too), as a driver's constants are."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return {k: _frozen(v) for k, v in value.items()}
    return value


def load_scene(name: str) -> dict[str, Any]:
    """The scene and variants of a built-in case: ``cases/<name>/scene.toml``, arrays as tuples.

    Raises
    ------
    CaseOptionError
        The file is missing or not valid TOML (naming it).
    """
    path = BUILT_IN / name / "scene.toml"
    try:
        return _frozen(tomllib.loads(path.read_text()))
    except OSError as e:
        raise CaseOptionError(f"{path}: cannot read the scene of cases/{name}: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise CaseOptionError(f"{path}: not valid TOML: {e}") from None


@dataclass(frozen=True)
class CaseInfo:
    """A built-in case as ``bgkcfd run-case`` and ``bgkcfd list`` show it.

    Attributes
    ----------
    name
        The folder name under cases/.
    summary
        One line: what the case shows.
    variants
        The variant names ``--variant`` takes (``--grid`` for channel-injection).
    default
        What runs without ``--variant``.
    one_variant
        True: a variant is a configuration of the whole case (one at a time); False: variants are
        separate runs, any subset of them.
    required
        Files the case folder must hold, relative to it.
    coupled
        Whether the case has a CFD side (``--cfd-ranks``).
    no_restart
        Why ``--restart`` is refused; empty if the case restarts.
    """

    name: str
    summary: str
    variants: tuple[str, ...]
    default: tuple[str, ...]
    one_variant: bool
    required: tuple[str, ...]
    coupled: bool = True
    no_restart: str = ""


@dataclass(frozen=True)
class RunOptions:
    """The options of ``bgkcfd run-case``, the same for every case (`CaseInfo` says which a case takes).

    Attributes
    ----------
    quick
        The small (smoke test) version.
    variants
        Variant names (empty: the case's default).
    cases
        channel-injection: Table 1 case numbers (empty: the grid's).
    tests
        fluidized-bed: the injection tests (None: both; empty: the start-up only).
    dem_ranks, cfd_ranks
        MPI ranks of LIGGGHTS and OpenFOAM for every coupled run (None: the case's).
    restart
        Continue the runs in ``output/`` from their latest checkpoints.
    analyse_only
        Analyse the runs in ``output/`` again, run nothing.
    quiet
        No progress lines.
    write_results
        Write the results into ``<case>/results`` (the committed ones) instead of ``output/results``.
    command
        The command line recorded in the results.
    """

    quick: bool = False
    variants: tuple[str, ...] = ()
    cases: tuple[int, ...] = ()
    tests: tuple[str, ...] | None = None
    dem_ranks: int | None = None
    cfd_ranks: int | None = None
    restart: bool = False
    analyse_only: bool = False
    quiet: bool = False
    write_results: bool = False
    command: str | None = None


def check_options(info: CaseInfo, opts: RunOptions) -> None:
    """Raise `CaseOptionError` for an option ``info``'s case does not take (each message names the option)."""
    where = f"cases/{info.name}"
    bad = [v for v in opts.variants if v not in info.variants]
    if bad:
        raise CaseOptionError(f"{where}: --variant {' '.join(bad)}: expected one of {', '.join(info.variants)}")
    if info.one_variant and len(opts.variants) > 1:
        raise CaseOptionError(f"{where}: --variant {' '.join(opts.variants)}: this case runs one variant at a "
                              f"time ({', '.join(info.variants)})")
    if opts.restart and opts.analyse_only:
        raise CaseOptionError(f"{where}: --restart and --analyse-only: expected one of them")
    if opts.restart and info.no_restart:
        raise CaseOptionError(f"{where}: --restart: {info.no_restart}")
    if opts.cfd_ranks is not None and not info.coupled:
        raise CaseOptionError(f"{where}: --cfd-ranks {opts.cfd_ranks}: this case has no CFD side")
    if opts.cases and info.name != "channel-injection":
        raise CaseOptionError(f"{where}: --cases: only channel-injection has Table 1 cases")
    if opts.tests is not None and info.name != "fluidized-bed":
        raise CaseOptionError(f"{where}: --tests/--startup-only: only fluidized-bed has injection tests")


def results_dir(case_dir: Path, write_results: bool) -> Path:
    """Where a run writes its results: ``case_dir/results`` (committed) with ``write_results``, else
    ``case_dir/output/results`` (ignored by git)."""
    return case_dir / "results" if write_results else case_dir / "output" / "results"


def previous_results(case_dir: Path, name: str) -> Path | None:
    """The results file ``name`` (relative to a results folder) of an earlier run, for ``--analyse-only``
    and ``--restart``: the one in ``output/results`` if any, else the committed one, else None."""
    for base in (results_dir(case_dir, False), results_dir(case_dir, True)):
        if (base / name).exists():
            return base / name
    return None


def require_run(run_dir: Path, option: str) -> None:
    """Raise `CaseOptionError` unless ``run_dir`` (a run folder in ``output/``) exists."""
    if not run_dir.is_dir():
        raise CaseOptionError(f"{option}: the run folder {run_dir} does not exist: nothing to "
                              f"{'analyse' if option == '--analyse-only' else 'continue'} (run the case first)")


def cfd_clock_time(cfd_log: Path) -> float:
    """Wall time of a coupled run and of the runs it restarted from: the sum of the last ``ClockTime`` of
    each of its OpenFOAM logs (``run_logs``) [s]."""
    total = 0.0
    for log in run_logs(cfd_log):
        times = re.findall(r"ClockTime = (\S+) s", log.read_text(errors="replace"))
        total += float(times[-1]) if times else 0.0
    return total


def function_object_rows(function_dir: Path, file: str) -> np.ndarray:
    """The rows of a function object's output file over a run and the runs it restarted from, in time order.

    OpenFOAM writes a function object's output of a run started at time T into ``function_dir/T/file``;
    a restarted run starts a new folder at its checkpoint and writes from its first step after it; the rows
    an earlier run wrote after that time (it ran past the checkpoint before it stopped) are replaced by the
    restarted run's.

    Parameters
    ----------
    function_dir
        ``postProcessing/<name>`` of a case.
    file
        The file in each start-time folder, e.g. ``p`` (probes) or ``packing.dat``; whitespace-separated
        numbers, time first, ``#`` comments.

    Returns
    -------
    numpy.ndarray
        [row, column], column 0 the time.

    Raises
    ------
    FileNotFoundError
        No start-time folder holds ``file``.
    """
    starts = sorted((d for d in function_dir.glob("*") if (d / file).is_file() and _is_number(d.name)),
                    key=lambda d: float(d.name))
    if not starts:
        raise FileNotFoundError(f"{function_dir}: no start-time folder holds {file}")
    parts = []
    for d, later in zip(starts, [*starts[1:], None]):
        rows = np.loadtxt(d / file, comments="#", ndmin=2)
        if later is not None and len(rows):
            # the row at the checkpoint's time is the earlier run's (the restarted run starts after it)
            restart = float(later.name)
            rows = rows[rows[:, 0] <= restart + 1e-9 * max(1.0, abs(restart))]
        if len(rows):
            parts.append(rows)
    return np.vstack(parts)


def _is_number(name: str) -> bool:
    try:
        float(name)
    except ValueError:
        return False
    return True


def checkpoint_reached(run_dir: Path, end: float) -> bool:
    """True if a run folder holds a checkpoint (CFD time + DEM restart file) at ``end`` or later: the run
    (or stage) finished and is reused rather than run again."""
    if not (run_dir / "coupled.toml").exists():
        return False
    try:
        return latest_checkpoint(load_case(run_dir))[0] >= end - 1e-9
    except (CoupledRunError, OSError, ValueError):  # no or broken checkpoint: it runs again
        return False
