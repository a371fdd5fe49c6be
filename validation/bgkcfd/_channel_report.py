"""validation/channel.md rendered from the results of cases/channel-injection, so that no number in the
report can drift from its JSON.

The report keeps its headings and the explanations that state no measured number; everything else sits
in blocks ``<!-- begin channel-NAME -->`` ... ``<!-- end channel-NAME -->`` that `render_channel_report`
rewrites from the results folder:

* per run, ``<grid>-case<N>.json`` (as `bgkcfd.cases.channel_injection.analyse` and ``run_one`` write
  it, with the provenance of `bgkcfd.provenance`), and the merged ``results.json``;
* the smoke runs of ``--quick`` in ``quick/``, if that folder holds any;
* the pictures the driver draws next to them (``velocity-<grid>.png`` ..., ``grids-case<N>.png``, the
  ``slice_picture`` each run names).

A key, file, picture or marker the report needs and the results lack is an error naming it; nothing is
filled in. Results files older than the provenance record have no commit: they render "not recorded".

Example
-------
>>> render_channel_report(RESULTS, REPORT)  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._profile_fits import observed_order
from ._report import (DASH, NOT_RECORDED, ROUND_OFF, _analysed_by, _command, _commit, _e, _f, _g, _link, _load,
                      _machine, _pc, _pct, _table, _tree, write_blocks)

REPORT = Path(__file__).resolve().parents[1] / "channel.md"
RESULTS = Path(__file__).resolve().parents[2] / "cases" / "channel-injection" / "results"

BLOCK_PREFIX = "channel-"
CLOSE_PACK = 0.58       # theta_cp,s of the scene (the fix's closepack, the packing model's alphaPacked)
NEAR, FAR = 0.10, 0.20  # distances from the inlet [m] of the "10 cm" and "20 cm" values of the grid tables
DOWNSTREAM = 0.40       # the cells from here to the outlet [m] show the u_rms left after the jet relaxed


class Run:
    """One results file ``<grid>-case<N>.json``; every access names the file and the key it missed.

    Parameters
    ----------
    path
        The results file.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.data: dict[str, Any] = json.loads(path.read_text())
        self.name = path.stem
        self.grid_name, _, number = self.name.partition("-case")
        if not number.isdigit():
            raise ValueError(f"{path}: file name {path.name!r}: expected '<grid>-case<N>.json'")
        if self.get("case", "number") != int(number):
            raise ValueError(f"{path}: case.number {self.get('case', 'number')!r}: expected {int(number)} "
                             "(the file's name)")
        self.number = int(number)

    def get(self, *keys: str) -> Any:
        """The value at ``keys`` (e.g. ``get("profiles", "u_eq", "mean")``); ValueError if absent."""
        value: Any = self.data
        for depth, key in enumerate(keys):
            if not isinstance(value, dict) or key not in value:
                raise ValueError(f"{self.path}: no key '{'.'.join(keys[:depth + 1])}' (the report needs "
                                 f"'{'.'.join(keys)}')")
            value = value[key]
        return value

    def number_at(self, *keys: str) -> float:
        """A number at ``keys``; ValueError if absent or not a number."""
        value = self.get(*keys)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{self.path}: '{'.'.join(keys)}' is {value!r}: expected a number")
        return float(value)

    @property
    def liquid(self) -> bool:
        """Whether the jet carries liquid (Cases 1-4) rather than dry particles (Case 5)."""
        return self.get("case", "injected") == "liquid"

    @property
    def x(self) -> list[float]:
        """Cell centres of the centreline column [m]."""
        return [float(v) for v in self.get("profiles", "x")]

    def mean(self, q: str) -> list[float | None]:
        """Time mean of profile ``q`` per centreline cell (None where undefined)."""
        return self._profile(q, "mean")

    def sem(self, q: str) -> list[float | None]:
        """Standard error of profile ``q`` per centreline cell (None where undefined)."""
        return self._profile(q, "sem")

    def _profile(self, q: str, key: str) -> list[float | None]:
        values = self.get("profiles", q, key)
        if len(values) != len(self.x):
            raise ValueError(f"{self.path}: profiles.{q}.{key} has {len(values)} values: expected one per cell "
                             f"of profiles.x ({len(self.x)})")
        return values

    def at(self, q: str, index: int) -> float | None:
        """Time mean of ``q`` in centreline cell ``index`` (negative: from the outlet)."""
        return self.mean(q)[index]

    def near(self, distance: float) -> int:
        """Index of the centreline cell whose centre is nearest ``distance`` [m] from the inlet."""
        return min(range(len(self.x)), key=lambda i: abs(self.x[i] - distance))

    def beyond(self, distance: float) -> list[int]:
        """Indices of the cells whose centre is at least ``distance`` [m] from the inlet."""
        return [i for i, x in enumerate(self.x) if x >= distance - 1e-12]

    def values(self, q: str, cells: Iterable[int]) -> list[float]:
        """Defined time means of ``q`` in ``cells``."""
        mean = self.mean(q)
        return [v for i in cells if (v := mean[i]) is not None]

    @property
    def velocity(self) -> str:
        """The profile that is the jet's velocity: ``u_liquid`` (liquid jets) or ``u_jet`` (solid)."""
        return str(self.get("jet_velocity_profile"))

    @property
    def cell_length(self) -> float:
        """Length of a cell along the flow [m] (spacing of the cell centres)."""
        x = self.x
        return (x[-1] - x[0]) / (len(x) - 1) if len(x) > 1 else 2 * x[0]

    @property
    def cell_volume(self) -> float:
        """Volume of a cell [m^3]: the feed's parcels per cell hold theta_p of it.

        N_p of a feed parcel is theta_p V / (V_p parcels per cell), so V = N_p V_p (parcels per cell) / theta_p.
        """
        return (self.number_at("setup", "parcel_count_bulk") * self.number_at("setup", "particle_volume")
                * self.number_at("grid", "parcels_per_cell") / self.number_at("case", "feed_fraction"))

    @property
    def nozzle_areas(self) -> float:
        """Cross-section of a cell across the flow, in nozzle areas."""
        return self.cell_volume / self.cell_length / self.number_at("setup", "nozzle_area")

    def cell_ordinal(self, distance: float) -> int:
        """1-based number of the cell from the inlet whose centre is ``distance``."""
        return self.near(distance) + 1

    @property
    def equilibrium(self) -> float | None:
        """Equilibrium distance [m] (None: not reached)."""
        value = self.get("equilibrium_distance")
        return None if value is None else float(value)

    @property
    def restarted(self) -> bool:
        """Whether the run was continued from a checkpoint (its recorded command has ``--restart``)."""
        return "--restart" in str(self.get("command")).split()


# ---------------------------------------------------------------------------------------------- loading


def load_runs(results_dir: Path) -> dict[str, Run]:
    """The runs of a results folder by name (``coarse-case1`` ...), checked against its ``results.json``.

    Raises
    ------
    ValueError
        No run files, a missing ``results.json``, or a run that the merged file holds differently or not
        at all.
    """
    files = sorted(results_dir.glob("*-case*.json"))
    if not files:
        raise ValueError(f"{results_dir}: no results files '<grid>-case<N>.json'")
    runs = {r.name: r for r in (Run(p) for p in files)}
    merged_path = results_dir / "results.json"
    if not merged_path.is_file():
        raise ValueError(f"{merged_path}: missing (the merged results of the runs in {results_dir})")
    merged = json.loads(merged_path.read_text()).get("runs")
    if not isinstance(merged, dict):
        raise ValueError(f"{merged_path}: no key 'runs'")
    for name, run in runs.items():
        if merged.get(name) != run.data:
            what = "does not hold" if name not in merged else "holds a different"
            raise ValueError(f"{merged_path}: {what} run '{name}' (expected that of {run.path.name})")
    return runs


def grid_runs(runs: dict[str, Run]) -> dict[str, list[Run]]:
    """Runs grouped by grid, grids from the fewest cells to the most, runs by case number.

    Raises
    ------
    ValueError
        When two runs of one grid were made with different grid parameters.
    """
    by_grid: dict[str, list[Run]] = {}
    for run in runs.values():
        by_grid.setdefault(run.grid_name, []).append(run)
    for name, members in by_grid.items():
        members.sort(key=lambda r: r.number)
        first = members[0]
        for other in members[1:]:
            for key in ("cells", "dem_dt", "interval", "parcels_per_cell", "jet_parcel_rate", "end",
                        "average_from", "jet_start"):
                if other.get("grid", key) != first.get("grid", key):
                    raise ValueError(f"{other.path}: grid.{key} {other.get('grid', key)!r} differs from "
                                     f"{first.get('grid', key)!r} of {first.path.name}: expected one set of grid "
                                     f"parameters per grid '{name}'")
    return dict(sorted(by_grid.items(), key=lambda kv: math.prod(kv[1][0].get("grid", "cells"))))


def _case_or_first(members: Sequence[Run], number: int) -> Run:
    """The run of Case ``number`` among ``members``, else the first."""
    return next((r for r in members if r.number == number), members[0])


def need(runs: dict[str, Run], name: str) -> Run:
    """The run ``name``; ValueError naming the file the report needs if it is missing."""
    if name not in runs:
        raise ValueError(f"no results file {name}.json among {', '.join(sorted(runs)) or 'none'}: the report "
                         f"needs run '{name}'")
    return runs[name]


# ----------------------------------------------------------------------------------------- formatting


def _share(value: float | None) -> str:
    """A share of the liquid: two decimals, or two digits below 0.1 (0.84, 0.021)."""
    return DASH if value is None else f"{value:.2f}" if value >= 0.1 else f"{value:.2g}"


def _cm(distance: float | None) -> str:
    """A distance [m] in cm, as few digits as a cell centre needs (7.5, 3.75, 2.8)."""
    return DASH if distance is None else f"{round(distance * 100, 4):g}"


def _signed_pct(value: float | None) -> str:
    """A relative change with its sign: +10 %, −3 %."""
    return DASH if value is None else f"{'+' if value >= 0 else '−'}{abs(100 * value):.0f} %"


def _pct_range(values: Sequence[float]) -> str:
    return f"{100 * min(values):.0f}–{100 * max(values):.0f} %" if values else DASH


def _steps(count: int, what: str) -> str:
    """``what`` (a verb phrase) said of ``count`` steps: "no step ..." or "3 steps ..."."""
    return f"no step {what}" if count == 0 else f"{count} step{'s' if count > 1 else ''} {what}"


def _grams(kg: float) -> str:
    return f"{kg * 1e3:.2f}"


def _range(values: Sequence[float], fmt: Callable[[float | None], str]) -> str:
    return f"{fmt(min(values))}–{fmt(max(values))}" if values else DASH


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def _change(a: float | None, b: float | None) -> float | None:
    """Relative change from a to b."""
    return None if a is None or b is None or a == 0 else (b - a) / a


def _wall(run: Run) -> str:
    seconds = run.get("wall_time")
    if not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        return NOT_RECORDED
    notes = [f"{seconds / 60:.0f} min"] if seconds >= 600 else []
    notes += ["CFD clock times of all its parts"] if run.restarted else []
    return f"{seconds:.0f} s" + (f" ({'; '.join(notes)})" if notes else "")


def _wall_rate(run: Run) -> str:
    """Wall time over simulated time of the whole run (start-up, mesh and analysis included)."""
    seconds = run.get("wall_time")
    if not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        return NOT_RECORDED
    return f"{seconds / run.number_at('grid', 'end'):.0f}"


def _coupling(run: Run) -> str:
    """Lock step or lagged by one window (runs older than the lag were lock step), and the kernel."""
    grid = run.get("grid")
    lag = grid.get("lag", 0) if isinstance(grid, dict) else 0
    kernel = grid.get("kernel", "divided") if isinstance(grid, dict) else "divided"
    return ("lock step" if not lag else f"lag {lag}") + f", {kernel}"


def _cases(numbers: Iterable[int]) -> str:
    """1, 2 and 5 / Case 1."""
    n = [str(k) for k in numbers]
    return n[0] if len(n) == 1 else ", ".join(n[:-1]) + " and " + n[-1]


def _cells(run: Run) -> str:
    return " × ".join(str(c) for c in run.get("grid", "cells"))


def _word(a: float | None, b: float | None, more: str, less: str, same: str = "the same as") -> str:
    """``more`` if a > b, ``less`` if a < b (after rounding to 3 digits), else ``same``."""
    if a is None or b is None:
        return "not comparable with"
    ra, rb = float(f"{a:.3g}"), float(f"{b:.3g}")
    return more if ra > rb else less if ra < rb else same


def _extreme(values: Sequence[float | None], pick: Callable[..., int]) -> int:
    """Index of the largest (``pick=max``) or smallest (``min``) defined value of a profile."""
    return pick((i for i, v in enumerate(values) if v is not None), key=lambda i: values[i])


# ----------------------------------------------------------------------------------------------- blocks


def block_runs(results_dir: Path, runs: dict[str, Run], quick: dict[str, Run]) -> str:
    """``channel-runs``: every run (command, grid, end, parcels, wall time), then every results file's
    provenance."""
    rows = []
    for sub, group in (("", runs), ("quick/", quick)):
        for run in sorted(group.values(), key=lambda r: (math.prod(r.get("grid", "cells")), r.grid_name,
                                                          r.number)):
            rows.append([f"`{sub}{run.path.name}`", f"Case {run.number}", f"{run.grid_name} ({_cells(run)})",
                         _command(run.data), f"{run.number_at('grid', 'end'):g}",
                         f"{int(run.number_at('parcels_final'))}", _coupling(run), _wall(run), _wall_rate(run)])
    lines = _table(["results file", "case", "grid (cells)", "command", "simulated [s]", "parcels at the end",
                    "coupling", "wall time", "wall s per simulated s"], rows)
    lines += ["", "Provenance of each results file (`commit`: the checkout that ran; older files did not "
              "record it):", ""]
    prov = []
    files = [(r.path.name, r.data) for r in runs.values()]
    files.append(("results.json", json.loads((results_dir / "results.json").read_text())))
    if quick:
        files += [(f"quick/{r.path.name}", r.data) for r in quick.values()]
        files.append(("quick/results.json", json.loads((results_dir / "quick" / "results.json").read_text())))
    for name, record in files:
        prov.append([f"`{name}`", _commit(record), _tree(record), _command(record), _machine(record),
                     _load(record), _analysed_by(record)])
    lines += _table(["results file", "commit", "tree", "command", "machine", "load average", "analysed again by"],
                    prov)
    return "\n".join(lines)


def block_grids(runs: dict[str, Run], quick: dict[str, Run]) -> str:
    """``channel-grids``: the parameters of each grid, from the runs made on it."""
    grids = {**grid_runs(runs), **(grid_runs(quick) if quick else {})}
    first = {name: _case_or_first(members, 1) for name, members in grids.items()}

    def row(label: str, value: Callable[[Run], str]) -> list[str]:
        return [label] + [value(r) for r in first.values()]

    def parcel_count(key: str) -> Callable[[Run], str]:
        return lambda r: f"{_g(r.number_at('setup', key), 2)} (Case {r.number})"

    times = lambda r: r.get("profiles", "times")  # noqa: E731
    rows = [
        row("cells", _cells),
        row("cell along the flow [cm] / cross-section [cm²] / nozzle areas in it (Case 1's nozzle)",
            lambda r: f"{_g(r.cell_length * 100)} / {_g(r.cell_volume / r.cell_length * 1e4)} / "
                      f"{_g(r.nozzle_areas)}"),
        row("DEM dt / coupling window = CFD dt [s]",
            lambda r: f"{_g(r.number_at('grid', 'dem_dt'))} / {_g(r.number_at('grid', 'cfd_dt'))}"),
        row("feed parcels per cell", lambda r: _g(r.number_at("grid", "parcels_per_cell"))),
        row("N_p of a feed parcel", parcel_count("parcel_count_bulk")),
        row("jet parcels per second", lambda r: _g(r.number_at("grid", "jet_parcel_rate"))),
        row("N_p of a jet parcel", parcel_count("parcel_count_jet")),
        row("jet from / end [s]", lambda r: f"{r.number_at('grid', 'jet_start'):g} / {r.number_at('grid', 'end'):g}"),
        row("averaged over [s] (snapshots)", lambda r: f"{times(r)[0]:g}–{times(r)[-1]:g} ({len(times(r))})"),
        row("volume-fraction kernel radius [cm]", lambda r: _g(r.number_at("grid", "smoothing_length") * 100)),
        row("cases run", lambda r: _cases(m.number for m in grids[r.grid_name])),
    ]
    lines = _table(["grid"] + [f"`{name}`" for name in first], rows)
    lines += ["", "N_p: real particles per parcel. The feed's N_p follows from the feed parcels per cell at the "
              "case's θ_p and radius, the jet's from the jet parcels per second at the case's mass flow. The "
              "smoke grid is the coarse one, run for a shorter time (`--quick`)."
              if "smoke" in first else "N_p: real particles per parcel."]
    return "\n".join(lines)


def _balance(run: Run) -> str:
    return _e(run.number_at("liquid_balance", "max_relative_error")) if run.liquid else "(no liquid)"


def _gas_force(r: Run) -> str:
    """The streamwise force on the gas of a run (mean ± std, lag-1 autocorrelation); runs analysed before the
    results recorded it say so."""
    if "gas_force" not in r.data:
        return "not recorded"
    return (f"{r.number_at('gas_force', 'mean_x'):.2f} ± {r.number_at('gas_force', 'std_x'):.2f} "
            f"({r.number_at('gas_force', 'lag1_autocorrelation'):+.2f})")


def block_invariants(runs: dict[str, Run], report: Path, results_dir: Path) -> str:
    """``channel-invariants``: per grid, the bookkeeping and monotonicity checks of every run."""
    lines: list[str] = []
    for grid, members in grid_runs(runs).items():
        def liquid(r: Run, text: Callable[[Run], str]) -> str:
            return text(r) if r.liquid else DASH

        def final(r: Run) -> str:
            f = [r.number_at("liquid_balance", "final", k) for k in ("injected", "in_domain", "left")]
            return " / ".join(_grams(v) for v in f)

        rows = [
            ["liquid injected − in domain − left, max over chunk ends / injected"]
            + [_balance(r) for r in members],
            [f"injected / in domain / left at {members[0].number_at('grid', 'end'):g} s [g]"]
            + [liquid(r, final) for r in members],
            ["jet mass flow measured (set) [kg/s]"]
            + [f"{r.number_at('jet_mass_flow_measured'):.4f} ({r.number_at('case', 'jet_mass_flow'):g})"
               for r in members],
            ["steps where \\|u_jet − u_eq\\| grows by > 3 s.e."]
            + [str(int(r.number_at("approach_to_u_eq", "violations"))) for r in members],
            ["steps where σ̂ grows by > 3 s.e."]
            + [liquid(r, lambda r: str(int(r.number_at("sigma_hat_decrease", "violations")))) for r in members],
            ["steps where the droplets' share of the liquid grows by > 3 s.e."]
            + [liquid(r, lambda r: str(int(r.number_at("jet_liquid_fraction_decrease", "violations"))))
               for r in members],
            ["u_eq of the harness − u_eq of the fix, max [m/s]"]
            + [_e(r.number_at("profiles", "u_eq_fix_max_error")) for r in members],
            ["parcels inserted − in the box − deleted past the outlet, max over chunk ends"]
            + [str(int(r.number_at("parcel_balance", "max_missing"))) if "parcel_balance" in r.data
               else "not counted" for r in members],
            [f"force of the parcels on the gas from {members[0].number_at('grid', 'average_from'):g} s, per CFD "
             "step: mean ± standard deviation [N] (lag-1 autocorrelation)"]
            + [_gas_force(r) for r in members],
        ]
        lines += [f"`{grid}` grid ({_cells(members[0])}):", ""]
        lines += _table([""] + [f"Case {r.number}" for r in members], rows)
        lines += ["", f"![history, {grid} grid]({_link(results_dir / f'history-{grid}.png', report)})", ""]
    lines.append("*Parcels and liquid in the DEM box over time; dotted: the jet starts, dashed: the averaging "
                 "starts.*")
    liquid_runs = [r for r in runs.values() if r.liquid]
    worst_balance = max(liquid_runs, key=lambda r: r.number_at("liquid_balance", "max_relative_error"))
    worst_ueq = max(runs.values(), key=lambda r: r.number_at("profiles", "u_eq_fix_max_error"))
    balance = worst_balance.number_at("liquid_balance", "max_relative_error")
    ueq = worst_ueq.number_at("profiles", "u_eq_fix_max_error")

    def verdict(value: float) -> str:
        return "round-off" if value < ROUND_OFF else f"more than round-off ({_e(ROUND_OFF, 0)})"

    lines += ["", f"Over all {len(runs)} runs the liquid balance is off by at most {_e(balance)} of the injected "
              f"liquid ({worst_balance.name}), {verdict(balance)}; the harness's u_eq and the fix's differ by at "
              f"most {_e(ueq)} m/s ({worst_ueq.name}), {verdict(ueq)}."]
    return "\n".join(lines)


def _profile_rows(members: Sequence[Run]) -> list[list[str]]:
    def liquid(text: Callable[[Run], str]) -> list[str]:
        return [text(r) if r.liquid else DASH for r in members]

    def first_last(q: str, fmt: Callable[[float | None], str]) -> Callable[[Run], str]:
        return lambda r: f"{fmt(r.at(q, 0))} → {fmt(r.at(q, -1))}"

    def theta(r: Run) -> str:
        mean = r.mean("theta_p")
        top = _extreme(mean, max)
        return f"{_f(mean[0])} / {_f(mean[top])} ({_cm(r.x[top])} cm) / {_f(mean[-1])}"

    def eq(r: Run) -> str:
        d = r.equilibrium
        return "not reached" if d is None else f"{_cm(d)} (cell {r.cell_ordinal(d)})"

    return [
        ["jet, r [µm], feed θ_p, U_jet [m/s]"]
        + [f"{r.get('case', 'injected')}, {r.number_at('case', 'radius') * 1e6:.0f}, "
           f"{r.number_at('case', 'feed_fraction'):g}, {r.number_at('case', 'jet_speed'):g}" for r in members],
        ["velocity equilibrium at [cm]"] + [eq(r) for r in members],
        [f"mean velocity of the jet's parcels (u_jet) in the first cell (x = {_cm(members[0].x[0])} cm) [m/s]"]
        + [_f(r.at("u_jet", 0)) for r in members],
        ["u_eq, u_rms in the first cell [m/s]"]
        + [f"{_f(r.at('u_eq', 0))}, {_f(r.at('u_rms', 0))}" for r in members],
        ["τ_coll first cell → outlet [s]"] + [first_last("tau_coll", _e)(r) for r in members],
        ["σ̂ first cell → outlet"] + liquid(first_last("sigma_hat", _e)),
        ["liquid on droplets, first cell → outlet"] + liquid(first_last("jet_liquid_fraction", _share)),
        ["θ_p on the axis: first cell / largest (where) / outlet"] + [theta(r) for r in members],
    ]


def block_profiles(runs: dict[str, Run], report: Path, results_dir: Path) -> str:
    """``channel-profiles``: per grid, the centreline figures and the table of every case."""
    lines: list[str] = []
    criterion = str(next(iter(runs.values())).get("equilibrium_criterion"))
    for grid, members in grid_runs(runs).items():
        lines += [f"### `{grid}` grid ({_cells(members[0])})", ""]
        lines.append(f"![velocities, {grid} grid]({_link(results_dir / f'velocity-{grid}.png', report)})")
        lines += ["", "*One panel per case: the jet's droplets' mean velocity (particles' in Case 5), the "
                  "film-weighted liquid velocity (liquid jets), u_eq (x) on the left axis; u_rms on the logarithmic "
                  "right axis. The velocity equilibrium as a cell-centre threshold "
                  f"({criterion}) is in the tables below, beside the fitted decay lengths.*", ""]
        pictures = [("tau", "tau_coll")]
        if any(r.liquid for r in members):
            pictures += [("sigma", "sigma_hat"), ("share", "jet_liquid")]
        lines += [f"![{alt}, {grid} grid]({_link(results_dir / f'{stem}-{grid}.png', report)})"
                  for alt, stem in pictures]
        lines += ["", "*τ_coll (Eq. 13, the fix's, averaged as 1/τ)"
                  + (", σ̂ (Eq. 62) and the share of the cell's liquid still on the droplets.*"
                     if len(pictures) > 1 else ".*"), ""]
        lines += _table([""] + [f"Case {r.number}" for r in members], _profile_rows(members))
        lines.append("")
    return "\n".join(lines).rstrip("\n")


def block_profile_findings(runs: dict[str, Run]) -> str:
    """``channel-profile-findings``: what the coarse-grid profiles show, with their numbers."""
    c = {n: need(runs, f"coarse-case{n}") for n in (1, 2, 3, 4, 5)}
    d = {n: c[n].equilibrium for n in c}
    cells = max(c[n].cell_ordinal(d[n]) for n in c if d[n] is not None)
    tau0 = {n: c[n].at("tau_coll", 0) for n in c}
    ueq_max = {n: max(c[n].values("u_eq", range(len(c[n].x)))) for n in (1, 4)}
    urms0 = {n: c[n].at("u_rms", 0) for n in c}
    out = []
    # velocity equilibrium
    reached = "in every case" if all(v is not None for v in d.values()) else "not in every case"
    out.append(
        f"* **Velocity equilibrium** is reached {reached}, within {cells} cells: {_cm(d[1])}, {_cm(d[4])} and "
        f"{_cm(d[5])} cm for the 50 µm particles at θ_p = {c[1].number_at('case', 'feed_fraction'):g} (Cases 1, 4 "
        f"and 5: liquid or solid, 5 or 10 m/s), {_cm(d[2])} cm for the 100 µm particles of Case 2 (τ_coll ∝ r_32 "
        f"and the drag time ∝ r², so the jet keeps its speed {_g(_ratio(d[2], d[1]), 2)} times as far as in Case 1), "
        f"{_cm(d[3])} cm in the dense feed of Case 3 (θ_p = {_f(c[3].at('theta_p', 0))} in the first cell, near "
        f"θ_cp = 0.58, where the factor θ_cp/(θ_cp − θ_p) shortens τ_coll: {_g(_ratio(tau0[1], tau0[3]), 2)} times "
        f"shorter than Case 1's in the first cell). The faster jet of Case 4 pulls u_eq of its cells up to "
        f"{_f(ueq_max[4])} m/s (Case 1: {_f(ueq_max[1])} m/s) and reaches equilibrium at {_cm(d[4])} cm against "
        f"Case 1's {_cm(d[1])} cm: its u_rms in the first cell is {_f(urms0[4])} against {_f(urms0[1])} m/s, so "
        f"its τ_coll is {_word(tau0[4], tau0[1], 'longer', 'shorter')} ({_e(tau0[4])} against {_e(tau0[1])} s).")
    if d[4] == d[1]:
        out[-1] = out[-1].replace(f"reaches equilibrium at {_cm(d[4])} cm against Case 1's {_cm(d[1])} cm",
                                  f"reaches equilibrium at the same distance as Case 1 ({_cm(d[1])} cm)")
    # sigma-hat freezes
    def fall(r: Run) -> tuple[float | None, float | None]:
        s = r.mean("sigma_hat")
        near = r.near(FAR)
        if s[0] is None or s[-1] is None or s[near] is None or s[0] == s[-1]:
            return None, None
        return s[0] / s[-1], (s[0] - s[near]) / (s[0] - s[-1])

    falls = {n: fall(c[n]) for n in (1, 2, 3, 4)}
    share = {n: c[n].at("jet_liquid_fraction", -1) for n in (1, 2, 3, 4)}
    far = c[3].beyond(FAR)
    out.append(
        "* **σ̂ decays while there are velocity fluctuations and then freezes.** As the paper notes for this "
        "model, once u_rms → 0 the collision time goes to infinity and the films stay out of equilibrium: from "
        f"the first cell to the outlet σ̂ falls by a factor {_g(falls[1][0], 2)} in Case 1, {_g(falls[2][0], 2)} in "
        f"Case 2 and {_g(falls[4][0], 2)} in Case 4, {_pct(falls[1][1])}, {_pct(falls[2][1])} and "
        f"{_pct(falls[4][1])} of that fall within the first {_cm(FAR)} cm, and the droplets still carry "
        f"{_pct(share[1])}, {_pct(share[2])} and {_pct(share[4])} of the liquid at the outlet. R = 4 makes "
        "velocities relax four times faster than films (K_t = K/4), so only a part of the liquid moves before "
        f"the fluctuations are gone; the faster jet (Case 4, u_rms {_f(urms0[4])} against {_f(urms0[1])} m/s in "
        f"the first cell) leaves {_word(share[4], share[1], 'more', 'less')} of its liquid on the droplets than "
        f"Case 1. In the dense Case 3 the liquid keeps spreading along the whole duct ({_pct(share[3], 1)} left on "
        f"the droplets at the outlet, σ̂ ÷ {_g(falls[3][0], 2)}) because u_rms does not vanish there: "
        f"{_range(c[3].values('u_rms', far), lambda v: _f(v, 3))} m/s in the cells beyond {_cm(FAR)} cm, where "
        f"u_eq itself wanders over {_range(c[3].values('u_eq', far), _f)} m/s and τ_coll stays at or below "
        f"{_e(max(c[3].values('tau_coll', range(len(c[3].x)))))} s.")
    # liquid vs solid
    u1, u5 = c[1].at("u_jet", 1), c[5].at("u_jet", 1)
    r1, r5 = c[1].at("u_rms", 1), c[5].at("u_rms", 1)
    lead = {"faster": "the dry jet keeps its speed a little longer",
            "slower": "the wet jet keeps its speed a little longer",
            "as fast as": "both jets keep their speed alike"}[_word(u5, u1, "faster", "slower", "as fast as")]
    out.append(
        f"* **Liquid vs solid (Case 1 vs 5):** {lead} ({_f(u5)} vs {_f(u1)} m/s for the jet's parcels in the "
        f"second cell, u_rms {_f(r5)} vs {_f(r1)} m/s): with liquid in a cell, K_u + K_t = (K_S + φ K_L)/(1 + φ) "
        "exceeds the dry K_S, so wet collisions are more efficient. "
        + (f"Both reach equilibrium at {_cm(d[1])} cm on this grid." if d[1] == d[5] else
           f"They reach equilibrium at {_cm(d[1])} and {_cm(d[5])} cm on this grid."))
    # sigma-hat level and the droplet count
    rate = c[1].number_at("setup", "parcel_rate_jet")
    residence = c[1].cell_length / c[1].at("u_jet", 0)
    n_p = c[1].number_at("setup", "parcel_count_jet")
    droplets = rate * residence * n_p
    heavier = (c[2].number_at("case", "radius") / c[1].number_at("case", "radius")) ** 3
    out.append(
        "* **σ̂'s level depends on the droplet count per cell**, not only on the state of the films: for a cell "
        "whose n droplets have not exchanged anything, Eq. 62 gives σ̂ ≈ (1/n)^(1/2). Estimate for the first "
        f"coarse cell of Case 1: {_g(rate)} jet parcels/s × {_g(residence * 1e3, 2)} ms residence (a "
        f"{_cm(c[1].cell_length)} cm cell at the jet parcels' {_f(c[1].at('u_jet', 0))} m/s) × N_p = {_g(n_p, 2)} ≈ "
        f"{_e(droplets)} droplets, (1/n)^(1/2) ≈ {_e(droplets ** -0.5)}; measured {_e(c[1].at('sigma_hat', 0))}. "
        f"Case 2's {_g(heavier, 2)} times heavier particles mean {_g(heavier, 2)} times fewer droplets for the "
        f"same liquid, hence a σ̂ about {_g(math.sqrt(heavier), 2)} times higher (measured "
        f"{_g(_ratio(c[2].at('sigma_hat', 0), c[1].at('sigma_hat', 0)), 2)}). The droplets' share of the liquid "
        "(last plot) measures how much liquid moved without depending on the droplet count.")
    return "\n".join(out)


SLICE_PANELS = {  # what a run's slice picture shows, by the panels its run records (none: speed alone)
    (): "coloured by speed",
    ("speed", "x-velocity less the feed speed"): "in two panels: coloured by speed (0 to the jet speed), and by the "
    "x-velocity less the feed speed on a scale set by the feed's parcels beyond 25 cm; marker area ∝ √(particles "
    "per parcel)",
}


def _slice_caption(r: Run) -> str:
    panels = tuple(r.data.get("slice_panels", ()))
    if panels not in SLICE_PANELS:
        raise ValueError(f"{r.path}: slice_panels {list(panels)!r}: expected one of {list(SLICE_PANELS)}")
    return SLICE_PANELS[panels]


def block_slices(runs: dict[str, Run], report: Path, results_dir: Path) -> str:
    """``channel-slices``: Case 1's slice on each grid, each picture at its own size, and a table linking every
    run's."""
    grids = grid_runs(runs)
    case1 = [r for members in grids.values() for r in members if r.number == 1]
    lines: list[str] = []
    for r in case1:
        lines += [f"![slice, {r.grid_name} grid, Case 1]({_link(results_dir / str(r.get('slice_picture')), report)})",
                  "", f"*Case 1 on the {r.grid_name} grid: the parcels of a thin slice through the jet axis "
                  f"(|z − 4.5 cm| < 2 mm) at t = {r.number_at('slice_time'):g} s, {int(r.number_at('slice_parcels'))} "
                  f"parcels, {_slice_caption(r)}.*", ""]
    rows = [[f"`{grid}`", f"Case {r.number}", f"{r.number_at('slice_time'):g} s",
             f"[{r.get('slice_picture')}]({_link(results_dir / str(r.get('slice_picture')), report)})",
             _slice_caption(r).split(":")[0]]
            for grid, members in grids.items() for r in members]
    lines += ["Every run's slice picture:", ""]
    lines += _table(["grid", "case", "time", "picture", "shows"], rows)
    return "\n".join(lines)


# the fitted decay lengths of the results' "decay" (channel_injection.analyse): key, what, and whether it
# applies to jets of droplets only
DECAY_MEASURES = (
    ("gap_cells", "decay length of u_jet − u_eq, fitted on the cells [cm]", False),
    ("gap_subcell", "decay length of u_jet − u_eq, fitted on quarter-cell slabs near the inlet [cm]", False),
    ("liquid_share_cells", "decay length of the droplets' share of the liquid to its level, on the cells [cm] "
     "(level)", True),
)


def _decay(r: Run, key: str) -> tuple[float, float | None, float | None] | None:
    """(lambda, its s.e., the plateau level or None) of a fitted decay length; None if not fitted."""
    fit = r.data.get("decay", {}).get(key)
    if not isinstance(fit, dict) or fit.get("lambda") is None:
        return None
    return float(fit["lambda"]), fit.get("lambda_sem"), fit.get("plateau")


def _decay_text(r: Run, key: str) -> str:
    if "decay" not in r.data:
        return "not in these results (run before the fits)"
    d = _decay(r, key)
    if d is None:
        return "not fitted (too few points above the noise)"
    lam, sem, level = d
    text = f"{_g(lam * 100)}" + (f" ± {_g(sem * 100, 1)}" if sem is not None else "")
    return text + (f" ({_f(level, 2)})" if level is not None else "")


def _order_rows(members: Sequence[Run]) -> list[list[str]]:
    """The observed order through the first three grids of each fitted decay length (and of two profile
    values), with the cell length along the flow as h."""
    three = list(members[:3])
    h = [r.cell_length for r in three]
    liquid = three[0].liquid
    measures: list[tuple[str, Callable[[Run], float | None]]] = [
        (what.split(" [cm]")[0], (lambda key: lambda r: None if _decay(r, key) is None else _decay(r, key)[0])(key))
        for key, what, only_liquid in DECAY_MEASURES if liquid or not only_liquid]
    measures.append((f"jet velocity on the centreline at {_cm(NEAR)} cm", lambda r: r.at(r.velocity, r.near(NEAR))))
    if liquid:
        measures.append(("liquid still on the droplets at the outlet", lambda r: r.at("jet_liquid_fraction", -1)))
    rows = []
    for what, value in measures:
        f = [value(r) for r in three]
        if any(v is None for v in f):
            rows.append([what, "not on every grid"])
            continue
        p = observed_order(h, [float(v) for v in f])  # type: ignore[arg-type]
        rows.append([what, "no monotone convergence" if p is None else _g(p, 2)])
    return rows


def _grid_rows(members: Sequence[Run]) -> list[list[str]]:
    liquid = members[0].liquid

    def val(q: str, i: Callable[[Run], int], fmt: Callable[[float | None], str]) -> Callable[[Run], str]:
        return lambda r: fmt(r.at(q, i(r)))

    first = lambda r: 0  # noqa: E731
    near = lambda r: r.near(NEAR)  # noqa: E731
    far = lambda r: r.near(FAR)  # noqa: E731
    last = lambda r: -1  # noqa: E731

    def joined(*parts: Callable[[Run], str]) -> Callable[[Run], str]:
        return lambda r: " / ".join(p(r) for p in parts)

    def sigma(r: Run) -> str:
        s, e = r.mean("sigma_hat"), r.sem("sigma_hat")
        low = _extreme(s, min)
        return (f"{_e(s[0])} / {_e(s[low])} ({_cm(r.x[low])} cm) / {_e(s[-1])} ± {_e(e[-1])}")

    def theta(r: Run) -> str:
        t = r.mean("theta_p")
        top = _extreme(t, max)
        return f"{_f(t[top], 3)} ({_cm(r.x[top])} cm) / {_f(t[-1], 3)}"

    def eq(r: Run) -> str:
        d = r.equilibrium
        return "not reached" if d is None else f"{_cm(d)} cm (cell {r.cell_ordinal(d)})"

    def parcels(r: Run) -> str:
        return f"{int(r.number_at('parcels_final'))} / {sum(r.values('parcels', range(len(r.x)))) / len(r.x):.0f}"

    kind = "liquid" if liquid else "jet-particle"
    rows: list[tuple[str, Callable[[Run], str]]] = [
        (f"{kind} velocity on the centreline, first cell / {_cm(NEAR)} cm / outlet [m/s]",
         joined(val(members[0].velocity, first, _f), val(members[0].velocity, near, _f),
                val(members[0].velocity, last, lambda v: _f(v, 3)))),
        ("u_eq, first cell / outlet [m/s]", joined(val("u_eq", first, _f), val("u_eq", last, lambda v: _f(v, 3)))),
        ("u_rms, first cell / outlet [m/s]", joined(val("u_rms", first, _f), val("u_rms", last, lambda v: _f(v, 4)))),
        ("equilibrium distance", eq),
        *[(what, (lambda key: lambda r: _decay_text(r, key))(key))
          for key, what, only_liquid in DECAY_MEASURES if liquid or not only_liquid],
        (f"τ_coll, first cell / {_cm(FAR)} cm / outlet [s]",
         joined(val("tau_coll", first, _e), val("tau_coll", far, _e), val("tau_coll", last, _e))),
    ]
    if liquid:
        rows += [
            ("σ̂, first cell / smallest (where) / outlet ± s.e.", sigma),
            ("liquid still on the droplets, first cell / outlet",
             joined(val("jet_liquid_fraction", first, _share), val("jet_liquid_fraction", last, _share))),
        ]
    rows += [("θ_p on the axis, largest (where) / outlet", theta)]
    if liquid:
        rows += [("liquid bookkeeping (largest relative error)", _balance),
                 ("σ̂ increases downstream / u_jet moves away from u_eq (violations)",
                  lambda r: f"{int(r.number_at('sigma_hat_decrease', 'violations'))} / "
                            f"{int(r.number_at('approach_to_u_eq', 'violations'))}")]
    else:
        rows += [("u_jet moves away from u_eq (violations)",
                  lambda r: str(int(r.number_at("approach_to_u_eq", "violations"))))]
    rows += [("parcels at the end / centreline parcels per cell (mean)", parcels), ("wall time", _wall)]
    return [[label] + [text(r) for r in members] for label, text in rows]


def block_grid_study(runs: dict[str, Run], report: Path, results_dir: Path) -> str:
    """``channel-grid-study``: every case that ran on more than one grid, one table per case."""
    grids = grid_runs(runs)
    lines = ["| grid | cells | cell along the flow [cm] | cross-section in nozzle areas (Case 1's nozzle) | cases |",
             "|---|---|---|---|---|"]
    for grid, members in grids.items():
        r = _case_or_first(members, 1)
        lines.append(f"| `{grid}` | {_cells(r)} | {_g(r.cell_length * 100)} | {_g(r.nozzle_areas)} | "
                     f"{_cases(m.number for m in members)} |")
    by_case: dict[int, list[Run]] = {}
    for members in grids.values():
        for r in members:
            by_case.setdefault(r.number, []).append(r)
    for number, members in sorted(by_case.items()):
        if len(members) < 2:
            continue
        c = members[0]
        lines += ["", f"Case {number} ({c.get('case', 'injected')} jet, r = {c.number_at('case', 'radius') * 1e6:.0f} "
                  f"µm, feed θ_p = {c.number_at('case', 'feed_fraction'):g}, U_jet = "
                  f"{c.number_at('case', 'jet_speed'):g} m/s; "
                  f"`{_link(results_dir / f'grids-case{number}.png', report).rsplit('/', 1)[-1]}`):", ""]
        lines += [f"![Case {number} on {len(members)} grids]({_link(results_dir / f'grids-case{number}.png', report)})",
                  ""]
        first = members[0]
        times = first.get("profiles", "times")
        lines += _table([f"Case {number}, time means {times[0]:g}–{times[-1]:g} s"] + [r.grid_name for r in members],
                        _grid_rows(members))
        if len(members) >= 3:
            lines += ["", f"Observed order p of Case {number}'s measures through the "
                      f"{', '.join(r.grid_name for r in members[:3])} grids (f = f0 + C h^p, h the cell length "
                      "along the flow):", ""]
            lines += _table(["measure", "observed order p"], _order_rows(members))
    lines += ["", f"(Values at the first cell, the cell whose centre is nearest {_cm(NEAR)} or {_cm(FAR)} cm and the "
              "last cell; the pictures have the whole profiles.)"]
    return "\n".join(lines)


def block_grid_findings(runs: dict[str, Run]) -> str:
    """``channel-grid-findings``: what the grid comparison shows, with its numbers."""
    co = {n: need(runs, f"coarse-case{n}") for n in (1, 2, 3, 4, 5)}
    pa = {n: need(runs, f"paper-case{n}") for n in (1, 2, 3, 4, 5)}
    fi = need(runs, "fine-case1")
    three = [co[1], pa[1], fi]
    out: list[str] = []

    def seq(rs: Sequence[Run], value: Callable[[Run], float | None], fmt: Callable[[float | None], str]) -> str:
        return " → ".join(fmt(value(r)) for r in rs)

    def rising(rs: Sequence[Run], value: Callable[[Run], float | None]) -> bool:
        v = [value(r) for r in rs]
        return all(a is not None and b is not None and b > a for a, b in zip(v, v[1:]))

    vel = lambda i: (lambda r: r.at(r.velocity, i))  # noqa: E731
    near = lambda q: (lambda r: r.at(q, r.near(NEAR)))  # noqa: E731
    out.append(f"Case 1 on the three grids ({' → '.join(r.grid_name for r in three)}):")
    out.append("")
    steps = [abs(b - a) for a, b in zip((vel(-1)(r) for r in three), (vel(-1)(r) for r in three[1:]))]
    converge = steps[1] < steps[0]
    share = lambda r: r.at("jet_liquid_fraction", -1)  # noqa: E731
    near_rising = all(rising(three, f) for f in (near(three[0].velocity), lambda r: r.at("u_eq", 0),
                                                  lambda r: r.at("u_rms", 0)))
    out.append(
        f"* **The far field {'converges' if converge else 'does not converge'}, the near field "
        f"{'does not yet' if near_rising else 'changes with the grid'}.** At the outlet the jet velocity moves "
        f"{seq(three, vel(-1), lambda v: _f(v, 3))} m/s (steps {_f(steps[0], 3)}, {_f(steps[1], 3)}) and the share "
        f"of the liquid still on the droplets {seq(three, share, _f)}: the {pa[1].grid_name} and fine grids differ "
        f"by {_g(abs(share(fi) - share(pa[1])), 2)} in how much liquid moved. Near the nozzle "
        f"{'every refinement raises the velocities' if near_rising else 'the velocities change with every refinement'}"
        f" (at {_cm(NEAR)} cm {seq(three, near(three[0].velocity), _f)} m/s; u_eq in the first cell "
        f"{seq(three, lambda r: r.at('u_eq', 0), _f)} m/s, u_rms {seq(three, lambda r: r.at('u_rms', 0), _f)} m/s): "
        f"a smaller first cell mixes the jet with less slow feed (a centreline cell's cross-section holds "
        f"{seq(three, lambda r: r.nozzle_areas, _g)} nozzle areas), and the jet's slowing is not "
        f"resolved in its first {_cm(NEAR)} cm on any of the grids.")
    out.append(
        f"* **The equilibrium distance** {seq(three, lambda r: r.equilibrium, _cm)} cm follows the cell size: it is "
        f"cell {', '.join(str(r.cell_ordinal(r.equilibrium)) for r in three if r.equilibrium is not None)} from "
        "the inlet on the three grids; at this criterion the jet and its cells' u_eq meet within a few cells, "
        "wherever those cells end.")
    sig0 = lambda r: r.at("sigma_hat", 0)  # noqa: E731
    sig1 = lambda r: r.at("sigma_hat", -1)  # noqa: E731
    ppc = lambda r: sum(r.values("parcels", range(len(r.x)))) / len(r.x)  # noqa: E731
    sigma_rises = rising(three, sig0) and rising(three, sig1)
    violations = sum(int(r.number_at("sigma_hat_decrease", "violations")) for r in three)
    out.append(
        f"* **σ̂ {'rises' if sigma_rises else 'does not rise throughout'} with refinement** (first cell "
        f"{seq(three, sig0, _e)}, outlet {seq(three, sig1, _e)}): the fine cells hold {_g(ppc(fi), 3)} parcels on "
        f"the axis against the paper grid's {_g(ppc(pa[1]), 3)} (mean over the column) and "
        f"{_word(ppc(fi), ppc(pa[1]), 'more', 'fewer', 'as many')} droplets, and σ̂ of unexchanged films scales as "
        "(droplets per cell)^−1/2 (above); on the three grids "
        f"{_steps(violations, 'of σ̂ downstream goes up by more than 3 standard errors')}. σ̂ is a per-cell "
        "statistic, not a grid-independent quantity; the droplets' liquid share is the measure of how much liquid "
        "moved.")
    out.append(
        f"* **Liquid bookkeeping** {_balance(fi)} on the fine grid"
        + (", through its restarts." if fi.restarted else "."))
    out += ["", "Cases 1, 2 and 5, coarse against paper grid:", ""]
    pair = lambda n: [co[n], pa[n]]  # noqa: E731

    def change(n: int, value: Callable[[Run], float | None]) -> str:
        return _signed_pct(_change(value(co[n]), value(pa[n])))

    out.append(
        f"* **The jet's own velocity** changes by {change(1, near(co[1].velocity))} at {_cm(NEAR)} cm "
        f"({seq(pair(1), near(co[1].velocity), _f)} m/s) and {change(1, vel(-1))} at the outlet "
        f"({seq(pair(1), vel(-1), lambda v: _f(v, 3))} m/s) in Case 1; Case 5: {change(5, near(co[5].velocity))} and "
        f"{change(5, vel(-1))}; Case 2, whose larger particles slow over a longer distance: "
        f"{change(2, near(co[2].velocity))} ({seq(pair(2), near(co[2].velocity), _f)} m/s) and {change(2, vel(-1))} "
        f"({seq(pair(2), vel(-1), lambda v: _f(v, 3))} m/s).")
    eqs = "; ".join(f"Case {n}: {seq(pair(n), lambda r: r.equilibrium, _cm)} cm, cells "
                    f"{' and '.join(str(r.cell_ordinal(r.equilibrium)) for r in pair(n) if r.equilibrium is not None)}"
                    for n in (1, 2, 5))
    out.append(
        f"* **u_eq near the nozzle changes by {_signed_pct(_change(co[1].at('u_eq', 0), pa[1].at('u_eq', 0)))}** "
        "in Case 1 "
        f"({seq(pair(1), lambda r: r.at('u_eq', 0), _f)} m/s): the first centreline cell of the coarse grid has "
        f"{_g(co[1].nozzle_areas)} nozzle areas of cross-section, that of the paper grid "
        f"{_g(pa[1].nozzle_areas)}, so the coarse cell mixes the jet with more slow feed. The equilibrium "
        f"distance ({eqs}) is resolved only to a cell at this criterion: it is a property of the cell size as much "
        "as of the jet.")
    ratio0 = {n: _ratio(sig0(pa[n]), sig0(co[n])) for n in (1, 2)}
    ratio1 = {n: _ratio(sig1(pa[n]), sig1(co[n])) for n in (1, 2)}
    larger = all(v is not None and v > 1 for v in [*ratio0.values(), *ratio1.values()])
    out.append(
        f"* **σ̂ is {'larger' if larger else 'not everywhere larger'} on the finer grid** at the first cell and at "
        f"the outlet (Case 1: {_g(ratio0[1], 2)}× and {_g(ratio1[1], 2)}×, Case 2: {_g(ratio0[2], 2)}× and "
        f"{_g(ratio1[2], 2)}×): fewer parcels of the feed share a cell with the jet's liquid, as expected from σ̂'s "
        "(parcels per cell)^−1/2 scaling at a given film state; on both grids "
        + _steps(sum(int(r.number_at("sigma_hat_decrease", "violations")) for n in (1, 2) for r in pair(n)),
                 "of σ̂ downstream goes up by more than 3 standard errors") + ".")
    tail = {n: [r.values("parcels", r.beyond(FAR)) for r in pair(n)] for n in (1, 5)}
    out.append(
        f"* **τ_coll at the outlet is {_word(pa[1].at('tau_coll', -1), co[1].at('tau_coll', -1), 'longer', 'shorter')} "
        f"on the paper grid** ({_e(pa[1].at('tau_coll', -1))} vs {_e(co[1].at('tau_coll', -1))} s; Case 5: "
        f"{_e(pa[5].at('tau_coll', -1))} vs {_e(co[5].at('tau_coll', -1))} s), with u_rms there "
        f"{_f(pa[1].at('u_rms', -1), 4)} vs {_f(co[1].at('u_rms', -1), 4)} m/s (Case 5: {_f(pa[5].at('u_rms', -1), 4)} "
        f"vs {_f(co[5].at('u_rms', -1), 4)} m/s) at {sum(tail[1][1]) / len(tail[1][1]):.0f} vs "
        f"{sum(tail[1][0]) / len(tail[1][0]):.0f} centreline parcels per cell beyond {_cm(FAR)} cm (Case 1).")
    # Case 4
    liquid = [n for n in (1, 2, 3, 4)]
    moves = {n: _change(near(co[n].velocity)(co[n]), near(pa[n].velocity)(pa[n])) for n in liquid}
    most = max(liquid, key=lambda n: abs(moves[n] or 0.0))
    out += ["", "Case 4 (the faster jet):", ""]
    out.append(
        f"* Of the liquid cases, Case {most} changes most from the coarse to the paper grid at {_cm(NEAR)} cm ("
        + ", ".join(f"Case {n}: {_signed_pct(moves[n])}" for n in liquid)
        + f"). Case 4: {seq(pair(4), near(co[4].velocity), _f)} m/s at {_cm(NEAR)} cm, u_eq of the first cell "
        f"{seq(pair(4), lambda r: r.at('u_eq', 0), _f)} m/s; by the outlet "
        f"{_pct(1 - share(pa[4]))} of its liquid has left the droplets on the paper grid against "
        f"{_pct(1 - share(co[4]))} on the coarse grid.")
    # Case 3
    c3, p3 = co[3], pa[3]
    jet_fraction = p3.number_at("setup", "jet_fraction")
    u_jet = p3.number_at("case", "jet_speed")
    slowed = p3.at(p3.velocity, -1)
    theta_c = c3.values("theta_p", range(len(c3.x)))
    tp = p3.mean("theta_p")
    top = _extreme(tp, max)
    out += ["", "Case 3 (the dense feed):", ""]
    out.append(
        (f"* **Case 3's jet piles up on the axis beyond close pack ({CLOSE_PACK:g}) on the paper grid.** "
         if tp[top] >= CLOSE_PACK else
         f"* **Case 3's axis stays below close pack ({CLOSE_PACK:g}) on the paper grid.** ")
        + "The jet adds its own mass flux (equal to "
        f"the feed's solids flux over the nozzle) to a feed at θ_p = {p3.number_at('case', 'feed_fraction'):g}; "
        f"slowed to {_f(slowed)} m/s (paper grid, outlet), its droplets would occupy θ ≈ {_g(jet_fraction, 2)} · "
        f"{u_jet:g} / {_f(slowed)} ≈ {_f(jet_fraction * u_jet / slowed)} on top of the feed if nothing spread them. "
        f"On the coarse grid (Case 3's nozzle: {_g(c3.nozzle_areas)} nozzle areas per cell cross-section) the axis "
        f"stays at θ_p {_range(theta_c, _f)}; on the paper grid ({_g(p3.nozzle_areas)} nozzle areas) θ_p reaches "
        f"**{_f(tp[top])} at {_cm(p3.x[top])} cm** (mean of the snapshots from "
        f"{p3.get('profiles', 'times')[0]:g} s), {_f(tp[-1])} at the outlet. "
        + ("These runs had the HarrisCrighton particle stress (`packingModel`, the driver's `PACKING`)."
           if p3.data["case"].get("packing") else
           "These runs had no particle normal stress (`packingModel none`; the fluidized bed uses "
           "`HarrisCrighton`)."))
    s, e = p3.mean("sigma_hat"), p3.sem("sigma_hat")
    low = _extreme(s, min)
    z = (s[-1] - s[low]) / math.sqrt(e[-1] ** 2 + e[low] ** 2)
    rises = s[-1] > s[low] and z > 1
    beyond = p3.beyond(FAR)
    flagged = int(p3.number_at("sigma_hat_decrease", "violations"))
    out.append(
        f"* **σ̂ in Case 3 {'does not keep falling' if rises else 'keeps falling'} on the paper grid:** it falls from "
        f"{_e(s[0])} to {_e(s[low])} (± {_e(e[low])}) at {_cm(p3.x[low])} cm and "
        f"{'then rises to' if s[-1] > s[low] else 'is'} {_e(s[-1])} (± {_e(e[-1])}) at the outlet, "
        f"{len(s) - 1 - low} steps on; the per-cell test of the harness (no step up by more than 3 standard "
        f"errors) flags {flagged or 'none'} of the steps: outlet against minimum is {_g(z, 2)} combined standard "
        f"errors. Beyond {_cm(FAR)} cm the droplets hold "
        f"{_pct_range(p3.values('jet_liquid_fraction', beyond))} of the liquid and u_rms is "
        f"{_range(p3.values('u_rms', beyond), lambda v: _f(v, 3))} m/s: σ̂ there measures how unevenly the feed "
        f"particles got the liquid. On the coarse grid σ̂ falls to {_e(c3.at('sigma_hat', -1))} at the outlet."
        + (" Why the spread grows again is not known." if rises else ""))
    return "\n".join(out)


def _axis(r: Run, *keys: str) -> Any:
    """A value of the run's ``axis_pattern``."""
    return r.get("axis_pattern", *keys)


def _axis_number(r: Run, *keys: str) -> float | None:
    """A number of the run's ``axis_pattern``, None where it records none."""
    value = _axis(r, *keys)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{r.path}: 'axis_pattern.{'.'.join(keys)}' is {value!r}: expected a number or null")
    return float(value)


def _mm(length: float | None) -> str:
    return DASH if length is None else f"{length * 1e3:.1f}"


def _fraction_rows(members: Sequence[Run]) -> list[list[str]]:
    """The two solid fractions in the far field of the axis, one row per run."""
    rows = []
    for r in members:
        p, c = ("far_field", "theta_p"), ("far_field", "theta_cfd")
        tau = _axis(r, "tau_packing")
        far = r.beyond(float(_axis_number(r, "from_x") or 0.0))
        tau_far = ([v for i in far if (v := tau["mean"][i]) is not None] if tau is not None else [])
        rows.append([f"`{r.grid_name}`", f"Case {r.number}", _f(_axis_number(r, *p, "far_mean")),
                     f"{_f(_axis_number(r, *p, 'largest', 'value'))} at {_cm(_axis_number(r, *p, 'largest', 'x'))} cm",
                     _f(_axis_number(r, *p, "largest_sample")), _pc(_axis_number(r, *p, "above_closepack")),
                     _f(_axis_number(r, *c, "far_mean")),
                     f"{_f(_axis_number(r, *c, 'largest', 'value'))} at {_cm(_axis_number(r, *c, 'largest', 'x'))} cm",
                     _f(_axis_number(r, *c, "largest_sample")), str(len(_axis(r, "theta_cfd", "times"))),
                     _range(tau_far, lambda v: _g(v, 3)) if tau_far else DASH])
    return rows


def _odd_even_cell(r: Run, what: str) -> str:
    amplitude, noise = _axis_number(r, "odd_even", what, "amplitude"), _axis_number(r, "odd_even", what, "noise")
    return f"{_f(amplitude, 3)} ({_f(noise, 3)})"


def block_axis_pattern(runs: dict[str, Run]) -> str:
    """``channel-axis-pattern``: the fix's theta_p and the CFD's thetaParcels on the axis, the odd-even amplitude
    of their time means per grid and case, and what makes it (``axis_pattern`` of each run)."""
    grids = grid_runs(runs)
    order = list(grids)
    numbers = sorted({r.number for r in runs.values()})
    by = {(r.grid_name, r.number): r for r in runs.values()}
    first = next(iter(runs.values()))
    from_x = float(_axis_number(first, "from_x") or 0.0)
    closepack = float(_axis_number(first, "closepack") or CLOSE_PACK)
    dense = [by[(g, n)] for n in (3, 4) for g in order if (g, n) in by]
    out = [f"Far field of the axis (centreline cells from {_cm(from_x)} cm to the outlet), time means from "
           f"{first.get('profiles', 'times')[0]:g} s: θ_p of the fix's snapshots against the CFD's θ (`thetaParcels`, "
           "at its writes), with the largest time mean (and its cell), the largest single value, the share of the "
           f"fix's cell samples above close pack ({closepack:g}) and the CFD's particle stress on the axis:", ""]
    out += _table(["grid", "case", "θ_p mean", "largest θ_p (time mean)", "largest θ_p (one snapshot)",
                   f"θ_p > {closepack:g}", "θ_CFD mean", "largest θ_CFD (time mean)", "largest θ_CFD (one write)",
                   "CFD writes", "τ_packing on the axis [Pa]"], _fraction_rows(dense))
    out += ["", f"Odd-even amplitude of the time-mean θ_p on the axis from {_cm(from_x)} cm "
            "(`axis_pattern.odd_even`: the mean of |θ_k − (θ_k−1 + θ_k+1)/2|; in brackets what the noise of the "
            "time mean alone would give):", ""]
    out += _table(["case", *[f"`{g}`" for g in order]],
                  [[f"Case {n}", *[_odd_even_cell(by[(g, n)], "theta_p") if (g, n) in by else DASH for g in order]]
                   for n in numbers])
    out += ["", "What makes it, per run: the odd-even amplitudes relative to their far-field means of θ_p and of "
            "u_eq (a pattern that stands still needs both alike), the CFD's θ, how far the axis structure moved "
            "from one snapshot to the next (speed, with the correlation at that shift and unshifted) against the "
            "parcels' speed u, and what the time mean keeps of the parcel positions at the wavelength u T "
            "(T: the snapshot interval) and at 2 dx (mean amplitude, in brackets its noise), and the range of the "
            "volume shares of the tenths of a cell (1: even):", ""]
    rows = []
    for g in order:
        for n in numbers:
            if (g, n) not in by:
                continue
            r = by[(g, n)]
            lt = ("layer_train",)
            rows.append([f"`{g}`", f"Case {n}", _pc(_axis_number(r, "odd_even", "theta_p", "relative")),
                         _pc(_axis_number(r, "odd_even", "u_eq", "relative")), _odd_even_cell(r, "theta_cfd"),
                         f"{_f(_axis_number(r, 'carried', 'speed'), 3)} ({_f(_axis_number(r, 'carried', 'correlation'))}; "
                         f"{_f(_axis_number(r, 'carried', 'correlation_unshifted'))})",
                         _f(_axis_number(r, "carried", "parcel_speed"), 3),
                         f"{_mm(_axis_number(r, *lt, 'carried', 'wavelength'))} / {_mm(_axis_number(r, *lt, 'two_cells', 'wavelength'))}",
                         f"{_f(_axis_number(r, *lt, 'carried', 'mean_amplitude'), 3)} ({_f(_axis_number(r, *lt, 'carried', 'noise'), 3)})",
                         f"{_f(_axis_number(r, *lt, 'two_cells', 'mean_amplitude'), 3)} ({_f(_axis_number(r, *lt, 'two_cells', 'noise'), 3)})",
                         _range([float(v) for v in _axis(r, "within_cell", "volume_share_range")], _f)])
    out += _table(["grid", "case", "θ_p odd-even / mean", "u_eq odd-even / mean", "θ_CFD odd-even",
                   "structure speed [m/s] (correlation; unshifted)", "u [m/s]", "u T / 2 dx [mm]",
                   "kept at u T", "kept at 2 dx", "volume share in a cell"], rows)
    # findings
    fine = [r for r in grids[order[-1]]]
    top = max(fine, key=lambda r: _axis_number(r, "odd_even", "theta_p", "amplitude") or 0.0)
    speeds = [(_axis_number(r, "carried", "speed") or 0.0) / (_axis_number(r, "carried", "parcel_speed") or 1.0)
              for r in runs.values()]
    corr = [_axis_number(r, "carried", "correlation") or 0.0 for r in runs.values()]
    still = [abs(_axis_number(r, "carried", "correlation_unshifted") or 0.0) for r in runs.values()]
    kept = [_axis_number(r, "layer_train", "carried", "mean_amplitude") or 0.0 for r in runs.values()]
    share = [_axis_number(r, "within_cell", "behind_share") for r in fine]
    cfd_top = max(_axis_number(r, "far_field", "theta_cfd", "largest_sample") or 0.0 for r in runs.values())
    p_top = max(_axis_number(r, "far_field", "theta_p", "largest_sample") or 0.0 for r in runs.values())
    shares = [v for r in runs.values() for v in _axis(r, "within_cell", "volume_share_range")]
    coarser = [(_axis_number(r, "layer_train", "carried", "wavelength") or 0.0) / r.cell_length
               for g in order[:-1] for r in grids[g]]
    out += ["", "What this shows:", ""]
    carried = all(0.8 < v < 1.2 for v in speeds) and all(c > u for c, u in zip(corr, still))
    out.append(
        f"* **The pattern {'does not stand still' if carried else 'does not move with the parcels in every run'}.** "
        f"The largest odd-even amplitude, {_f(_axis_number(top, 'odd_even', 'theta_p', 'amplitude'), 3)} "
        f"(`{top.grid_name}` Case {top.number}), is {_pc(_axis_number(top, 'odd_even', 'theta_p', 'relative'))} of "
        f"its θ_p while u_eq alternates by {_pc(_axis_number(top, 'odd_even', 'u_eq', 'relative'))}: with the parcels "
        "moving alike from cell to cell, an alternation of θ_p that stood still would need a flux across the flow "
        "that alternates as much. The structure on the axis moved between two snapshots at "
        f"{_pct_range(speeds)} of the parcels' speed in every run (correlation {_range(corr, _f)} at that shift, "
        f"at most {_f(max(still))} unshifted)" + (": it is carried with the parcels." if carried else "."))
    out.append(
        "* **The time mean of the snapshots keeps what moves a whole wavelength between two of them.** Of the "
        f"parcel positions it keeps {_range(kept, lambda v: _f(v, 3))} at the wavelength u T on the "
        f"{len(order)} grids. On the `{order[-1]}` grid, whose 2 dx is "
        f"{_mm(_axis_number(top, 'layer_train', 'two_cells', 'wavelength'))} mm, that component is a cell-to-cell "
        "alternation of the time mean where u T is near 2 dx: odd-even "
        + "; ".join(f"{_f(_axis_number(r, 'odd_even', 'theta_p', 'amplitude'), 3)} in Case {r.number} "
                    f"(u T = {_mm(_axis_number(r, 'layer_train', 'carried', 'wavelength'))} mm)"
                    for r in sorted(fine, key=lambda r: abs((_axis_number(r, 'layer_train', 'carried', 'wavelength')
                                                              or 0.0) - (_axis_number(r, 'layer_train', 'two_cells',
                                                                                      'wavelength') or 0.0))))
        + f". On the coarser grids u T is {_range(coarser, _f)} cells, and the cell averages it out. The growth "
        "with refinement is this match, not a structure the grid makes.")
    out.append(
        f"* **No pile-up at the faces.** The tenths of a cell hold {_range(shares, _f)} of an even share of the "
        f"parcel volume. On the `{order[-1]}` grid (lagged coupling) the fix counts "
        f"{_pct_range([v for v in share if v is not None])} of the axis volume in the cell behind the parcel's "
        "position (the cell of an older exchange), which shifts its cells but makes no alternation.")
    out.append(
        f"* **The CFD's θ {'never reaches' if cfd_top < closepack else 'reaches'} close pack ({closepack:g}) on the "
        f"axis:** its largest value in any write is {_f(cfd_top)}, "
        f"while single snapshots of the fix's θ_p reach {_f(p_top)}. The fix counts the few parcels of a cell by "
        "their centres, the kernel spreads each over its neighbours; the particle stress sees the CFD's θ.")
    return "\n".join(out)


def block_open_points(runs: dict[str, Run]) -> str:
    """``channel-open-points``: the points with numbers (parcels per cell, the u_rms floor)."""
    grids = grid_runs(runs)
    ppc = sorted({r.number_at("grid", "parcels_per_cell") for r in runs.values()})
    kernels = ", ".join(f"{_g(members[0].number_at('grid', 'smoothing_length') * 100)} cm ({grid})"
                        for grid, members in grids.items())
    lines = [f"* The runs here use {_g(ppc[0])}–{_g(ppc[-1])} feed parcels per cell and the smoothed "
             f"(`divided`) volume fraction of the case's `couplingProperties` on every grid (kernel radius "
             f"{kernels}), so the grids compare with one volume-fraction model."]
    floors = []
    for feed in sorted({r.number_at("case", "feed_fraction") for r in runs.values()}):
        for grid, members in grids.items():
            chosen = [r for r in members if r.number_at("case", "feed_fraction") == feed]
            values = [v for r in chosen for v in r.values("u_rms", r.beyond(DOWNSTREAM))]
            if values:
                floors.append(f"{_range(values, lambda v: _f(v, 3))} m/s at θ_p = {feed:g} on the {grid} grid "
                              f"(Cases {_cases(r.number for r in chosen)})" if len(chosen) > 1 else
                              f"{_range(values, lambda v: _f(v, 3))} m/s at θ_p = {feed:g} on the {grid} grid "
                              f"(Case {chosen[0].number})")
    lines.append(f"* The u_rms left on the centreline beyond {_cm(DOWNSTREAM)} cm, after the jet has relaxed, is "
                 + "; ".join(floors) + ". It sets the floor of u_rms and the ceiling of τ_coll in the plots; "
                 "`--grid noise` runs the Case 1 feed alone to measure where it comes from.")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- render


NOISE_FILE = "noise-floor.json"
NOISE_STATIONS = (0.05, 0.15, 0.25, 0.35, 0.45, 0.55)  # distances from the inlet of the noise table [m]
NOISE_FAR = 0.25        # the far field of the noise-floor comparison starts here [m]


FEED, JET = "feed", "jet"   # the feed-only runs (feed<N>...) and Case 1 with its jet (jet<N>-box)
BOX_SUFFIX = "-box"         # a parcels-per-cell series with the boxOverlap kernel: feed<N>-box, jet<N>-box


def _noise_runs(data: dict[str, Any]) -> tuple[list[tuple[str, dict[str, Any]]], list[tuple[str, dict[str, Any]]]]:
    """The feed's parcels-per-cell series (names feed<N>, by N) and its variants (feed<N>-<what>, not the box
    series) of noise-floor.json."""
    runs = data.get("runs")
    if not isinstance(runs, dict) or not runs:
        raise ValueError(f"{NOISE_FILE}: no 'runs'")
    feed = {n: r for n, r in runs.items() if n.startswith(FEED)}
    series = sorted(((n, r) for n, r in feed.items() if "-" not in n), key=lambda nr: nr[1]["parcels_per_cell"])
    return series, [(n, r) for n, r in feed.items() if "-" in n and not n.endswith(BOX_SUFFIX)]


def _box_runs(data: dict[str, Any], prefix: str = FEED) -> list[tuple[str, dict[str, Any]]]:
    """A parcels-per-cell series of noise-floor.json run with the boxOverlap kernel, by N: the feed's
    (``prefix`` feed) or Case 1's with its jet (jet)."""
    return sorted(((n, r) for n, r in data["runs"].items() if n.startswith(prefix) and n.endswith(BOX_SUFFIX)),
                  key=lambda nr: nr[1]["parcels_per_cell"])


def _nearest(x: Sequence[float], at: float) -> int:
    return min(range(len(x)), key=lambda i: abs(x[i] - at))


def _scaling(series: list[tuple[str, dict[str, Any]]], x: Sequence[float], stations: list[int], far: list[int],
             label: str, jet: bool = False) -> list[str]:
    """The log-log slope of u_rms against parcels per cell per station, and the far-field change of tau_coll
    between the two largest counts of a series; for a series with its jet (``jet``) also that of what the
    collisions set (FAR_FIELD_QUANTITIES)."""
    def prof(r: dict[str, Any], q: str) -> list[float | None]:
        return r["profiles"][q]["mean"]

    out: list[str] = []
    if len(series) < 2:
        return out
    ppc = np.log([r["parcels_per_cell"] for _, r in series])
    slopes = []
    for i in stations:
        u = [prof(r, "u_rms")[i] for _, r in series]
        if all(v is not None and v > 0 for v in u):
            slopes.append((x[i], float(np.polyfit(ppc, np.log(u), 1)[0])))
    out += ["", f"u_rms against the feed's parcels per cell N{label}, fitted as u_rms ∝ N^a per station: "
            + ", ".join(f"a = {a:.2f} at {_cm(xi)} cm" for xi, a in slopes)
            + " (a = −0.5: a spread made by the sampling noise of N parcels)."]
    (n1, r1), (n2, r2) = series[-2], series[-1]
    # relative to the larger count, as the parcels-per-cell table of speed-accuracy.md gives it
    tau = far_field_change(prof(r1, "tau_coll"), prof(r2, "tau_coll"), far)
    if tau is not None:
        out += ["", f"Far field (x ≥ {_cm(NOISE_FAR)} cm){label}: τ_coll at {r1['parcels_per_cell']:g} parcels per cell "
                f"differs from that at {r2['parcels_per_cell']:g} by {_pct(tau[0])} on average and "
                f"{_pct(tau[1])} at most (cells: {tau[2]})."]
    rows = []
    for q, name in FAR_FIELD_QUANTITIES if jet else ():
        if not all(q in r["profiles"] for r in (r1, r2)):
            continue   # a run analysed before the profile was kept
        change = far_field_change(prof(r1, q), prof(r2, q), far)
        if change is not None:
            rows.append([name, _pct(change[0], 1), _pct(change[1], 1), str(change[2])])
    if rows:
        out += ["", f"What the collisions set, in the same far field: the change from {r1['parcels_per_cell']:g} to "
                f"{r2['parcels_per_cell']:g} parcels per cell, relative to the latter:", ""]
        out += _table(["quantity on the axis", "mean change", "largest change", "cells"], rows)
    return out


# the jet's far-field quantities whose convergence with parcels per cell is set beside tau_coll's
FAR_FIELD_QUANTITIES = (("tau_coll", "τ_coll"), ("u_rms", "u_rms"),
                        ("jet_liquid_fraction", "the droplets' share of the liquid"), ("sigma_hat", "σ̂"),
                        ("film_mass", "liquid in the cell"), ("u_jet", "droplet velocity u_jet"),
                        ("u_eq", "u_eq"))


def far_field_change(coarse: Sequence[float | None], fine: Sequence[float | None],
                     cells: Sequence[int]) -> tuple[float, float, int] | None:
    """|coarse / fine - 1| over the given cells where both are finite and the finer is not 0: mean, largest and
    the number of cells; None if there is no such cell.

    >>> far_field_change([1.1, 2.0, None], [1.0, 2.0, 3.0], [0, 1, 2])
    (0.050000000000000044, 0.10000000000000009, 2)
    """
    changes = [abs(a / b - 1.0) for a, b in ((coarse[i], fine[i]) for i in cells)
               if a is not None and b and math.isfinite(a) and math.isfinite(b)]
    if not changes:
        return None
    return float(np.mean(changes)), float(max(changes)), len(changes)


def block_noise_floor(results_dir: Path, report: Path) -> str:
    """The feed alone at several parcels per cell (``--grid noise``): u_rms and tau_coll along the axis, their
    scaling with parcels per cell, how far the far field is from converged, and what makes the spread."""
    path = results_dir / NOISE_FILE
    if not path.is_file():
        return (f"No committed noise-floor results (`{NOISE_FILE}`); "
                "`bgkcfd run-case cases/channel-injection --grid noise --write-results` makes them.")
    data = json.loads(path.read_text())
    series, variants = _noise_runs(data)
    x = series[0][1]["x"]
    stations = [_nearest(x, s) for s in NOISE_STATIONS]
    far = [i for i, xi in enumerate(x) if xi >= NOISE_FAR]

    def prof(r: dict[str, Any], q: str) -> list[float | None]:
        return r["profiles"][q]["mean"]

    out = [f"Results `{NOISE_FILE}` (written at commit {_commit(data)}, tree {_tree(data)}; {_command(data)}; "
           f"{_machine(data)}; the commit that made each run is in the table); picture: "
           f"![noise floor]({_link(results_dir / 'noise-floor.png', report)})", ""]
    rows = []
    for name, r in series + variants:
        rows.append([f"`{name}`", f"{r['parcels_per_cell']:g}", f"{r['grid']['smoothing_length'] * 100:g} cm",
                     "exact cube overlap" if r["grid"].get("kernel") == "boxOverlap" else str(r["grid"].get("divisions", 3)),
                     "on" if r["grid"]["collision_rates"][0] > 1e-6 else "off",
                     *(f"{_e(prof(r, 'u_rms')[i])} / {_e(prof(r, 'tau_coll')[i])}" for i in stations),
                     f"{r['wall_time']:.0f} s" if isinstance(r.get("wall_time"), (int, float)) else NOT_RECORDED,
                     f"{_commit(r)}, load {_load(r)}"])
    out += _table(["run", "feed parcels per cell", "kernel radius", "kernel sub-cubes per axis", "collisions",
                   *(f"u_rms [m/s] / τ_coll [s] at {_cm(x[i])} cm" for i in stations), "wall time",
                   "made by commit"], rows)
    out += _scaling(series, x, stations, far, "")
    box = _box_runs(data)
    if box:
        out += ["", f"The same with the `boxOverlap` kernel (the exact overlap of a cube with the cells, weights "
                "continuous in the parcel's position; runs " + ", ".join(f"`{n}`" for n, _ in box) + "):", ""]
        out += _table(["run", "feed parcels per cell",
                       *(f"u_rms [m/s] / τ_coll [s] at {_cm(x[i])} cm" for i in stations), "wall time",
                       "made by commit"],
                      [[f"`{n}`", f"{r['parcels_per_cell']:g}",
                        *(f"{_e(prof(r, 'u_rms')[i])} / {_e(prof(r, 'tau_coll')[i])}" for i in stations),
                        f"{r['wall_time']:.0f} s" if isinstance(r.get("wall_time"), (int, float)) else NOT_RECORDED,
                        f"{_commit(r)}, load {_load(r)}"] for n, r in box])
        out += _scaling(box, x, stations, far, " (boxOverlap)")
    jet = _box_runs(data, JET)
    if jet:
        out += ["", "Case 1 with its jet, the same kernel, the jet's parcel rate in proportion to the feed's parcels "
                "per cell (runs " + ", ".join(f"`{n}`" for n, _ in jet) + "; time means from "
                f"{jet[0][1]['grid']['average_from']:g} s):", ""]
        out += _table(["run", "feed parcels per cell", "jet parcels per second",
                       *(f"u_rms [m/s] / τ_coll [s] at {_cm(x[i])} cm" for i in stations), "wall time",
                       "made by commit"],
                      [[f"`{n}`", f"{r['parcels_per_cell']:g}", f"{r['grid']['jet_parcel_rate']:g}",
                        *(f"{_e(prof(r, 'u_rms')[i])} / {_e(prof(r, 'tau_coll')[i])}" for i in stations),
                        f"{r['wall_time']:.0f} s" if isinstance(r.get("wall_time"), (int, float)) else NOT_RECORDED,
                        f"{_commit(r)}, load {_load(r)}"] for n, r in jet])
        out += _scaling(jet, x, stations, far, " (Case 1 with its jet, boxOverlap)", jet=True)
    # what makes the spread: parcels' and gas-seen x-variance, their growth along the duct
    base = series[0][1]
    i0, i1 = stations[0], stations[-1]
    pv, gv = base["spread"]["parcel_variance"]["x"], base["spread"]["gas_variance"]["x"]
    out += ["", f"What makes the spread (`{series[0][0]}`): the mass-weighted x-velocity variance of the parcels in a "
            f"cell grows from {_e(pv[i0])} to {_e(pv[i1])} m²/s² between {_cm(x[i0])} and {_cm(x[i1])} cm, that "
            f"of the gas velocity the same parcels see from {_e(gv[i0])} to {_e(gv[i1])} m²/s² (y and z: "
            f"{_e(base['spread']['parcel_variance']['y'][i1])}, {_e(base['spread']['parcel_variance']['z'][i1])} "
            f"for the parcels at {_cm(x[i1])} cm); the effective number of parcels of a cell, (Σw)²/Σw², is "
            f"{_f(base['spread']['n_eff'][i1], 1)} there."]
    n_eff = base["spread"]["n_eff"][i1]
    if n_eff and n_eff > 1:
        # E[s^2] = sigma^2 (1 - sum w^2 / (sum w)^2) for the mass-weighted variance of independent velocities
        out += ["", f"Is it the sampling bias of a few parcels? For independent parcel velocities the mass-weighted "
                f"variance of a cell is biased low by the factor 1 − 1/N_eff (N_eff = (Σw)²/Σw²); removing that bias "
                f"would raise u_rms by (N_eff/(N_eff − 1))^½ = {_f(math.sqrt(n_eff / (n_eff - 1)), 3)} at "
                f"{_cm(x[i1])} cm, and the bias falls as 1/N_eff, while the u_rms above falls as N^a: the floor is "
                "a spread of the parcels' velocities made by the gas they see, not a bias of its estimate, and no "
                "estimate of u_rms from the parcels of a cell can take it out: it is in their velocities."]
    spread = base["spread"]
    if "parcel_variance_about_linear_fit" in spread:
        far_pairs = [(t, lin, ne) for xi, t, lin, ne in zip(x, *(spread[k] for k in (
                     "parcel_variance_total", "parcel_variance_about_linear_fit", "n_eff")))
                     if xi >= NOISE_FAR and t and lin is not None and ne]
        if far_pairs:
            kept = float(np.mean([lin / t for t, lin, _ in far_pairs]))
            dof = float(np.mean([(ne - 4) / (ne - 1) for _, _, ne in far_pairs]))
            out += ["", f"Is it a velocity field resolved inside the cell? About a fit linear in position in each cell "
                    f"(weighted least squares, 4 coefficients per component) the far-field parcel variance keeps "
                    f"{_pct(kept)} of itself; independent velocities of N_eff parcels would keep about (N_eff − 4)/(N_eff − 1) = "
                    f"{_pct(dof)}."]
    for name, r in variants:
        ratio = [b / a for a, b in ((prof(base, "u_rms")[i], prof(r, "u_rms")[i]) for i in far) if a and b]
        if ratio:
            out += ["", f"`{name}` against `{series[0][0]}`: far-field u_rms × {_g(float(np.mean(ratio)), 2)} on "
                    f"average ({_g(min(ratio), 2)}–{_g(max(ratio), 2)})."]
    return "\n".join(out)


SPEED_ACCURACY = Path(__file__).resolve().parents[1] / "speed-accuracy.md"


def block_parcels_noise(results_dir: Path) -> str:
    """The parcels-per-cell knob in a coupled scene, for validation/speed-accuracy.md: wall time and
    far-field u_rms and tau_coll of the feed alone against parcels per cell, each against the largest count
    of its kernel (divided, and boxOverlap where it ran)."""
    path = results_dir / NOISE_FILE
    if not path.is_file():
        return f"No committed noise-floor results (`cases/channel-injection/results/{NOISE_FILE}`)."
    data = json.loads(path.read_text())
    series, _ = _noise_runs(data)
    x = series[0][1]["x"]
    far = [i for i, xi in enumerate(x) if xi >= NOISE_FAR]

    def far_mean(r: dict[str, Any], q: str) -> float:
        return float(np.mean([r["profiles"][q]["mean"][i] for i in far]))

    def worst(r: dict[str, Any], ref: dict[str, Any], q: str) -> float:
        return max(abs(r["profiles"][q]["mean"][i] / ref["profiles"][q]["mean"][i] - 1.0) for i in far)

    rows = []
    for kernel, runs in (("divided, 19 sub-points", series), ("boxOverlap", _box_runs(data)),
                         ("boxOverlap, Case 1 with its jet", _box_runs(data, JET))):
        if not runs:
            continue
        ref = runs[-1][1]
        rows += [[kernel, f"{r['parcels_per_cell']:g}", f"{r['wall_time']:.0f} s ({r['grid']['end']:g} s)",
                  _e(far_mean(r, "u_rms")),
                  _e(far_mean(r, "tau_coll")),
                  DASH if r is ref else f"{_pct(worst(r, ref, 'tau_coll'))} (vs {ref['parcels_per_cell']:g})",
                  DASH if r is ref else f"{_pct(worst(r, ref, 'u_rms'))} (vs {ref['parcels_per_cell']:g})"]
                 for _, r in runs]
    return "\n".join([
        f"Channel feed alone (and Case 1 with its jet where the row says so), paper mesh, x ≥ {_cm(NOISE_FAR)} cm (`cases/channel-injection/results/{NOISE_FILE}`, "
        f"written at commit {_commit(data)}; {_command(data)}; the wall times are of runs that shared the "
        "machine with other work):", "",
        *_table(["volume-fraction kernel", "feed parcels per cell", "wall time (simulated)",
                 "far-field u_rms [m/s]", "far-field τ_coll [s]", "largest τ_coll change vs the largest count",
                 "largest u_rms change vs the largest count"], rows)])


def render_blocks(results_dir: Path, report: Path) -> dict[str, str]:
    """Every block of the report, by name, rendered from ``results_dir`` (figure paths as seen from ``report``).

    Raises
    ------
    ValueError
        A results file, key or picture the report needs is missing.
    """
    runs = load_runs(results_dir)
    quick_dir = results_dir / "quick"
    quick = load_runs(quick_dir) if quick_dir.is_dir() and any(quick_dir.glob("*-case*.json")) else {}
    return {
        "channel-runs": block_runs(results_dir, runs, quick),
        "channel-grids": block_grids(runs, quick),
        "channel-invariants": block_invariants(runs, report, results_dir),
        "channel-profiles": block_profiles(runs, report, results_dir),
        "channel-profile-findings": block_profile_findings(runs),
        "channel-slices": block_slices(runs, report, results_dir),
        "channel-grid-study": block_grid_study(runs, report, results_dir),
        "channel-grid-findings": block_grid_findings(runs),
        "channel-axis-pattern": block_axis_pattern(runs),
        "channel-open-points": block_open_points(runs),
        "channel-noise-floor": block_noise_floor(results_dir, report),
    }


def render_channel_report(results_dir: Path, report: Path) -> None:
    """Rewrite every block of ``report`` (validation/channel.md) from the results in ``results_dir``.

    Everything is rendered and every marker checked before the report is written, so a missing key or
    marker leaves the report as it was.

    Parameters
    ----------
    results_dir
        A results folder of cases/channel-injection: ``<grid>-case<N>.json``, ``results.json``, the
        pictures, optionally ``quick/``.
    report
        The Markdown report holding the markers ``<!-- begin channel-NAME -->`` / ``<!-- end channel-NAME -->``.

    Raises
    ------
    ValueError
        A results file, key, picture or marker is missing, or the report holds a ``channel-`` block this
        renderer does not know.
    """
    results_dir, report = Path(results_dir), Path(report)
    if not report.is_file():
        raise ValueError(f"report {report}: no such file (expected the Markdown report with the channel- markers)")
    blocks = render_blocks(results_dir, report)
    write_blocks(report, blocks, BLOCK_PREFIX)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bgkcfd._channel_report [RESULTS_DIR [REPORT]]``: render the report (default: the committed
    results into validation/channel.md)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) > 2 or any(a.startswith("-") for a in args):
        print("usage: python -m bgkcfd._channel_report [RESULTS_DIR [REPORT]]", file=sys.stderr)
        return 2
    results_dir = Path(args[0]) if args else RESULTS
    report = Path(args[1]) if len(args) > 1 else REPORT
    render_channel_report(results_dir, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
