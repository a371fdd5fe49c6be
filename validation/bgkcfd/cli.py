"""bgkcfd: run the built-in cases and any LIGGGHTS or coupled LIGGGHTS + OpenFOAM case folder.

    bgkcfd list                              the built-in cases, one line each
    bgkcfd run-case CASE_DIR [options]       run a case folder: a built-in case (its analysis, plots,
                                             results), or any folder with a coupled.toml or one in.* input
    bgkcfd new-case DIR --from NAME          write a standalone copy of a built-in case to change and run
    bgkcfd run-coupled CASE_DIR [options]    run one coupled case folder (coupled.toml)

``bgkcfd run-case`` runs a folder named like a built-in case (``bgkcfd list``) with
that case's driver and takes the same options for every case; ``python -m
bgkcfd.cases.<case> CASE_DIR [options]`` is the same command for one case (any
folder name). Its runs write into ``CASE_DIR/output`` and the results into
``CASE_DIR/output/results`` (both ignored by git); ``--write-results`` writes the
results into ``CASE_DIR/results``, the committed ones. Any other folder runs as
it is: with a coupled.toml through the runner of ``bgkcfd run-coupled``, else
its one ``in.*`` LIGGGHTS input with liggghts-bgk (log ``log.liggghts``); it
takes --dem-ranks, --quiet and, coupled, --cfd-ranks and --restart.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tomllib
import warnings
from pathlib import Path
from typing import Any, TextIO

from ._case_folder import CaseFolderError, folder_kind, run_folder
from ._case_folder import check_options as check_folder_options
from ._config import ConfigError, check_value
from ._config import key as schema_key
from ._coupled import CoupledRunError, run_coupled
from ._liggghts import LiggghtsError
from ._newcase import NewCaseError, copy_variants, new_case
from ._procs import RunnerSignal, stop_signals
from ._version import __version__
from .cases import BUILTIN, driver
from .cases._common import BUILT_IN, CaseOptionError, RunOptions, check_options, results_dir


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


def _copy_table() -> str:
    """One line per built-in case: the variants ``bgkcfd new-case`` copies, the default first."""
    rows = []
    for name in BUILTIN:
        names, default, quick = copy_variants(name)
        rows.append(f"  {name:19s} {', '.join([default] + [v for v in names if v != default])}"
                    + (f" (--quick: {quick})" if quick else ""))
    return "\n".join(rows)


def add_run_case_options(p: argparse.ArgumentParser) -> None:
    """The options of ``bgkcfd run-case`` (also those of ``python -m bgkcfd.cases.<case>``)."""
    p.add_argument("case_dir", type=Path, metavar="CASE_DIR",
                   help="the case folder, e.g. cases/settling, or any folder with a coupled.toml or an in.* input")
    p.add_argument("--quick", action="store_true", help="the small version (smoke test, minutes)")
    p.add_argument("--variant", "--grid", dest="variants", nargs="+", metavar="NAME", default=[],
                   help="variants to run (`bgkcfd list`; channel-injection: its grid, also --grid)")
    p.add_argument("--cases", type=int, nargs="+", metavar="N", default=[],
                   help="channel-injection only: the Table 1 cases to run (default: the grid's)")
    p.add_argument("--tests", nargs="+", metavar="TEST", help="fluidized-bed only: the injection tests (L1 L3; controls L3jet-L1gas L1jet-L3gas)")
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


def builtin_name(case_dir: Path) -> str | None:
    """The built-in case a folder runs as: the one it is named like (``bgkcfd list``), None for any other name.

    Raises `_UsageError` for a copy made by ``bgkcfd new-case`` (coupled.toml ``[case] from``) renamed to a
    built-in case's name: the driver would take it for its templates.
    """
    name = case_dir.resolve().name
    if name not in BUILTIN:
        return None
    toml = case_dir / "coupled.toml"
    if toml.is_file():
        try:
            made_from = tomllib.loads(toml.read_text()).get("case", {}).get("from")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, AttributeError):
            made_from = None  # the driver reports the file
        if made_from is not None:
            raise _UsageError(f"{case_dir}: a copy made by bgkcfd new-case (coupled.toml [case] from = "
                              f"'{made_from}') under the name of the built-in case '{name}', whose folder runs the "
                              "built-in driver: expected another name (rename the folder)")
    return name


def _resolve_case(case_dir: Path, name: str | None) -> str | None:
    """The built-in case a folder runs as: ``name`` if given (``python -m bgkcfd.cases.<case>``), else the one it
    is named like; None: it runs as any folder (``bgkcfd._case_folder``). Raises `_UsageError` naming what is
    missing."""
    if not case_dir.exists():
        raise _UsageError(f"{case_dir} does not exist")
    if not case_dir.is_dir():
        raise _UsageError(f"{case_dir} is not a folder")
    if name is None:
        name = builtin_name(case_dir)
        if name is None:
            return None
    missing = [f for f in driver(name).CASE.required if not (case_dir / f).exists()]
    if missing:
        raise _UsageError(f"{case_dir / missing[0]} does not exist (cases/{name} needs "
                          f"{', '.join(driver(name).CASE.required)})")
    _require_builtin_scene(case_dir, name)
    return name


def _require_builtin_scene(case_dir: Path, name: str) -> None:
    """Raise `_UsageError` if a copy of a built-in case has a scene.toml with other values than the built-in one:
    the driver reads its scene (cases, grids, model) from the built-in case, so the copy's values would be
    ignored without a word."""
    own, builtin = case_dir / "scene.toml", BUILT_IN / name / "scene.toml"
    if not own.is_file() or not builtin.is_file() or own.resolve() == builtin.resolve():
        return
    try:
        changed = tomllib.loads(own.read_text()) != tomllib.loads(builtin.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise _UsageError(f"{own}: not valid TOML: {e}") from None
    if changed:
        raise _UsageError(f"{own}: values differ from {builtin}, the scene the built-in driver of '{name}' runs "
                          "(a copy's scene.toml is not read): expected it unchanged; to change a scene, "
                          f"bgkcfd new-case DIR --from {name} writes a standalone copy whose coupled.toml holds "
                          "its values")


def run_case(case_dir: Path, options: RunOptions | None = None, *, case: str | None = None,
             quick: bool = False) -> int:
    """Run a case folder with the options of ``bgkcfd run-case``; print where its results or logs went.

    A built-in case (``case``, or the folder named like one) runs its driver; any other folder runs as it is
    (``bgkcfd._case_folder``: coupled.toml, or one ``in.*`` LIGGGHTS input), refusing the options only the
    drivers take.

    Parameters
    ----------
    case_dir
        The case folder.
    options
        The options (default: none but ``quick``).
    case
        The built-in case to run it as (default: the one named like the folder, else none).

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
        if name is None:
            kind = folder_kind(case_dir)
            check_folder_options(case_dir, kind, opts)
            print(run_folder(case_dir, kind, dem_ranks=opts.dem_ranks, cfd_ranks=opts.cfd_ranks,
                             restart=opts.restart, quiet=opts.quiet))
            return 0
        module = driver(name)
        check_options(module.CASE, opts)
        results = module.run_case(case_dir.resolve(), opts)
    except (_UsageError, CaseOptionError, CaseFolderError) as e:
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


def make_case(folder: Path, source: str, *, variant: str | None = None, number: int | None = None,
              quick: bool = False, command: str | None = None) -> int:
    """``bgkcfd new-case``: write the copy, print what it is and how it runs.

    Returns
    -------
    int
        0, or 2 for a folder or option that does not fit (the message on stderr; nothing written).
    """
    try:
        made = new_case(folder, source, variant=variant, number=number, quick=quick, command=command)
    except NewCaseError as e:
        print(f"bgkcfd new-case: {e}", file=sys.stderr)
        return 2
    what = f"{'grid' if source == 'channel-injection' else 'variant'} {made.variant}" + (
        f", Table 1 case {made.number}" if made.number is not None else "")
    where = "[dem.variables]" if made.parameters.name == "coupled.toml" else "its variable lines"
    print(f"bgkcfd: {folder}: a copy of {source} ({what}); its parameters: {made.parameters} ({where}); run it "
          f"with bgkcfd run-case {folder} or {folder / 'Allrun'}; {folder / 'Allclean'} removes what a run wrote")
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
    p = sub.add_parser("run-case", help="run a case folder: a built-in case with its analysis, or any folder",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Run a case folder.\n\n"
                                   "A folder named like a built-in case (below) runs that case's driver: its runs "
                                   "into CASE_DIR/output, its results into CASE_DIR/output/results, or with "
                                   "--write-results into CASE_DIR/results (the committed ones).\n"
                                   "Any other folder runs as it is: with a coupled.toml as a coupled run (as "
                                   "bgkcfd run-coupled), else its one in.* file as a LIGGGHTS run (liggghts-bgk "
                                   "in the folder, log log.liggghts). Such a folder takes --dem-ranks, --quiet "
                                   "and, coupled, --cfd-ranks and --restart.\n"
                                   "An option a case does not take is refused, naming it.",
                       epilog="built-in cases:\n" + _case_table())
    add_run_case_options(p)
    n = sub.add_parser("new-case", help="write a standalone copy of a built-in case, to change and run",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Write a standalone copy of one run of a built-in case into DIR (new, or "
                                   "empty; not named like a built-in case), every value filled in. It runs with "
                                   "bgkcfd run-case DIR or DIR/Allrun; DIR/Allclean removes what a run wrote. "
                                   "The scene's parameters are in DIR/coupled.toml's [dem.variables] "
                                   "(relaxation-box: the variable lines of DIR/in.relaxation-box), one comment "
                                   "per group saying what each name is and its unit.",
                       epilog="variants of a copy (--variant; the default first):\n" + _copy_table()
                              + "\nchannel-injection: --variant is the grid (or a noise-floor feed), --cases N the "
                                "Table 1 case (default: the grid's first); fluidized-bed: the start-up of the "
                                "variant.")
    n.add_argument("case_dir", type=Path, metavar="DIR", help="the new case folder")
    n.add_argument("--from", dest="source", required=True, choices=list(BUILTIN), metavar="NAME",
                   help=f"the built-in case: {', '.join(BUILTIN)}")
    n.add_argument("--variant", "--grid", dest="variant", metavar="V",
                   help="its variant (default: the case's first; channel-injection: the grid)")
    n.add_argument("--cases", dest="number", type=int, metavar="N",
                   help="channel-injection only: the Table 1 case")
    n.add_argument("--quick", action="store_true", help="the case's small version (as bgkcfd run-case --quick)")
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
    if args.command == "new-case":
        return _guarded(lambda: make_case(args.case_dir, args.source, variant=args.variant, number=args.number,
                                          quick=args.quick, command=" ".join(["bgkcfd", *argv])))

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
