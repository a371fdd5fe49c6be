"""The benchmarks of fix bgk/collision and of the coupling, importable as ``bgkcfd.benchmarks.<name>``.

Each module is also a script, run from the repository root::

    python validation/benchmarks/fix_cost.py --parcels 10000 --steps 50   # into output/ (ignored by git)
    python validation/benchmarks/fix_cost.py --parcels 10000 100000 1000000 --steps 200 --repeat 3 --write-results
    python validation/benchmarks/run_all.py --quick

A benchmark writes into ``output/`` next to the scripts unless told otherwise:
``--write-results`` replaces the committed results beside them (and renders
the report blocks made from them), ``--out`` writes where it says; one
implementation of that choice, ``_outputs``, serves them all.

``pyproject.toml`` maps this folder to the package ``bgkcfd.benchmarks``, so
that tests and other code import a benchmark's functions
(``from bgkcfd.benchmarks import coupling_interval``); results, commands and
the rules drawn from them are in ``validation/speed-accuracy.md``.
"""
