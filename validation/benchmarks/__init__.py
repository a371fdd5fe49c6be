"""The benchmarks of fix bgk/collision and of the coupling, importable as ``bgkcfd.benchmarks.<name>``.

Each module is also a script, run from the repository root::

    python validation/benchmarks/fix_cost.py --parcels 10000 --steps 50
    python validation/benchmarks/run_all.py --quick

``pyproject.toml`` maps this folder to the package ``bgkcfd.benchmarks``, so
that tests and other code import a benchmark's functions
(``from bgkcfd.benchmarks import coupling_interval``); results, commands and
the rules drawn from them are in ``validation/speed-accuracy.md``.
"""
