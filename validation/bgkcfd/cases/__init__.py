"""Drivers of the scenes in the repository's cases/ folder (one module per case).

Each driver module has ``CASE`` (a `bgkcfd.cases._common.CaseInfo`: what the
case shows, its variants, the files its folder needs, the options it takes),
``run(case_dir, ...)`` (its Python API) and ``run_case(case_dir, options)``
(the same run from the options of ``bgkcfd run-case``, a `RunOptions`).
"""

from __future__ import annotations

import importlib
from types import ModuleType

# folder name under cases/ -> driver module
BUILTIN: dict[str, str] = {
    "relaxation-box": "relaxation_box",
    "settling": "settling",
    "channel-injection": "channel_injection",
    "fluidized-bed": "fluidized_bed",
    "gas-fluidized-bed": "gas_fluidized_bed",
}


def driver(name: str) -> ModuleType:
    """The driver module of the built-in case ``name`` (a key of `BUILTIN`)."""
    return importlib.import_module(f"{__name__}.{BUILTIN[name]}")
