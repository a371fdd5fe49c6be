"""Command line: ``bgkcfd run-case CASE_DIR``, ``bgkcfd run-coupled CASE_DIR``."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from ._coupled import CoupledRunError, run_coupled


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bgkcfd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run-case", help="run a case folder and write its results")
    p.add_argument("case_dir", type=Path)
    p.add_argument("--quick", action="store_true", help="a short run (smoke test)")
    c = sub.add_parser("run-coupled", help="run one coupled LIGGGHTS + OpenFOAM case folder (coupled.toml)")
    c.add_argument("case_dir", type=Path)
    c.add_argument("--dem-ranks", type=int, help="MPI ranks of LIGGGHTS (default: coupled.toml)")
    c.add_argument("--cfd-ranks", type=int, help="MPI ranks of OpenFOAM (default: coupled.toml)")
    c.add_argument("--restart", action="store_true",
                   help="continue from the latest checkpoint (CFD time + DEM restart file) to endTime")
    args = parser.parse_args(argv)
    if args.command == "run-case":
        return run_case(args.case_dir, quick=args.quick)
    if args.command == "run-coupled":
        try:
            case = run_coupled(args.case_dir, dem_ranks=args.dem_ranks, cfd_ranks=args.cfd_ranks,
                               restart=args.restart)
        except CoupledRunError as e:
            print(f"bgkcfd: {e}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("bgkcfd: interrupted; both codes stopped", file=sys.stderr)
            return 130
        print(f"bgkcfd: {case.folder.name} done; logs: {case.cfd_case / 'log.bgkParcelFoam'}, "
              f"{case.dem_input.parent / 'log.liggghts'}")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
