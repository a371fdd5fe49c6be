"""Command line: ``bgkcfd run-case CASE_DIR``, ``bgkcfd run-coupled CASE_DIR``."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings
from pathlib import Path
from typing import Any, TextIO

from ._config import ConfigError, check_value
from ._config import key as schema_key
from ._coupled import CoupledRunError, run_coupled
from ._procs import RunnerSignal, stop_signals


def run_case(case_dir: Path, *, quick: bool = False) -> int:
    """Run the driver of a case folder (module bgkcfd.cases.<folder name>)."""
    if not (case_dir / "README.md").exists() and not any(case_dir.glob("in.*")):
        print(f"bgkcfd: '{case_dir}' is not a case folder (no README.md or in.* input)", file=sys.stderr)
        return 2
    module_name = "bgkcfd.cases." + case_dir.resolve().name.replace("-", "_")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError:
        print(f"bgkcfd: no driver for case '{case_dir.name}' ({module_name})", file=sys.stderr)
        return 2
    results = module.run(case_dir.resolve(), quick=quick)
    print(f"bgkcfd: {case_dir.name} done; results in {case_dir / 'results'}")
    for name, v in results.get("variants", {}).items():
        summary = ", ".join(f"{k} = {v[k]:.4g}" for k in v if k.endswith(("_over_initial", "_rate", "_expected", "_error")))
        print(f"  {name}: {summary}")
    return 0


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bgkcfd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run-case", help="run a case folder and write its results")
    p.add_argument("case_dir", type=Path)
    p.add_argument("--quick", action="store_true", help="a short run (smoke test)")
    c = sub.add_parser("run-coupled", help="run one coupled LIGGGHTS + OpenFOAM case folder (coupled.toml)")
    c.add_argument("case_dir", type=Path)
    c.add_argument("--dem-ranks", type=_ranks("--dem-ranks", "dem.ranks"),
                   help="MPI ranks of LIGGGHTS (default: coupled.toml)")
    c.add_argument("--cfd-ranks", type=_ranks("--cfd-ranks", "cfd.ranks"),
                   help="MPI ranks of OpenFOAM (default: coupled.toml)")
    c.add_argument("--restart", action="store_true",
                   help="continue from the latest complete checkpoint (CFD time + DEM restart file) to endTime")
    c.add_argument("--bind-all-interfaces", action="store_true", default=None,
                   help="allow a tcp endpoint in coupled.toml that other machines can reach (warned)")
    args = parser.parse_args(argv)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with stop_signals():
            if args.command == "run-case":
                return run_case(args.case_dir, quick=args.quick)
            case = run_coupled(args.case_dir, dem_ranks=args.dem_ranks, cfd_ranks=args.cfd_ranks,
                               restart=args.restart, bind_all_interfaces=args.bind_all_interfaces)
            print(f"bgkcfd: {case.folder.name} done; logs: {case.cfd_case / 'log.bgkParcelFoam'}, "
                  f"{case.dem_input.parent / 'log.liggghts'}")
            return 0
    except CoupledRunError as e:
        print(f"bgkcfd: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bgkcfd: interrupted; both codes stopped", file=sys.stderr)
        return 130
    except RunnerSignal as e:
        print(f"bgkcfd: {signal.Signals(e.signum).name} received; both codes stopped", file=sys.stderr)
        return 128 + e.signum
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
