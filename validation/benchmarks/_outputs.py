"""Where a benchmark writes its results: an ignored folder unless the committed ones are asked for.

Every benchmark takes the same two options, and `results_target` turns them into a place:

* neither: ``validation/benchmarks/output/NAME`` (ignored by git), so that running a benchmark leaves
  the tracked files as they are;
* ``--write-results``: ``validation/benchmarks/NAME``, the committed results; only such a run renders
  the blocks of the tracked reports (``validation/speed-accuracy.md``) made from them;
* ``--out PREFIX``: that prefix, as given; it never renders a tracked report.

NAME is the prefix of the results (``fix_cost`` for ``fix_cost.json`` and ``fix_cost.png``), or the file
name itself for a benchmark that writes one file (``mppic_damping.json``).

Examples
--------
>>> results_target("fix_cost", write_results=True).file(".json") == COMMITTED / "fix_cost.json"
True
>>> results_target("fix_cost").prefix == OUTPUT / "fix_cost"
True
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["COMMITTED", "OUTPUT", "Results", "add_output_options", "given_arguments", "results_of",
           "results_target"]

COMMITTED = Path(__file__).resolve().parent
OUTPUT = COMMITTED / "output"  # ignored by git (.gitignore)
WRITE_RESULTS = "--write-results"


@dataclass(frozen=True)
class Results:
    """Where one benchmark run writes.

    Attributes
    ----------
    prefix
        The results' path without their suffixes.
    committed
        True when the run replaces the committed results (``--write-results``): the only case in which
        it renders the tracked reports' blocks.
    """

    prefix: Path
    committed: bool

    def file(self, suffix: str) -> Path:
        """``prefix`` followed by ``suffix`` (``".json"``, ``"_curves.png"``, ``""``), its folder created."""
        path = Path(f"{self.prefix}{suffix}")
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def command(self, script: str, arguments: Sequence[str] = ()) -> str:
        """The command that writes these results, for their JSON (``bgkcfd.provenance``).

        ``--write-results`` is part of it when the results are the committed ones, so that the
        command recorded in a committed file makes that file. ``--out`` is left out: where the
        results go changes nothing in them, and the path would be one machine's.

        Parameters
        ----------
        script
            The benchmark's file name without ``.py``, e.g. ``fix_cost``.
        arguments
            The options that made the results, output options left out.
        """
        words = [f"python validation/benchmarks/{script}.py", *arguments]
        if self.committed:
            words.append(WRITE_RESULTS)
        return " ".join(w for w in words if w)


def results_target(name: str, *, write_results: bool = False, out: str | Path | None = None) -> Results:
    """Where a run writes: ``out`` if given, else the committed ``NAME`` with ``write_results``, else
    ``output/NAME``.

    Parameters
    ----------
    name
        Prefix (or file name) of the results, e.g. ``fix_cost`` or ``mppic_damping.json``.
    write_results
        Replace the committed results (``--write-results``).
    out
        An explicit prefix (``--out``); never the committed results' rendering, even when it names them.

    Raises
    ------
    ValueError
        For both ``write_results`` and ``out``, or a ``name`` that is not a bare file name.
    """
    if not name or Path(name).name != name:
        raise ValueError(f"name {name!r}: expected the bare prefix of the results, e.g. 'fix_cost'")
    if out is not None:
        if write_results:
            raise ValueError(f"--out {out} and {WRITE_RESULTS}: expected one of them ({WRITE_RESULTS} writes "
                             f"{COMMITTED / name})")
        return Results(Path(out), committed=False)
    return Results((COMMITTED if write_results else OUTPUT) / name, committed=write_results)


def add_output_options(parser: argparse.ArgumentParser, name: str, *, out: str = "prefix of the result files",
                       metavar: str = "PREFIX", renders: str | None = None) -> None:
    """Add ``--write-results`` and ``--out`` (one or the other) to a benchmark's parser.

    Parameters
    ----------
    parser
        The benchmark's parser.
    name
        Prefix (or file name) of its results, as for `results_target`.
    out, metavar
        What ``--out`` names, for its help, and its value's name there.
    renders
        The tracked report blocks a ``--write-results`` run renders, for its help (None: none).
    """
    files = name if Path(name).suffix else f"{name}*"
    group = parser.add_mutually_exclusive_group()
    group.add_argument(WRITE_RESULTS, action="store_true",
                       help=f"write the committed results, validation/benchmarks/{files}"
                            + (f", and render {renders}" if renders else "")
                            + f" (default: validation/benchmarks/output/{files}, ignored by git)")
    group.add_argument("--out", metavar=metavar,
                       help=f"{out}, written as given" + (" (nothing rendered)" if renders else ""))


def results_of(args: argparse.Namespace, name: str) -> Results:
    """`results_target` for the options that `add_output_options` added to a parsed command line."""
    return results_target(name, write_results=args.write_results, out=args.out)


def given_arguments(argv: Sequence[str]) -> list[str]:
    """A parsed command line's words without ``--write-results`` and ``--out PREFIX`` (or ``--out=PREFIX``,
    or their unambiguous abbreviations, which argparse takes), for `Results.command`."""
    words: list[str] = []
    skip_value = False
    for word in argv:
        if skip_value:
            skip_value = False
            continue
        option = word.split("=", 1)[0]
        if len(option) > 2 and WRITE_RESULTS.startswith(option):
            continue
        if len(option) > 2 and "--out".startswith(option):
            skip_value = "=" not in word
            continue
        words.append(word)
    return words
