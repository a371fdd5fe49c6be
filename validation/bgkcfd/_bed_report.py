"""validation/fluidized-bed.md rendered from the results of cases/fluidized-bed, so that no number in the
report can drift from its JSON.

The report keeps its headings and the explanations that state no measured number; everything else sits
in blocks ``<!-- begin bed-NAME -->`` ... ``<!-- end bed-NAME -->`` that `render_bed_report` rewrites
from the results folder:

* ``results.json`` (the ``coarse`` variant: start-up, L3 and L1), ``results-full.json`` (the paper's
  procedure; its start-up) and ``results-quick.json`` (the smoke variant), as
  `bgkcfd.cases.fluidized_bed.run` writes them;
* the pictures next to them (``fluidized-bed[-<variant>].png``, ``jet[-<variant>].png``, and
  ``jet-droplets[-<variant>].png`` where the results hold the droplet side views).

Files of an older layout are read as they are: the quick file keeps its start-up analysis at the top of
its variant, the full file its commit under ``run``. A key, file, picture or marker the report needs and
the results lack is an error naming it; nothing is filled in. The farthest-reach penetration
(``penetration_farthest``) and the droplet side views (``droplet_pictures``) came later: a file without
them renders "not measured in this results file" in their place.

Example
-------
>>> render_bed_report(RESULTS, REPORT)  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

# one formatting and one provenance rendering for the case reports
from ._profile_fits import observed_order
from ._report import (DASH, NOT_RECORDED, ROUND_OFF, _analysed_by, _command, _commit, _e, _f, _g, _link, _load,
                      _machine, _pct, _table, _tree, write_blocks)

REPORT = Path(__file__).resolve().parents[1] / "fluidized-bed.md"
RESULTS = Path(__file__).resolve().parents[2] / "cases" / "fluidized-bed" / "results"

BLOCK_PREFIX = "bed-"
FILES = {"coarse": "results.json", "full": "results-full.json", "quick": "results-quick.json"}
# the grid study of the jet: the coarse file and, once they ran, the two finer grids (optional files)
GRID_FILES = {"coarse": "results.json", "medium": "results-medium.json", "fine": "results-fine.json"}
GRID_SPAN = 4.0             # s of injection the grids are compared over (the finer grids inject this long)
GRID_MEASURES = (("moving", "liquid on the droplets moving with the jet (95 % quantile)"),
                 ("farthest_0.1", "farthest droplet still carrying liquid (film > 0.1)"),
                 ("quantile_0.1", "99 % quantile of those droplets' reach"))
GRID_WALL_SERIES = "farthest_0.1"   # the measure the column's wall bounds
PENETRATION_WINDOWS = 3     # equal spans of the injection after its first tenth, for the trend in time
# a snapshot's farthest droplet counts as at the opposite wall within this distance of it [m]: a quarter of
# the coarse grid's 2 cm cell (walls reflect the parcel centre, so no droplet passes the wall)
WALL_TOLERANCE = 5e-3
TESTS = ("L1", "L3")
CONTROLS = ("L3jet-L1gas", "L1jet-L3gas")   # each jet at the other test's gas velocity
NOT_MEASURED = "not measured in this results file"


class _Node(dict):  # type: ignore[type-arg]
    """A mapping of a results file whose missing key is a ValueError naming the file and the key's path."""

    def __init__(self, path: Path, keys: tuple[str, ...], data: dict[str, Any]) -> None:
        super().__init__(data)
        self.path, self.keys = path, keys

    def __getitem__(self, key: str) -> Any:
        if key not in self:
            raise ValueError(f"{self.path}: no key '{'.'.join((*self.keys, key))}' (the report needs it)")
        value = super().__getitem__(key)
        return _Node(self.path, (*self.keys, key), value) if isinstance(value, dict) else value


class Results:
    """One results file of cases/fluidized-bed; every access names the file and the key it missed.

    Parameters
    ----------
    path
        The results file.
    variant
        The variant it holds (``coarse``, ``full`` or ``quick``).
    """

    def __init__(self, path: Path, variant: str) -> None:
        self.path = path
        self.variant = variant
        self.data: dict[str, Any] = json.loads(path.read_text())
        self.get("variants", variant)

    def get(self, *keys: str) -> Any:
        """The value at ``keys`` (a mapping that names this file when a key under it is missing); ValueError if
        absent."""
        value: Any = self.data
        for depth, key in enumerate(keys):
            if not isinstance(value, dict) or key not in value:
                raise ValueError(f"{self.path}: no key '{'.'.join(keys[:depth + 1])}' (the report needs "
                                 f"'{'.'.join(keys)}')")
            value = value[key]
        return _Node(self.path, keys, value) if isinstance(value, dict) else value

    def number_at(self, *keys: str) -> float:
        """A number at ``keys``; ValueError if absent or not a number."""
        value = self.get(*keys)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{self.path}: '{'.'.join(keys)}' is {value!r}: expected a number")
        return float(value)

    def variant_value(self, *keys: str) -> Any:
        """The value at ``variants.<variant>.<keys>``."""
        return self.get("variants", self.variant, *keys)

    def variant_number(self, *keys: str) -> float:
        """The number at ``variants.<variant>.<keys>``."""
        return self.number_at("variants", self.variant, *keys)

    @property
    def startup_keys(self) -> tuple[str, ...]:
        """Where the start-up analysis sits: ``variants.<v>.startup``, or the variant itself (older files)."""
        variant = self.variant_value()
        if "startup" in variant:
            return ("startup",)
        if "dp_bed" in variant:
            return ()
        raise ValueError(f"{self.path}: no key 'variants.{self.variant}.startup' (the report needs the start-up "
                         "analysis)")

    def startup_value(self, *keys: str) -> Any:
        """The value at ``keys`` of the start-up analysis."""
        return self.variant_value(*self.startup_keys, *keys)

    def startup_number(self, *keys: str) -> float:
        """The number at ``keys`` of the start-up analysis."""
        return self.variant_number(*self.startup_keys, *keys)

    @property
    def startup_end(self) -> float:
        """End of the start-up [s] (``settings.startup``; ``settings.end`` in older files)."""
        settings = self.variant_value("settings")
        key = "startup" if "startup" in settings else "end"
        return self.variant_number("settings", key)

    @property
    def u0_startup(self) -> float:
        """Gas velocity of the start-up [m/s] (``gas.u0_startup``; ``gas.u0`` in older files)."""
        return self.number_at("gas", "u0_startup" if "u0_startup" in self.get("gas") else "u0")

    @property
    def tests(self) -> list[str]:
        """The injection tests this file holds, in the order of TESTS."""
        return [t for t in TESTS if t in self.variant_value()]

    @property
    def all_tests(self) -> list[str]:
        """The paper's tests and the controlled ones this file holds, in the order of TESTS and CONTROLS."""
        return [t for t in (*TESTS, *CONTROLS) if t in self.variant_value()]

    @property
    def weight(self) -> float:
        """Buoyant weight of the bed per area [Pa]."""
        return self.number_at("weight_per_area")

    def provenance(self) -> dict[str, Any]:
        """The file's provenance fields, with those an older layout keeps under ``run``."""
        run = self.data.get("run") if isinstance(self.data.get("run"), dict) else {}
        return {**self.data, **{k: run[k] for k in ("commit", "dirty", "analysed_by") if k in run}}


def load(results_dir: Path) -> dict[str, Results]:
    """The results files of a results folder by variant; ValueError naming a missing one."""
    out = {}
    for variant, name in FILES.items():
        path = results_dir / name
        if not path.is_file():
            raise ValueError(f"{path}: missing (the report renders the {variant} variant from it)")
        out[variant] = Results(path, variant)
    return out


def picture(results_dir: Path, stem: str, variant: str) -> Path:
    """The driver's picture name of a variant: ``stem.png`` for coarse, ``stem-<variant>.png`` else."""
    return results_dir / (f"{stem}.png" if variant == "coarse" else f"{stem}-{variant}.png")


def _cells(r: Results) -> str:
    return " × ".join(str(c) for c in r.variant_value("settings", "cells"))


def _cm(metres: float | None, decimals: int = 1) -> str:
    return DASH if metres is None else f"{metres * 100:.{decimals}f}"


def _wall(seconds: Any) -> str:
    if not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        return NOT_RECORDED
    return f"{seconds:.0f} s" + (f" ({seconds / 60:.0f} min)" if seconds >= 600 else "")


def _spct(value: float) -> str:
    """A share or change of the weight with its sign and one decimal: −1.8 %, +4.3 %."""
    return f"{'+' if value >= 0 else '−'}{abs(100 * value):.1f} %"


def _stats(stats: dict[str, Any]) -> tuple[float, float, float]:
    return float(stats["mean"]), float(stats["sem"]), float(stats["std"])


# ----------------------------------------------------------------------------------------------- blocks


def _packing(r: Results) -> str:
    """The particle stress a results file was made with: pSolid and eps of HarrisCrighton."""
    pk = r.get("packing")
    return f"{pk['model']}, pSolid {float(pk['pSolid']):g} Pa, eps {float(pk['eps']):g}"


def block_runs(files: dict[str, Results]) -> str:
    """``bed-runs``: per results file its variant, stages and wall times, then its provenance."""
    rows = []
    for variant, r in files.items():
        walls = r.variant_value("wall_time")
        stages = [f"start-up 0–{r.startup_end:g} s at {_g(r.u0_startup * 100, 2)} cm/s"]
        for test in r.all_tests:
            u0 = r.number_at("tests", test, "u0")
            stages.append(f"{test}: {_g(u0 * 100, 2)} cm/s, injecting {r.variant_number(test, 'injection_start'):g}–"
                          f"{r.variant_number(test, 'injection_end'):g} s")
        if isinstance(walls, dict):
            wall = "; ".join(f"{'start-up' if k == 'startup' else k} {_wall(walls[k])}" for k in walls)
        else:
            wall = f"start-up {_wall(walls)}"
        rows.append([f"`{r.path.name}`", f"`{variant}`", _cells(r), str(int(r.variant_number("layout", "parcels"))),
                     _packing(r), "; ".join(stages), wall])
    lines = _table(["results file", "variant", "cells", "bed parcels", "packing stress", "stages", "wall time"], rows)
    lines += ["", "Provenance of each results file (`commit`: the checkout that ran; older files did not record "
              "it):", ""]
    prov = [[f"`{r.path.name}`", _commit(p), _tree(p), _command(p), _machine(p), _load(p), _analysed_by(p)]
            for r in files.values() for p in [r.provenance()]]
    lines += _table(["results file", "commit", "tree", "command", "machine", "load average", "analysed again by"],
                    prov)
    stopped = [(r, r.get("run", "stopped")) for r in files.values() if isinstance(r.data.get("run"), dict)
               and "stopped" in r.data["run"]]
    for r, text in stopped:
        lines += ["", f"`{r.path.name}` records where its run stopped: \"{text}\"."]
    return "\n".join(lines)


def block_procedure(files: dict[str, Results]) -> str:
    """``bed-procedure``: how the coarse variant shortens the paper's procedure (the full variant)."""
    coarse, full = files["coarse"], files["full"]
    u1 = coarse.number_at("tests", "L1", "u0")
    inject = (coarse.variant_number("settings", "inject"), full.variant_number("settings", "inject"))
    delay = (coarse.variant_number("settings", "l1_delay"), full.variant_number("settings", "l1_delay"))
    return (f"The coarse variant shortens the paper's procedure (the `full` variant): a {coarse.startup_end:g} s "
            f"start-up instead of {full.startup_end:g} s and {delay[0]:g} s instead of {delay[1]:g} s of L1 at "
            f"{_g(u1 * 100, 2)} cm/s before injection; "
            + (f"both inject for {inject[0]:g} s." if inject[0] == inject[1] else
               f"it injects for {inject[0]:g} s, `full` for {inject[1]:g} s."))


def _height_rise(r: Results) -> tuple[float, float, float]:
    """Bed height (first surface threshold) one second before the end of the start-up, at its end, and the end."""
    t = r.startup_value("series", "t_alpha")
    key = f"height_theta_{r.startup_value('bed_height', 'theta_0.15', 'threshold'):g}"
    h = r.startup_value("series", key)
    end = float(t[-1])
    before = min(range(len(t)), key=lambda i: abs(t[i] - (end - 1.0)))
    return float(h[before]), float(h[-1]), end


def block_startup(files: dict[str, Results], report: Path, results_dir: Path) -> str:
    """``bed-startup``: the start-up figure of every variant and one table of the bed before injection."""
    lines = []
    for variant, r in files.items():
        lines.append(f"![start-up, {variant}]({_link(picture(results_dir, 'fluidized-bed', variant), report)})")
    coarse = files["coarse"]
    thresholds = sorted((float(b["threshold"]) for b in coarse.startup_value("bed_height").values()), reverse=True)
    lines += ["", f"*Start-up at U0 = {_g(coarse.u0_startup * 100, 2)} cm/s from a warm start "
              f"at θ = {_f(coarse.variant_number('layout', 'theta_fill'), 3)} (coarse and full; "
              f"{_f(files['quick'].variant_number('layout', 'theta_fill'), 3)} quick), from the top: "
              + ", ".join(f"`{v}`" for v in files)
              + ": bed pressure drop, bed surface (height where the layer solid fraction falls below "
              + " or ".join(f"{t:g}" for t in thresholds)
              + "), time-mean solid-fraction profile from the start of the averaging (dashed line).*", ""]

    def span(r: Results) -> str:
        return f"{r.variant_number('settings', 'average_from'):g}–{r.startup_end:g} s"

    def dp(r: Results) -> str:
        mean, sem, std = _stats(r.startup_value("dp_bed"))
        return (f"{mean:.1f} Pa, **{_spct(r.startup_number('dp_bed_over_weight') - 1)}** (sem {sem:.1f} Pa, std "
                f"{std:.0f} Pa)")

    def forces(r: Results) -> str:
        wall, packing = r.startup_number("wall_force_z_over_weight"), r.startup_number("packing_force_z_over_weight")
        total = r.startup_number("dp_bed_over_weight") + wall + packing
        return f"{_spct(wall)} / {_spct(packing)} (ΔP + these = {_pct(total, 1)} of the weight)"

    def height(r: Results) -> str:
        b = r.startup_value("bed_height")
        first, second = (b[f"theta_{t:g}"] for t in thresholds)
        before, end, t_end = _height_rise(r)
        return (f"**{_cm(first['mean'])} cm** ({_cm(second['mean'])} cm); at {round(t_end, 3):g} s {_cm(end)} cm, "
                f"{_cm(before)} cm a second before")

    def max_theta(r: Results) -> str:
        m = r.startup_value("max_cell_theta")
        first = m["first_exceeding_alpha_packed"]
        return (f"{_f(m['averaging_window'], 3)} ({_f(m['whole_run'], 3)} over the whole run); "
                + ("never above alphaPacked" if first is None else f"above alphaPacked from {first:.2f} s"))

    def bed_cells(r: Results) -> str:
        c = r.startup_value("bed_cells")
        return (f"{_f(c['theta_mean'], 3)}, {_f(c['theta_std'], 3)}, {_f(c['theta_min'], 3)}, "
                f"{_pct(c['fraction_below_0.2'], 2)}")

    def clean(r: Results) -> str:
        lost = int(r.variant_number("layout", "parcels")) - int(r.startup_number("parcels_end"))
        outside = int(r.startup_number("outside_mesh_max"))
        finite = bool(r.startup_value("finite"))
        if lost == 0 and outside == 0 and finite:
            return "none"
        return f"{lost} / {outside} / {'none' if finite else 'some'}"

    rows = [
        ("averaged over", span),
        (f"bed ΔP vs buoyant weight per area ({coarse.weight:.1f} Pa)", dp),
        ("floor (walls) / packing force, per weight", forces),
        ("bed height above the distributor, θ = " + " (".join(f"{t:g}" for t in thresholds) + ")", height),
        ("Wen–Yu homogeneous estimate",
         lambda r: f"{_cm(r.number_at('homogeneous_bed_height'))} cm "
                   f"(ε = {_f(r.number_at('homogeneous_voidage_wen_yu'), 3)})"),
        (f"largest cell θ (CFD, every exchange; alphaPacked {coarse.number_at('packing', 'alphaPacked'):g})",
         max_theta),
        ("parcels with a capped packing acceleration, mean per exchange",
         lambda r: _g(r.startup_number("packing_capped_parcels_mean"), 3)),
        ("cell θ in the bed layers: mean, std, min, share below 0.2", bed_cells),
        ("parcels lost / outside the mesh / non-finite values", clean),
    ]
    lines += _table(["quantity (time means over the averaging span)"] + [f"`{v}`" for v in files],
                    [[label] + [text(r) for r in files.values()] for label, text in rows])
    full = files["full"]
    q = full.startup_value("quasi_steady")
    windows = q["windows"]
    lines += ["", f"`full`, over its averaging span in {len(windows)} windows (`quasi_steady`):", ""]
    lines += _table(["window [s]", "ΔP / weight, mean", "ΔP / weight, std", "bed height [cm]"],
                    [[f"{w['from']:.0f}–{w['to']:.0f}", _f(w["dp_over_weight_mean"], 2), _f(w["dp_over_weight_std"], 2),
                      _cm(w["height_mean"])] for w in windows])
    lines += ["", f"Trends over the span: ΔP / weight {_e(q['dp_trend']['slope_per_s'])} ± "
              f"{_e(q['dp_trend']['stderr_per_s'])} per s, bed height {_e(q['height_trend']['slope_per_s'] * 100)} ± "
              f"{_e(q['height_trend']['stderr_per_s'] * 100)} cm/s; dominant frequency of ΔP "
              f"{_g(q['dp_dominant_frequency_hz'], 3)} Hz."]
    return "\n".join(lines)


def block_startup_findings(files: dict[str, Results]) -> str:
    """``bed-startup-findings``: what the start-ups show, with their numbers."""
    coarse, full = files["coarse"], files["full"]
    error = coarse.startup_number("dp_bed_over_weight") - 1
    wall = coarse.startup_number("wall_force_z_over_weight")
    packing = coarse.startup_number("packing_force_z_over_weight")
    h = coarse.startup_number("bed_height", "theta_0.15", "mean")
    hom = coarse.number_at("homogeneous_bed_height")
    before, end, t_end = _height_rise(coarse)
    cells = coarse.startup_value("bed_cells")
    cell_size = coarse.number_at("column", "width") / coarse.variant_value("settings", "cells")[0]
    carries = abs(error) < 0.05
    out = [
        f"* **`coarse`:** the bed {'carries' if carries else 'does not carry'} its weight (ΔP "
        f"{_spct(error)} of it; the walls {_spct(wall)} and the packing stress {_spct(packing)}) "
        f"and is {_cm(h)} cm high against {_cm(hom)} cm of the homogeneous Wen–Yu estimate. It is not yet steady "
        f"where its start-up ends: the surface moved {_cm(before)} → {_cm(end)} cm over the last second (to "
        f"{round(t_end, 3):g} s). It hardly bubbles on {_g(cell_size * 100, 2)} cm cells: the cell solid fraction "
        "in the bed "
        f"has a standard deviation of {_f(cells['theta_std'], 3)} and falls below 0.2 in "
        f"{_pct(cells['fraction_below_0.2'], 2)} of the cell samples. FCC is Geldart A; that a grid this coarse "
        "with Wen–Yu drag resolves little bubbling is expected.",
    ]
    m = full.startup_value("max_cell_theta")
    mean, _, std = _stats(full.startup_value("dp_bed"))
    first = m["first_exceeding_alpha_packed"]
    held = abs(full.startup_number("dp_bed_over_weight") - 1) < 0.05
    out.append(
        f"* **`full` ({full.startup_end:g} s, the paper's start-up) "
        f"{'does not carry its weight' if not held else 'carries its weight' + ('' if first is None else ', with cells past close pack')}:** the largest "
        "cell solid fraction "
        + ("never passes alphaPacked" if first is None else
           f"passes alphaPacked ({full.number_at('packing', 'alphaPacked'):g}) at {first:.2f} s")
        + f" and reaches {_f(m['whole_run'], 2)}; over {full.variant_number('settings', 'average_from'):g}–"
        f"{full.startup_end:g} s ΔP averages {_pct(full.startup_number('dp_bed_over_weight'))} of the weight with a "
        f"standard deviation of {std / full.weight:.1f} weights, the walls carry "
        f"{_pct(full.startup_number('wall_force_z_over_weight'), 1)} of it and the packing force "
        f"{_spct(full.startup_number('packing_force_z_over_weight'))}, and on average "
        f"{_g(full.startup_number('packing_capped_parcels_mean'), 3)} parcels per exchange have their packing "
        "acceleration capped; its results hold " + _stages(full) + ".")
    quick = files["quick"]
    out.append(
        f"* **`quick`** (the smoke test, {_cells(quick)} cells, {quick.startup_end:g} s): ΔP "
        f"{_spct(quick.startup_number('dp_bed_over_weight') - 1)} of the weight, height "
        f"{_cm(quick.startup_number('bed_height', 'theta_0.15', 'mean'))} cm; it checks the pipeline and the "
        "invariants, it is not a measurement.")
    return "\n".join(out)


def _stages(r: Results) -> str:
    """The stages a results file holds: its ``run.stages_run`` (a file that recorded a stopped run), else the
    start-up and every injection test in it."""
    run = r.data.get("run")
    stages = (list(r.get("run", "stages_run")) if isinstance(run, dict) and "stages_run" in run
              else ["startup", *r.all_tests])
    return ", ".join(f"`{stage}`" for stage in stages)


def _windows(r: Results, test: str, series: str = "moving") -> list[tuple[float, float, float]]:
    """Penetration means over PENETRATION_WINDOWS equal spans after the first tenth of the injection:
    (from, to, mean) in s since the injection start and m; ``series`` the penetration series of the test."""
    start = r.variant_number(test, "injection_start")
    inject = r.variant_number("settings", "inject")
    t = [float(x) - start for x in r.variant_value(test, "series", "t")]
    p = [float(x) for x in r.variant_value(test, "series", series)]
    edges = [0.1 * inject + k * 0.9 * inject / PENETRATION_WINDOWS for k in range(PENETRATION_WINDOWS + 1)]
    out = []
    for k, (lo, hi) in enumerate(zip(edges, edges[1:])):
        last = k == PENETRATION_WINDOWS - 1
        values = [pi for ti, pi in zip(t, p) if lo - 1e-9 <= ti and (ti < hi - 1e-9 or (last and ti <= hi + 1e-9))]
        if not values:
            raise ValueError(f"{r.path}: no penetration snapshot of {test} in {lo:g}–{hi:g} s after the injection "
                             "start")
        out.append((lo, hi, sum(values) / len(values)))
    return out


def _at_wall_share(r: Results, test: str, series: str, span: float | None = None) -> float | None:
    """Share of the snapshots whose ``series`` (a farthest-reach series of the test) is within WALL_TOLERANCE
    of the column wall opposite the nozzle, where the measure is bounded by the column rather than by the jet:
    over the injection after its first tenth, or over ``span`` seconds as `_span_values` takes them; None if
    the file lacks the series."""
    reach = _span_values(r, test, series, r.variant_number("settings", "inject") if span is None else span)
    if reach is None:
        return None
    if not reach:
        raise ValueError(f"{r.path}: no snapshot of {test}'s {series} after the first tenth of the injection")
    wall = _wall_distance(r)
    return sum(p >= wall - WALL_TOLERANCE for p in reach) / len(reach)


def _wall_distance(r: Results) -> float:
    """Distance from the nozzle tip to the column wall it points at [m]."""
    return r.number_at("column", "width") - r.number_at("nozzle", "x")


def _profile_at(r: Results, test: str, distance: float) -> float | None:
    """Droplet velocity over the jet speed in the bin whose centre is nearest ``distance`` [m]."""
    pr = r.variant_value(test, "droplet_velocity_profile")
    k = min(range(len(pr["distance"])), key=lambda i: abs(pr["distance"][i] - distance))
    vx = pr["vx"][k]
    if vx is None or (isinstance(vx, float) and math.isnan(vx)):
        return None
    return vx / r.variant_number(test, "jet", "uj")


def _slice_peak(r: Results, test: str) -> tuple[float, float, float]:
    """Largest liquid fraction of the slice and where (cell centre x, z in m, mesh coordinates)."""
    field = r.variant_value(test, "slice", "field")
    nz, nx = len(field), len(field[0])
    k, i = max(((k, i) for k in range(nz) for i in range(nx)), key=lambda ki: field[ki[0]][ki[1]])
    width, height = r.number_at("column", "width"), r.number_at("column", "height")
    return float(field[k][i]), (i + 0.5) * width / nx, (k + 0.5) * height / nz


def _farthest(r: Results, test: str) -> Any:
    """The farthest-reach penetration of a test (``penetration_farthest``), None in a file without it."""
    return r.variant_value(test, "penetration_farthest") if "penetration_farthest" in r.variant_value(test) else None


def _main_key(far: Any) -> str:
    """The key of the main film threshold in ``penetration_farthest.farthest``."""
    key = f"{float(far['main_threshold']):g}"
    far["farthest"][key]        # a ValueError naming the file if the main threshold has no statistics
    return key


def _sensitivity_keys(far: Any) -> list[str]:
    """The other film thresholds, in increasing order."""
    main = _main_key(far)
    return sorted((k for k in far["farthest"] if k != main), key=float)


PROFILE_DISTANCES = (0.025, 0.045, 0.075)   # m from the nozzle: droplet velocities in the table


def block_jets(files: dict[str, Results], report: Path, results_dir: Path) -> str:
    """``bed-jets``: the jet figure, its caption, the penetration definition and the table of each test of the
    coarse variant."""
    return _jets(files["coarse"], report, results_dir)


def block_full_jets(files: dict[str, Results], report: Path, results_dir: Path) -> str:
    """``bed-full-jets``: the same for the full variant (the paper's procedure) with its controlled tests, and
    L3 against L1 by each measure; a sentence when its file holds the start-up only."""
    r = files["full"]
    if not all(t in r.variant_value() for t in TESTS):
        return ("The injection stages of the `full` variant are not in its results file (it holds the start-up "
                "only).")
    lines = [_jets(r, report, results_dir), ""]
    far = {t: _farthest(r, t) for t in r.all_tests}
    measures = [("the liquid on the droplets moving with the jet",
                 {t: r.variant_value(t, "penetration", "moving") for t in r.all_tests})]
    if all(far[t] is not None for t in r.all_tests):
        main = _main_key(far["L1"])
        measures.insert(0, (f"the farthest droplet still carrying liquid (film above {main})",
                            {t: far[t]["farthest"][main] for t in r.all_tests}))
    rows = []
    for name, pen in measures:
        ratio = pen["L3"]["mean"] / pen["L1"]["mean"]
        row = [name, f"{_cm(pen['L1']['mean'])} cm", f"{_cm(pen['L3']['mean'])} cm", f"**{ratio:.2f}**"]
        row += [f"{_cm(pen[c]['mean'])} cm" if c in pen else NOT_MEASURED for c in CONTROLS]
        rows.append(row)
    lines += ["Penetration by measure (mean over the injection after its first tenth); the paper and the "
              "experiment find L1's jet much shorter than L3's, about half as long:", ""]
    lines += _table(["measure", "L1", "L3", "L3 / L1", *[f"{c} (control)" for c in CONTROLS]], rows)
    return "\n".join(lines)


def _jets(r: Results, report: Path, results_dir: Path) -> str:
    """The jet figure, its caption, the penetration definition and the table of each test of one file."""
    tests = r.all_tests
    if not tests:
        raise ValueError(f"{r.path}: no injection test ({' or '.join(TESTS)}) under 'variants.{r.variant}'")
    test = tests[0]
    fraction = r.variant_number(test, "penetration", "moving", "moving_fraction_of_jet_speed")
    others = sorted(r.variant_number(test, "penetration", k, "moving_fraction_of_jet_speed")
                    for k in r.variant_value(test, "penetration") if k.startswith("moving_"))
    after = r.variant_number(test, "slice", "time") - r.variant_number(test, "injection_start")
    far = {t: _farthest(r, t) for t in tests}
    measured = [t for t in tests if far[t] is not None]
    main = _main_key(far[measured[0]]) if measured else None
    dashed = (f" Dashed: the farthest droplet still carrying liquid (film above {main} × the injected film of one "
              "droplet)." if main is not None else "")
    lines = [f"![jets]({_link(picture(results_dir, 'jet', r.variant), report)})", "",
             f"*Top left: penetration per snapshot (every {r.variant_number('settings', 'liquid_every'):g} s); "
             f"solid: the liquid on the droplets still moving with the jet (vx > {fraction:g} u_jet), dotted: the "
             f"liquid on all droplets.{dashed} Top right: liquid-weighted droplet velocity along the jet over the "
             "injection, scaled by the jet speed. Bottom (the paper's Fig. 9 c, f): liquid volume fraction in the "
             f"slice y = {_cm(r.variant_number(test, 'slice', 'y'), 0)} ± "
             f"{_cm(r.variant_number(test, 'slice', 'thickness') / 2, 0)} cm through the nozzle axis (red marker), "
             f"{after:.0f} s after the start of injection.*", ""]
    pictures = {t: r.variant_value(t, "droplet_pictures") for t in tests if "droplet_pictures" in r.variant_value(t)}
    if pictures:
        pics = next(iter(pictures.values()))
        times = " / ".join(f"{float(p['after_start']):.2g}" for p in pics["pictures"])
        lines += [f"![droplets]({_link(picture(results_dir, 'jet-droplets', r.variant), report)})", "",
                  f"*The droplets still carrying liquid (film above {float(pics['film_threshold']):g} × the injected "
                  f"film of one droplet; colour: film over injected film), side view x–z, {times} s after the start "
                  "of injection (the paper's Fig. 10), " + " and ".join(pictures) + " in rows; column walls, "
                  "distributor (dashed), nozzle (red marker). "
                  + "; ".join(f"{t}: " + " / ".join(str(int(p["droplets"])) for p in pictures[t]["pictures"])
                              + " droplets" for t in pictures) + ".*", ""]
    else:
        lines += ["*Droplet side views (the paper's Fig. 10): " + NOT_MEASURED + ".*", ""]
    lines += ["Definition (the JSON's `penetration.definition`): "
              f"{r.variant_value(test, 'penetration', 'definition')}. The speed fractions "
              f"{' and '.join(f'{f:g}' for f in others)} and all droplets are in the JSON too.", ""]
    if measured:
        lines += ["Farthest reach, the measure of Ariyapadi et al. (2003) and of the paper (the JSON's "
                  f"`penetration_farthest.definition`): {far[measured[0]]['definition']}.", ""]
    inject = r.variant_number("settings", "inject")
    win = {t: _windows(r, t) for t in tests}

    def cell(test: str, key: str) -> str:
        p = r.variant_value(test, "penetration", key)
        return _cm(p["mean"])

    rows = [
        ["liquid flow, jet speed, gas"]
        + [f"{r.number_at('tests', t, 'flow') * 1e3:.1f} g/s, {r.number_at('tests', t, 'speed'):g} m/s, "
           f"{_g(r.number_at('tests', t, 'u0') * 100, 2)} cm/s" for t in tests],
        ["jet parcels (N_p)"]
        + [f"{int(r.variant_number(t, 'jet_parcels'))} ({r.variant_number(t, 'jet', 'npj'):.1f} droplets each)"
           for t in tests],
        [f"**penetration, mean over {0.1 * inject:g}–{inject:g} s** (sem)"]
        + [f"**{cell(t, 'moving')} cm** ({_cm(r.variant_number(t, 'penetration', 'moving', 'sem'))})" for t in tests],
        ["the same, speed threshold " + " / ".join(f"{f:g}" for f in others) + " u_jet"]
        + [" / ".join(cell(t, f"moving_{f:g}") for f in others) + " cm" for t in tests],
        ["the liquid on all droplets"] + [f"{cell(t, 'all_droplets')} cm" for t in tests],
        ["penetration over " + " / ".join(f"{lo:g}–{hi:g} s" for lo, hi, _ in win[tests[0]])]
        + [" / ".join(_cm(m) for _, _, m in win[t]) + " cm" for t in tests],
    ]
    rows += _farthest_rows(r, tests, far, inject)
    rows += [
        ["droplet velocity at " + " / ".join(_cm(d) for d in PROFILE_DISTANCES) + " cm from the nozzle (÷ u_jet)"]
        + [" / ".join(_f(_profile_at(r, t, d)) for d in PROFILE_DISTANCES) for t in tests],
        [f"liquid still on droplets after {inject:g} s"]
        + [_pct(r.variant_number(t, "liquid_on_droplets_end"), 1) for t in tests],
        ["liquid injected − liquid in the column (largest, relative)"]
        + [_e(r.variant_number(t, "liquid_balance_max_error")) for t in tests],
        [f"largest liquid volume fraction in the slice at {after:.0f} s"]
        + [_g(r.variant_number(t, "slice", "max"), 2) for t in tests],
    ]
    lines += _table([""] + tests, rows)
    return "\n".join(lines)


def _farthest_rows(r: Results, tests: list[str], far: dict[str, Any], inject: float) -> list[list[str]]:
    """Rows of the jets' table for the farthest reach: main threshold, the sensitivities, the quantile and
    the windows in time; one row "not measured" for a file without it."""
    label = "**farthest reach of the droplets still carrying liquid**"
    measured = [t for t in tests if far[t] is not None]
    if not measured:
        return [[label] + [NOT_MEASURED for _ in tests]]
    main = _main_key(far[measured[0]])
    others = _sensitivity_keys(far[measured[0]])
    quantile = float(far[measured[0]]["quantile"][main]["quantile"])

    def each(text: Any) -> list[str]:
        return [NOT_MEASURED if far[t] is None else text(t) for t in tests]

    def stats(t: str, kind: str, key: str) -> Any:
        return far[t][kind][key]

    win = {t: _windows(r, t, f"farthest_{main}") for t in measured}
    return [
        [f"{label}, film above {main} × injected, mean over {0.1 * inject:g}–{inject:g} s (sem)"]
        + each(lambda t: f"**{_cm(stats(t, 'farthest', main)['mean'])} cm** "
                         f"({_cm(stats(t, 'farthest', main)['sem'])})"),
        ["the same, film threshold " + " / ".join(others)]
        + each(lambda t: " / ".join(_cm(stats(t, "farthest", k)["mean"]) for k in others) + " cm"),
        [f"the {quantile * 100:g} % quantile of those droplets' distance instead of the farthest, film threshold {main}"
         + "".join(f" / {k}" for k in others)]
        + each(lambda t: " / ".join(_cm(stats(t, "quantile", k)["mean"]) for k in [main, *others]) + " cm"),
        ["farthest reach over " + " / ".join(f"{lo:g}–{hi:g} s" for lo, hi, _ in win[measured[0]])]
        + each(lambda t: " / ".join(_cm(m) for _, _, m in win[t]) + " cm"),
        [f"snapshots whose farthest droplet (film above {main}) is within {_cm(WALL_TOLERANCE)} cm of the opposite "
         f"wall ({_cm(_wall_distance(r))} cm from the nozzle)"]
        + each(lambda t: _pct(_at_wall_share(r, t, f"farthest_{main}"), 0)),
        [f"droplets carrying liquid per snapshot (film above {main}" + "".join(f" / {k}" for k in others) + ")"]
        + each(lambda t: " / ".join(f"{float(far[t]['droplets_mean'][k]):.0f}" for k in [main, *others])),
    ]


def block_jet_findings(files: dict[str, Results]) -> str:
    """``bed-jet-findings``: what the two jets show, with their numbers."""
    r = files["coarse"]
    for t in TESTS:
        if t not in r.variant_value():
            raise ValueError(f"{r.path}: no key 'variants.coarse.{t}' (the report compares L1 and L3)")
    pen = {t: r.variant_value(t, "penetration", "moving") for t in TESTS}
    diff = pen["L3"]["mean"] - pen["L1"]["mean"]
    combined = math.sqrt(pen["L1"]["sem"] ** 2 + pen["L3"]["sem"] ** 2)
    alike = abs(diff) <= 2 * combined
    speed = r.number_at("tests", "L3", "speed") / r.number_at("tests", "L1", "speed")
    flow = r.number_at("tests", "L3", "flow") / r.number_at("tests", "L1", "flow")
    out = [
        f"* **The two jets penetrate {'about equally far' if alike else 'to different depths'}**, "
        f"{_cm(pen['L1']['mean'])} cm (L1) and {_cm(pen['L3']['mean'])} cm (L3), {abs(diff) / combined:.1f} combined "
        f"standard errors apart, although L3 is {speed:.1f} times as fast and carries {flow:.1f} times the liquid. "
        + ("Scaled by the jet speed, the droplets' velocity falls along similar curves in both tests (top right; "
           "table). This is what the model predicts for a jet that dominates the fluctuations of its cells: the "
           "collision time (Eqs. 11–13) scales as 1/u_rms, and in the jet's cells u_rms scales with the jet speed, "
           "so the stopping distance u_jet τ is independent of it." if alike else
           f"L3's jet reaches {pen['L3']['mean'] / pen['L1']['mean']:.2f} times as far as L1's; the paper and the "
           "experiment find about twice.")
        + _farthest_finding(r)
        + " docs/cases.md gives no measured lengths, so the runs are not compared with the experiment here."]
    win = {t: _windows(r, t) for t in TESTS}
    shorter = all(w[-1][2] < w[0][2] for w in win.values())
    k_s, k_l = (float(x) for x in r.get("collision", "rate")[:2])
    out.append(
        f"* **The penetration {'shortens' if shorter else 'does not shorten in both tests'} during injection**, "
        + " and ".join(f"{t} from {_cm(win[t][0][2])} cm over {win[t][0][0]:g}–{win[t][0][1]:g} s to "
                       f"{_cm(win[t][-1][2])} cm over {win[t][-1][0]:g}–{win[t][-1][1]:g} s" for t in TESTS)
        + f". The bed near the nozzle gets wet (bottom), and the collision efficiency of the model rises from K_S = "
        f"{k_s:g} toward K_L = {k_l:g} with the liquid content (Eq. 61), so the jet slows down faster; this run does "
        f"not separate that from the bed's own development after a start-up of only {r.startup_end:g} s.")
    peaks = {t: _slice_peak(r, t) for t in TESTS}
    nozzle_x = r.variant_value("L1", "jet")
    nx0 = float(nozzle_x["jx0"])
    nz0 = 0.5 * (float(nozzle_x["jz0"]) + float(nozzle_x["jz1"]))
    inject = r.variant_number("settings", "inject")
    out.append(
        f"* **The liquid leaves the droplets**: after {inject:g} s "
        + " and ".join(f"{_pct(r.variant_number(t, 'liquid_on_droplets_end'), 1)} ({t})" for t in TESTS)
        + " of the injected ethanol is still on droplets; the rest is on FCC parcels, spread by the bed's motion "
        "(bottom). The slice's largest liquid fraction is "
        + " and ".join(f"{_g(peaks[t][0], 2)} ({t}, in the cell at x = {_cm(peaks[t][1], 0)} cm, z = "
                       f"{_cm(peaks[t][2], 0)} cm)" for t in TESTS)
        + f", the nozzle being at x = {_cm(nx0, 0)} cm, z = {_cm(nz0, 0)} cm (z from the bottom of the mesh, the "
        f"distributor at {_cm(r.variant_number('layout', 'zdist'), 0)} cm): L3's is "
        f"{peaks['L3'][0] / peaks['L1'][0]:.1f} times L1's for {flow:.1f} times the liquid.")
    worst = max(r.variant_number(t, "liquid_balance_max_error") for t in TESTS)
    out.append(
        f"* The bookkeeping holds {'to round-off' if worst < ROUND_OFF else 'only to more than round-off'}: liquid "
        f"injected (inserted droplets × N_p × film) equals the liquid in the column at every thermo row, to "
        f"{_e(worst)}.")
    return "\n".join(out)


def _farthest_finding(r: Results) -> str:
    """The farthest reach of both tests, as a sentence (empty for a file without it)."""
    far = {t: _farthest(r, t) for t in TESTS}
    if any(f is None for f in far.values()):
        return ""
    main = {t: _main_key(f) for t, f in far.items()}
    pen = {t: far[t]["farthest"][main[t]] for t in TESTS}
    diff = pen["L3"]["mean"] - pen["L1"]["mean"]
    combined = math.sqrt(pen["L1"]["sem"] ** 2 + pen["L3"]["sem"] ** 2)
    apart = f"{abs(diff) / combined:.1f} combined standard errors apart" if combined > 0 else "without spread"
    walls = {t: _at_wall_share(r, t, f"farthest_{main[t]}") for t in TESTS}
    bounded = "" if max(walls.values()) < 0.5 else (
        f" That measure is bounded by the column: in {_pct(walls['L1'], 0)} (L1) and {_pct(walls['L3'], 0)} (L3) of "
        f"the snapshots a droplet still carrying liquid is within {_cm(WALL_TOLERANCE)} cm of the opposite wall, "
        f"{_cm(_wall_distance(r))} cm from the nozzle, so on this grid it cannot tell the jets apart.")
    return (f" By the farthest reach of the droplets still carrying liquid (film above {main['L1']} × the injected "
            f"film), the experiment's measure, they reach {_cm(pen['L1']['mean'])} cm (L1) and "
            f"{_cm(pen['L3']['mean'])} cm (L3), {apart}." + bounded)


def block_open(files: dict[str, Results], results_dir: Path) -> str:
    """``bed-open``: what the coarse variant leaves open, with its numbers."""
    coarse, full = files["coarse"], files["full"]
    grids = [v for v, r in load_grids(results_dir).items() if all(t in r.variant_value() for t in TESTS)]
    full_cells, coarse_cells = full.startup_value("bed_cells"), coarse.startup_value("bed_cells")
    before, end, _ = _height_rise(coarse)
    cell_size = coarse.number_at("column", "width") / coarse.variant_value("settings", "cells")[0]
    r = coarse
    threshold, droplets, trend = 0.0, 0.0, 0.0
    for t in coarse.tests:
        p = r.variant_value(t, "penetration")
        moving = [float(v["mean"]) for k, v in p.items() if k.startswith("moving")]
        threshold = max(threshold, max(moving) - min(moving))
        droplets = max(droplets, max(abs(float(p["all_droplets"]["mean"]) - m) for m in moving))
        w = _windows(r, t)
        trend = max(trend, abs(w[0][2] - w[-1][2]))
    far = [f for f in (_farthest(r, t) for t in coarse.tests) if f is not None]
    films = max((max(float(v["mean"]) for v in f["farthest"].values())
                 - min(float(v["mean"]) for v in f["farthest"].values()) for f in far), default=None)
    farthest = "" if films is None else (
        f" The farthest reach of the droplets still carrying liquid changes by up to {_cm(films)} cm across the "
        "film thresholds of one test.")
    return "\n".join([
        f"* The start-up is {coarse.startup_end:g} s (paper: {full.startup_end:g} s); the bed surface still moved "
        f"{_cm(before)} → {_cm(end)} cm over its last second. The paper's start-up (`full`) ran on the same grid: "
        f"its bed cells' θ has a standard deviation of {_f(full_cells['theta_std'], 3)} "
        f"(coarse {_f(coarse_cells['theta_std'], 3)}) and falls below 0.2 in "
        f"{_pct(full_cells['fraction_below_0.2'], 2)} of the cell samples "
        f"(coarse {_pct(coarse_cells['fraction_below_0.2'], 2)}).",
        f"* {_g(cell_size * 100, 2)} cm cells resolve the nozzle as a point and the bed hardly bubbles on them; "
        + ("only this grid has both tests" if len(grids) < 2 else
           "the grid study (below) has both tests on " + ", ".join(f"`{v}`" for v in grids)) + ".",
        f"* The penetration depends on its definition: by up to {_cm(threshold)} cm across the speed thresholds of "
        f"one test, and by up to {_cm(droplets)} cm when the liquid on all droplets counts (table); its change "
        f"during the injection, up to {_cm(trend)} cm, is {'larger' if trend > threshold else 'not larger'} than "
        "the first." + farthest,
    ])


def load_grids(results_dir: Path) -> dict[str, Results]:
    """The grid-study files that exist, by variant (the coarse one is required by `load`)."""
    return {v: Results(results_dir / name, v) for v, name in GRID_FILES.items() if (results_dir / name).is_file()}


def _span_values(r: Results, test: str, key: str, span: float) -> list[float] | None:
    """A penetration series of the test over ``span`` seconds from the start of injection, after the span's
    first tenth; None if the file lacks the series."""
    series = r.variant_value(test, "series")
    if key not in series:
        return None
    t0 = r.variant_number(test, "injection_start")
    t = [float(x) for x in series["t"]]
    return [float(y) for x, y in zip(t, series[key]) if t0 + 0.1 * span - 1e-9 <= x <= t0 + span + 1e-9]


def _span_mean(r: Results, test: str, key: str) -> float | None:
    """Mean of a penetration series over GRID_SPAN from the start of injection, after its first tenth (the
    finer grids' statistics window, applied to every grid alike); None if the file lacks the series."""
    vals = _span_values(r, test, key, GRID_SPAN)
    return sum(vals) / len(vals) if vals else None


def _diffusion_number(r: Results) -> str:
    """The start-up's largest packing diffusion number D T / Δx² (``packing.dat``) times (1 + lag), as the
    packing-stability table gives it, or "not recorded" for a file made before the solver wrote it."""
    start = r.startup_value()
    if "packing_diffusion_number" not in start:
        return NOT_RECORDED
    lag = int(r.variant_value("settings").get("lag") or 0)
    return _g(float(start["packing_diffusion_number"]["max"]) * (1 + lag), 2)


def cell_size(r: Results) -> float:
    """The horizontal cell size of a variant [m]."""
    return float(r.number_at("column", "width")) / float(r.variant_value("settings", "cells")[0])


def block_grid(results_dir: Path) -> str:
    """``bed-grid``: L1, L3 and L3/L1 per grid and measure over the common span, the observed order when three
    grids ran, and each grid's runs."""
    grids = load_grids(results_dir)
    ran = {v: r for v, r in grids.items() if all(t in r.variant_value() for t in TESTS)}
    lines = [f"Penetration over the first {GRID_SPAN:g} s of injection (statistics from its first tenth on, every "
             "grid alike; the coarse grid's 10 s run is taken over the same span):", ""]
    rows = []
    values: dict[tuple[str, str], list[float | None]] = {}
    for v, r in ran.items():
        lay, st = r.variant_value("layout"), r.variant_value("settings")
        window = float(r.variant_value("cfd_dt")) if "cfd_dt" in r.variant_value() else float(r.number_at("cfd_dt"))
        row = [f"`{v}`", f"{cell_size(r) * 100:.2f} cm", _cells(r), str(int(lay["parcels"])),
               f"{float(st['jet_rate']):g} / s",
               f"{window * 1e3:g} ms, " + (f"lag {int(st['lag'])}" if st.get("lag") else "lock step"),
               _packing(r),
               f"{_f(r.startup_number('dp_bed_over_weight'))} / {_f(r.startup_number('wall_force_z_over_weight'))} / "
               f"{_g(r.startup_number('packing_capped_parcels_mean'), 3)} / "
               f"{_f(r.startup_number('max_cell_theta', 'whole_run'), 2)} / " + _diffusion_number(r)]
        for key, _ in GRID_MEASURES:
            pen = {t: _span_mean(r, t, key) for t in TESTS}
            ratio = pen["L3"] / pen["L1"] if pen["L1"] and pen["L3"] is not None else None
            values.setdefault((key, "L1"), []).append(pen["L1"])
            values.setdefault((key, "L3"), []).append(pen["L3"])
            values.setdefault((key, "L3/L1"), []).append(ratio)
            row.append(f"{_cm(pen['L1'])} / {_cm(pen['L3'])} / **{_f(ratio)}**")
        at_wall = {t: _at_wall_share(r, t, GRID_WALL_SERIES, GRID_SPAN) for t in TESTS}
        row.append(" / ".join(NOT_MEASURED if at_wall[t] is None else _pct(at_wall[t], 0) for t in TESTS))
        walls = r.variant_value("wall_time")
        row.append("; ".join(f"{'start-up' if k == 'startup' else k} {_wall(walls[k])}" for k in walls))
        rows.append(row)
    lines += _table(["grid", "cell", "cells", "bed parcels", "jet parcels", "window, coupling", "packing stress",
                     "start-up: ΔP / weight, walls / weight, parcels with a capped packing acceleration per exchange, "
                     "largest cell θ, largest packing diffusion number D T / Δx² × (1 + lag)",
                     *[f"{name}: L1 / L3 [cm] / L3/L1" for _, name in GRID_MEASURES],
                     f"snapshots with that farthest droplet within {_cm(WALL_TOLERANCE)} cm of the opposite wall: "
                     "L1 / L3", "wall time"], rows)
    unsettled = [v for v, r in ran.items() if abs(r.startup_number("dp_bed_over_weight") - 1) > 0.1]
    if unsettled:
        lines += ["", "**Not a converged bed:** " + ", ".join(f"`{v}`" for v in unsettled) + ": its start-up's ΔP "
                  "differs from the bed's weight by more than 10 % (the walls carry the rest, see the column); its "
                  "penetration is not a grid point of the same bed."]
    missing = [v for v in GRID_FILES if v not in ran]
    if missing:
        lines += ["", "Not run yet (no results file with both tests): " + ", ".join(f"`{v}`" for v in missing) + "."]
    if len(ran) == 3:
        h = [cell_size(r) for r in ran.values()]
        order_rows = []
        for key, name in GRID_MEASURES:
            cells = []
            for q in ("L1", "L3", "L3/L1"):
                f = values[(key, q)]
                p = observed_order(h, f) if all(x is not None for x in f) else None  # type: ignore[arg-type]
                cells.append(_f(p, 2) if p is not None else "not monotone")
            order_rows.append([name, *cells])
        lines += ["", "Observed order of convergence through the three grids (f = f0 + C h^p):", ""]
        lines += _table(["measure", "L1", "L3", "L3/L1"], order_rows)
    return "\n".join(lines)


KERNEL_FILE = "results-coarse-box.json"   # the coarse start-up with the boxOverlap kernel (optional)


def block_kernel(files: dict[str, Results], results_dir: Path) -> str:
    """``bed-kernel``: the coarse start-up with the divided kernel against the same start-up with boxOverlap."""
    path = results_dir / KERNEL_FILE
    if not path.is_file():
        return f"Not run yet (`{KERNEL_FILE}`: `bgkcfd run-case cases/fluidized-bed --variant coarse-box --startup-only`)."
    runs = {"coarse": files["coarse"], "coarse-box": Results(path, "coarse-box")}

    def row(name: str, value: Any) -> list[str]:
        return [name, *[value(r) for r in runs.values()]]

    def dp_std(r: Results) -> str:
        _, _, std = _stats(r.startup_value("dp_bed"))
        return f"{std:.1f} Pa ({std / r.weight:.3f} weights)"

    def bed_cells(r: Results) -> str:
        c = r.startup_value("bed_cells")
        return f"{_f(c['theta_mean'], 3)}, {_f(c['theta_std'], 3)}, {_pct(c['fraction_below_0.2'], 2)}"

    rows = [row("volume-fraction kernel", lambda r: f"`{r.variant_value().get('void_fraction_model', 'divided')}`"),
            row("packing stress", _packing),
            row("averaged over", lambda r: f"{r.variant_number('settings', 'average_from'):g}–{r.startup_end:g} s"),
            row("bed ΔP / weight, time mean", lambda r: _f(r.startup_number("dp_bed_over_weight"), 3)),
            row("bed ΔP, standard deviation of the samples", dp_std),
            row("walls / weight, packing force / weight", lambda r: f"{_spct(r.startup_number('wall_force_z_over_weight'))}"
                f" / {_spct(r.startup_number('packing_force_z_over_weight'))}"),
            row("cell θ in the bed layers: mean, std, share below 0.2", bed_cells),
            row("start-up wall time", lambda r: _wall(r.variant_value("wall_time")["startup"]
                                                      if isinstance(r.variant_value("wall_time"), dict)
                                                      else r.variant_value("wall_time")))]
    prov = runs["coarse-box"].provenance()
    return "\n".join([*_table(["quantity", "`coarse`", "`coarse-box`"], rows), "",
                      f"`{KERNEL_FILE}`: commit {_commit(prov)}, tree {_tree(prov)}, {_command(prov)}, "
                      f"{_machine(prov)}, load average {_load(prov)} (the wall times of runs sharing the machine)."])


CELL_QUANTITIES = (("u_eq_x", "u_eq,x [m/s]", 1.0, 3), ("u_rms", "u_rms [m/s]", 1.0, 3),
                   ("jet_mass_share", "jet mass share", 1.0, 3), ("phi", "φ", 1.0, 3),
                   ("efficiency", "K_u + K_t (Eq. 61)", 1.0, 3), ("r32", "r_32 [µm]", 1e6, 3),
                   ("theta_p", "θ_p", 1.0, 3), ("tau_coll_median", "τ_coll, median [s]", 1.0, 2))


def block_collision_cells(results_dir: Path) -> str:
    """``bed-collision-cells``: the collision model's quantities in the jet's cells and the bed's u_rms away
    from the jet, per grid and test (files analysed with the full snapshots)."""
    grids = load_grids(results_dir)
    rows, definition = [], None
    for v, r in grids.items():
        for t in r.all_tests:
            cc = r.variant_value(t).get("collision_cells")
            if not cc or not cc.get("snapshots"):
                continue
            definition = cc["definition"]
            jet, bed = cc["jet"], cc["bed"]
            rows.append([f"`{v}`", t, str(int(cc["snapshots"])),
                         *[_g(float(jet[k]) * scale, d) if jet.get(k) is not None else DASH
                           for k, _, scale, d in CELL_QUANTITIES],
                         _g(float(bed["u_rms"]), 3), _g(float(bed["tau_coll_median"]), 2)
                         if bed.get("tau_coll_median") is not None else DASH])
    if not rows:
        return ("No results file here holds them yet: they need the full snapshots with the parcels' masses and "
                "films (the `snap` dump of in.dem).")
    lines = ["Definition (the JSON's `collision_cells.definition`): " + str(definition) + ".", ""]
    lines += _table(["grid", "test", "snapshots", *[f"jet cells: {name}" for _, name, _, _ in CELL_QUANTITIES],
                     "bed away from the jet: u_rms [m/s]", "bed: τ_coll, median [s]"], rows)
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------- render


def render_blocks(results_dir: Path, report: Path) -> dict[str, str]:
    """Every block of the report, by name, rendered from ``results_dir`` (figure paths as seen from ``report``)."""
    files = load(results_dir)
    return {
        "bed-runs": block_runs(files),
        "bed-procedure": block_procedure(files),
        "bed-startup": block_startup(files, report, results_dir),
        "bed-startup-findings": block_startup_findings(files),
        "bed-jets": block_jets(files, report, results_dir),
        "bed-full-jets": block_full_jets(files, report, results_dir),
        "bed-jet-findings": block_jet_findings(files),
        "bed-open": block_open(files, results_dir),
        "bed-grid": block_grid(results_dir),
        "bed-collision-cells": block_collision_cells(results_dir),
        "bed-kernel": block_kernel(files, results_dir),
    }


def render_bed_report(results_dir: Path, report: Path) -> None:
    """Rewrite every block of ``report`` (validation/fluidized-bed.md) from the results in ``results_dir``.

    Everything is rendered and every marker checked before the report is written, so a missing key or
    marker leaves the report as it was.

    Parameters
    ----------
    results_dir
        The results folder of cases/fluidized-bed: ``results.json``, ``results-full.json``,
        ``results-quick.json`` and the pictures.
    report
        The Markdown report holding the markers ``<!-- begin bed-NAME -->`` / ``<!-- end bed-NAME -->``.

    Raises
    ------
    ValueError
        A results file, key, picture or marker is missing, or the report holds a ``bed-`` block this
        renderer does not know.
    """
    results_dir, report = Path(results_dir), Path(report)
    if not report.is_file():
        raise ValueError(f"report {report}: no such file (expected the Markdown report with the bed- markers)")
    blocks = render_blocks(results_dir, report)
    write_blocks(report, blocks, BLOCK_PREFIX)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bgkcfd._bed_report [RESULTS_DIR [REPORT]]``: render the report (default: the committed
    results into validation/fluidized-bed.md)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) > 2 or any(a.startswith("-") for a in args):
        print("usage: python -m bgkcfd._bed_report [RESULTS_DIR [REPORT]]", file=sys.stderr)
        return 2
    render_bed_report(Path(args[0]) if args else RESULTS, Path(args[1]) if len(args) > 1 else REPORT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
