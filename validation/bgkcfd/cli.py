"""bgkcfd: run the built-in cases and coupled LIGGGHTS + OpenFOAM case folders.

    bgkcfd list                              the built-in cases, one line each
    bgkcfd run-case CASE_DIR [options]       run a built-in case (its analysis, plots, results)
    bgkcfd run-coupled CASE_DIR [options]    run one coupled case folder (coupled.toml)

``bgkcfd run-case`` takes the same options for every case; ``python -m
bgkcfd.cases.<case> CASE_DIR [options]`` is the same command for one case.
Runs write into ``CASE_DIR/output`` and the results into
``CASE_DIR/output/results`` (both ignored by git); ``--write-results`` writes the
results into ``CASE_DIR/results``, the committed ones.
"""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from pathlib import Path
from typing import Any, TextIO

from ._config import ConfigError, check_value
from ._config import key as schema_key
from ._coupled import CoupledRunError, run_coupled
from ._liggghts import LiggghtsError
from ._procs import RunnerSignal, stop_signals
from ._version import __version__
from .cases import BUILTIN, driver
from .cases._common import CaseOptionError, RunOptions, check_options, results_dir


class _UsageError(Exception):
    """A command line that names something missing or not a case (exit status 2)."""


def _ranks(option: str, name: str) -> Any:
    """argparse type of a rank count: an integer in the range of coupled.toml's key ``name``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected an integer") from None
        try:
            return int(check_value(schema_key(name), value, option))
        except ConfigError as e:
            raise argparse.ArgumentTypeError(f"{text}: " + str(e).split(": ", 1)[1]) from None
    return parse


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    print(f"bgkcfd: warning: {message}", file=file or sys.stderr)


def _case_table() -> str:
    """One line per built-in case: name, what it shows, its variants."""
    rows = []
    for name in BUILTIN:
        info = driver(name).CASE
        rows.append(f"  {name:19s} {info.summary}\n  {'':19s} variants: {', '.join(info.variants)}"
                    f" (default: {', '.join(info.default)})")
    return "\n".join(rows)


def add_run_case_options(p: argparse.ArgumentParser) -> None:
    """The options of ``bgkcfd run-case`` (also those of ``python -m bgkcfd.cases.<case>``)."""
    p.add_argument("case_dir", type=Path, metavar="CASE_DIR", help="the case folder, e.g. cases/settling")
    p.add_argument("--quick", action="store_true", help="the small version (smoke test, minutes)")
    p.add_argument("--variant", "--grid", dest="variants", nargs="+", metavar="NAME", default=[],
                   help="variants to run (`bgkcfd list`; channel-injection: its grid, also --grid)")
    p.add_argument("--cases", type=int, nargs="+", metavar="N", default=[],
                   help="channel-injection only: the Table 1 cases to run (default: the grid's)")
    p.add_argument("--tests", nargs="+", metavar="TEST", help="fluidized-bed only: the injection tests (L1 L3)")
    p.add_argument("--startup-only", action="store_true", help="fluidized-bed only: the start-up stage only")
    p.add_argument("--dem-ranks", type=_ranks("--dem-ranks", "dem.ranks"), metavar="N",
                   help="MPI ranks of LIGGGHTS in every run (default: the case's)")
    p.add_argument("--cfd-ranks", type=_ranks("--cfd-ranks", "cfd.ranks"), metavar="N",
                   help="MPI ranks of OpenFOAM in every coupled run (default: the case's)")
    p.add_argument("--restart", action="store_true",
                   help="continue the runs in CASE_DIR/output from their latest checkpoints, then analyse them")
    p.add_argument("--analyse-only", action="store_true",
                   help="analyse the runs in CASE_DIR/output again (give the options of the run), run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--write-results", action="store_true",
                   help="write the results into CASE_DIR/results, replacing the committed ones "
                        "(default: CASE_DIR/output/results)")


def _options(args: argparse.Namespace, name: str, argv: list[str]) -> RunOptions:
    """RunOptions from parsed arguments; the recorded command is ``bgkcfd run-case cases/<name>`` with the
    options as given."""
    given = list(argv[1:] if argv[:1] == ["run-case"] else argv)
    folder = next((i for i, a in enumerate(given) if not a.startswith("-") and Path(a) == args.case_dir), None)
    if folder is not None:
        del given[folder]
    tests: tuple[str, ...] | None = None
    if args.startup_only:
        if args.tests:
            raise CaseOptionError(f"cases/{name}: --tests {' '.join(args.tests)} and --startup-only: expected one "
                                  "of them")
        tests = ()
    elif args.tests:
        tests = tuple(args.tests)
    return RunOptions(quick=args.quick, variants=tuple(args.variants), cases=tuple(args.cases), tests=tests,
                      dem_ranks=args.dem_ranks, cfd_ranks=args.cfd_ranks, restart=args.restart,
                      analyse_only=args.analyse_only, quiet=args.quiet, write_results=args.write_results,
                      command=" ".join(["bgkcfd run-case", f"cases/{name}", *given]))


def _resolve_case(case_dir: Path, name: str | None) -> str:
    """The built-in case a folder runs as: ``name`` if given (``python -m bgkcfd.cases.<case>``), else the
    folder's name. Raises `_UsageError` naming what is missing."""
    if not case_dir.exists():
        raise _UsageError(f"{case_dir} does not exist")
    if not case_dir.is_dir():
        raise _UsageError(f"{case_dir} is not a folder")
    if name is None:
        name = case_dir.resolve().name
        if name not in BUILTIN:
            if not ((case_dir / "README.md").exists() or (case_dir / "coupled.toml").exists()
                    or any(case_dir.glob("in.*"))):
                raise _UsageError(f"'{case_dir}' is not a case folder (no README.md, coupled.toml or in.* input)")
            raise _UsageError(f"no built-in case '{name}' ({case_dir}): the folder's name selects the driver, one "
                              f"of {', '.join(BUILTIN)} (bgkcfd list)")
    missing = [f for f in driver(name).CASE.required if not (case_dir / f).exists()]
    if missing:
        raise _UsageError(f"{case_dir / missing[0]} does not exist (cases/{name} needs "
                          f"{', '.join(driver(name).CASE.required)})")
    return name


def run_case(case_dir: Path, options: RunOptions | None = None, *, case: str | None = None,
             quick: bool = False) -> int:
    """Run a built-in case folder with the options of ``bgkcfd run-case``; print where its results went.

    Parameters
    ----------
    case_dir
        The case folder.
    options
        The options (default: none but ``quick``).
    case
        The built-in case to run it as (default: the one named like the folder).

    Returns
    -------
    int
        0, or 2 for a folder or option that does not fit (the message on stderr).

    Raises
    ------
    CoupledRunError, LiggghtsError
        A run failed.
    """
    opts = options or RunOptions(quick=quick)
    try:
        name = _resolve_case(case_dir, case)
        module = driver(name)
        check_options(module.CASE, opts)
        results = module.run_case(case_dir.resolve(), opts)
    except (_UsageError, CaseOptionError) as e:
        print(f"bgkcfd run-case: {e}", file=sys.stderr)
        return 2
    res_dir = results_dir(case_dir, opts.write_results)
    print(f"bgkcfd: {name} done; results in {res_dir}"
          + ("" if opts.write_results else f" (the committed {case_dir / 'results'} unchanged; --write-results "
                                          "writes there)"))
    for vname, v in results.get("variants", {}).items():
        summary = ", ".join(f"{k} = {v[k]:.4g}" for k in v if k.endswith(("_over_initial", "_rate", "_expected",
                                                                          "_error")))
        print(f"  {vname}: {summary}")
    return 0


def _guarded(run: Any) -> int:
    """Run a command with the signal handling and error reporting of every bgkcfd command."""
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with stop_signals():
            return int(run())
    except (CoupledRunError, LiggghtsError) as e:
        print(f"bgkcfd: {e}", file=sys.stderr)
        return 1
    except CaseOptionError as e:
        print(f"bgkcfd run-case: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bgkcfd: interrupted; both codes stopped", file=sys.stderr)
        return 130
    except RunnerSignal as e:
        print(f"bgkcfd: {signal.Signals(e.signum).name} received; both codes stopped", file=sys.stderr)
        return 128 + e.signum
    finally:
        warnings.showwarning = old_show


def case_main(case: str, argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.<case> CASE_DIR [options]``: ``bgkcfd run-case`` for one built-in case."""
    info = driver(case).CASE
    parser = argparse.ArgumentParser(
        prog=f"python -m bgkcfd.cases.{BUILTIN[case]}", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=f"cases/{case}: {info.summary}\n\nThe same as `bgkcfd run-case CASE_DIR [options]` for this "
                    "case (the folder may have any name).",
        epilog=f"variants: {', '.join(info.variants)} (default: {', '.join(info.default)})")
    add_run_case_options(parser)
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    return _guarded(lambda: run_case(args.case_dir, _options(args, case, argv), case=case))


def main(argv: list[str] | None = None) -> int:
    """The ``bgkcfd`` command (``bgkcfd --help``)."""
    parser = argparse.ArgumentParser(prog="bgkcfd", description=(__doc__ or "").replace("``", ""),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"bgkcfd {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("list", help="the built-in cases, one line each", description="The built-in cases of cases/.")
    p = sub.add_parser("run-case", help="run a built-in case folder and write its results",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Run a built-in case folder (the folder's name selects the case): its runs "
                                   "into CASE_DIR/output, its results into CASE_DIR/output/results, or with "
                                   "--write-results into CASE_DIR/results (the committed ones). An option a "
                                   "case does not take is refused, naming it.",
                       epilog="built-in cases:\n" + _case_table())
    add_run_case_options(p)
    c = sub.add_parser("run-coupled", help="run one coupled LIGGGHTS + OpenFOAM case folder (coupled.toml)",
                       description="Run one coupled case folder: coupled.toml, the LIGGGHTS input and the "
                                   "OpenFOAM case it names; logs stay in the folder.")
    c.add_argument("case_dir", type=Path, metavar="CASE_DIR")
    c.add_argument("--dem-ranks", type=_ranks("--dem-ranks", "dem.ranks"), metavar="N",
                   help="MPI ranks of LIGGGHTS (default: coupled.toml)")
    c.add_argument("--cfd-ranks", type=_ranks("--cfd-ranks", "cfd.ranks"), metavar="N",
                   help="MPI ranks of OpenFOAM (default: coupled.toml)")
    c.add_argument("--restart", action="store_true",
                   help="continue from the latest complete checkpoint (CFD time + DEM restart file) to endTime")
    c.add_argument("--bind-all-interfaces", action="store_true", default=None,
                   help="allow a tcp endpoint in coupled.toml that other machines can reach (warned)")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    if args.command == "list":
        print("built-in cases (bgkcfd run-case cases/<name> [--variant NAME ...]):\n" + _case_table())
        return 0
    if args.command == "run-case":
        name = args.case_dir.resolve().name
        return _guarded(lambda: run_case(args.case_dir, _options(args, name, argv)))

    def coupled() -> int:
        if not args.case_dir.exists():
            raise CoupledRunError(f"{args.case_dir} does not exist")
        case = run_coupled(args.case_dir, dem_ranks=args.dem_ranks, cfd_ranks=args.cfd_ranks,
                           restart=args.restart, bind_all_interfaces=args.bind_all_interfaces,
                           progress=None if args.quiet else sys.stderr)
        print(f"bgkcfd: {case.folder.name} done; logs: {case.cfd_case / 'log.bgkParcelFoam'}, "
              f"{case.dem_input.parent / 'log.liggghts'}")
        return 0
    return _guarded(coupled)


if __name__ == "__main__":
    sys.exit(main())
