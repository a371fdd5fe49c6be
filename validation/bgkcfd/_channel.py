"""Harness of the channel-injection scene: centreline profiles, liquid bookkeeping, plots, slices.

What a run of ``cases/channel-injection`` leaves in its folder (``dem/``):

* ``column.<step>.txt``: the parcels of the centreline cell column (``dump
  custom``: id type x y z vx vy vz f_pc f_ms f_mf radius mass f_bgk[1..5]
  f_cfd[8] f_cfd[2..4]); ``f_bgk[1]`` is the CFD cell the collision step used, ``f_bgk[2]``
  its tau_coll, ``f_bgk[3..5]`` its u_eq;
* ``slice.<step>.txt``: the parcels of a thin slice through the jet axis;
* ``log.liggghts``: one ``OUTFLOW step S parcels N liquid L`` line per chunk
  (parcels past the outlet, counted then deleted) after the chunk's thermo
  block (``liq`` = liquid in the DEM box, ``insj[1]`` = jet parcels inserted).
  A restarted run continues in a new ``log.liggghts``; the logs of the runs
  it restarted from (``log.liggghts.1``, ...) count up to its restart step
  (``dem_log_runs``).

Cell quantities are those of the paper, computed per snapshot from the
parcels the fix put in each cell (Eq. 4 u_eq, Eq. 14 u_rms, Eq. 62 sigma-hat,
Eq. 15 theta_p), then averaged over the snapshots of the averaging window.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._coupled import run_logs
from ._liggghts import read_dump, read_thermo
from ._measures import cell_measures

QUANTITIES = ("u_liquid", "u_jet", "u_eq", "u_rms", "tau_coll", "sigma_hat", "jet_liquid_fraction", "theta_p",
              "film_mass", "parcels", "u_gas_jet", "jet_radius")


@dataclass(frozen=True)
class Column:
    """The centreline cells of a uniform block mesh (cell id = i + nx (j + ny k))."""

    cells: tuple[int, int, int]
    length: tuple[float, float, float]

    @property
    def ids(self) -> np.ndarray:
        """CFD cell ids of the column, from the inlet to the outlet."""
        nx, ny, nz = self.cells
        return np.arange(nx) + nx * (ny // 2 + ny * (nz // 2))

    @property
    def x(self) -> np.ndarray:
        """Distance of the cell centres from the inlet [m]."""
        dx = self.length[0] / self.cells[0]
        return (np.arange(self.cells[0]) + 0.5) * dx

    @property
    def cell_volume(self) -> float:
        return float(np.prod(np.array(self.length) / np.array(self.cells)))

    @property
    def cell_length(self) -> float:
        """Length of a cell along the flow [m]."""
        return self.length[0] / self.cells[0]

    @property
    def cross_section(self) -> tuple[float, float, float, float]:
        """Bounds of the column's cells across the flow [m]: (y_low, y_high, z_low, z_high)."""
        _, ny, nz = self.cells
        dy, dz = self.length[1] / ny, self.length[2] / nz
        return (ny // 2) * dy, (ny // 2 + 1) * dy, (nz // 2) * dz, (nz // 2 + 1) * dz


def cell_snapshot(snap: dict[str, np.ndarray], column: Column, rho_s: float, rho_l: float) -> dict[str, np.ndarray]:
    """Cell quantities of one snapshot, per centreline cell (NaN where undefined).

    Parameters
    ----------
    snap
        Columns of one ``column.*.txt`` snapshot.
    column
        The centreline cells.
    rho_s, rho_l
        Solid and liquid densities (for theta_p).

    Returns
    -------
    dict
        ``u_liquid`` (film-mass weighted x velocity), ``u_jet`` (mass weighted x
        velocity of the jet's parcels, type 2), ``u_eq`` (x component, Eq. 4),
        ``u_rms`` (Eq. 14), ``tau_coll`` (the fix's, -1 = no collisions),
        ``sigma_hat`` (Eq. 62), ``jet_liquid_fraction`` (share of the cell's liquid
        still on the jet's parcels), ``theta_p`` (Eq. 15), ``film_mass`` and
        ``parcels``, ``u_gas_jet`` (the x velocity of the gas at the jet's parcels, weighted as ``u_jet``:
        what drag pulls the jet toward) and ``jet_radius`` (the jet's parcels' radius, weighted by
        particle count: a droplet that gave its liquid away shrinks toward its core, and its drag
        response time with the square of its radius); plus ``u_eq_fix_error``: the largest |u_eq - u_eq of the
        fix| of the snapshot (momentum is conserved by the collision step, so
        they agree to round-off when the dump holds every parcel of the cells).
    """
    ids = column.ids  # consecutive: ids[0] + i
    slot = snap["f_bgk[1]"].astype(int) - int(ids[0])
    sel = (snap["f_bgk[1]"] >= 0) & (slot >= 0) & (slot < len(ids))
    s, n_p = slot[sel], snap["f_pc"][sel]
    m, mf = snap["mass"][sel], snap["f_mf"][sel]
    v = np.column_stack([snap["vx"][sel], snap["vy"][sel], snap["vz"][sel]])
    jet = snap["type"][sel] == 2
    cm = cell_measures(s, len(ids), parcel_count=n_p, mass=m, velocity=v, solid_mass=snap["f_ms"][sel],
                       film_mass=mf)
    film, urms, ueq = cm.film, cm.u_rms.copy(), cm.u_eq
    with np.errstate(invalid="ignore", divide="ignore"):
        u_liquid = np.where(film > 0, cm.total(n_p * mf * v[:, 0]) / film, np.nan)
        jet_liquid = np.where(film > 0, cm.total(np.where(jet, n_p * mf, 0.0)) / film, np.nan)
        jet_mass = cm.total(np.where(jet, n_p * m, 0.0))
        u_jet = np.where(jet_mass > 0, cm.total(np.where(jet, n_p * m * v[:, 0], 0.0)) / jet_mass, np.nan)
        u_gas_jet = np.where(jet_mass > 0, cm.total(np.where(jet, n_p * m * snap["f_cfd[2]"][sel], 0.0)) / jet_mass,
                             np.nan)
        jet_count = cm.total(np.where(jet, n_p, 0.0))
        jet_radius = np.where(jet_count > 0, cm.total(np.where(jet, n_p * snap["radius"][sel], 0.0)) / jet_count,
                              np.nan)
    volume = cm.total(n_p * 4.0 / 3.0 * math.pi * snap["radius"][sel] ** 3)
    tau = np.full(len(ids), np.nan)
    tau[s] = snap["f_bgk[2]"][sel]
    fix_ueq = np.column_stack([snap[f"f_bgk[{3 + d}]"][sel] for d in range(3)])
    err = np.abs(fix_ueq - ueq[s]).max() if sel.any() else 0.0
    empty = cm.parcels == 0
    sigma = cm.sigma_hat.copy()
    for a in (urms, u_liquid, u_jet, sigma, jet_liquid):
        a[empty] = np.nan
    urms[cm.parcels < 2] = np.nan
    return {"u_liquid": u_liquid, "u_jet": u_jet, "u_eq": np.where(empty, np.nan, ueq[:, 0]), "u_rms": urms,
            "tau_coll": tau, "sigma_hat": sigma, "jet_liquid_fraction": jet_liquid,
            "theta_p": volume / column.cell_volume, "film_mass": film, "parcels": cm.parcels,
            "u_gas_jet": u_gas_jet, "jet_radius": jet_radius, "u_eq_fix_error": np.array(err)}


def batch_stats(series: np.ndarray, batches: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time mean, standard error (from batch means) and number of defined samples, per cell.

    Parameters
    ----------
    series
        [snapshot, cell] values, NaN where undefined.
    batches
        Consecutive batches for the standard error (the snapshots are correlated).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells without any defined value
        mean = np.nanmean(series, axis=0)
        means = np.array([np.nanmean(g, axis=0) for g in np.array_split(series, batches, axis=0)])
        ok = np.isfinite(means).sum(axis=0)
        sem = np.nanstd(means, axis=0, ddof=1) / np.sqrt(np.maximum(ok, 1))
    sem[ok < 2] = np.nan
    return mean, sem, np.isfinite(series).sum(axis=0)


Snapshots = list[tuple[float, dict[str, np.ndarray]]]


def column_snapshots(dem_dir: Path, *, dt: float, t_from: float) -> Snapshots:
    """The ``column.<step>.txt`` snapshots of a run with t >= t_from, in time order: (t, columns) each. Read
    once and passed to the profile functions below (``snapshots=``), which otherwise read them themselves."""
    files = sorted(dem_dir.glob("column.*.txt"), key=lambda p: int(p.name.split(".")[1]))
    return [(int(f.name.split(".")[1]) * dt, read_dump(f)[0][1]) for f in files
            if int(f.name.split(".")[1]) * dt >= t_from - 1e-9]


def centreline_profiles(dem_dir: Path, column: Column, *, dt: float, t_from: float, rho_s: float,
                        rho_l: float, snapshots: Snapshots | None = None) -> dict[str, Any]:
    """Time-averaged centreline profiles over the snapshots with t >= t_from.

    tau_coll is averaged as a collision frequency (1/tau, 0 where the fix
    found no collisions) and reported as 1/<1/tau>, so that rare huge
    values of tau do not dominate the mean.

    Returns
    -------
    dict
        ``x`` [m], per quantity ``{"mean", "sem", "samples"}`` lists, the
        snapshot times used, and ``u_eq_fix_max_error``.
    """
    use = column_snapshots(dem_dir, dt=dt, t_from=t_from) if snapshots is None else snapshots
    if len(use) < 5:
        raise RuntimeError(f"{dem_dir}: {len(use)} column snapshots after t = {t_from} s (need >= 5)")
    per = [cell_snapshot(snap, column, rho_s, rho_l) for _, snap in use]
    out: dict[str, Any] = {"x": column.x.tolist(), "times": [time for time, _ in use],
                           "u_eq_fix_max_error": float(max(float(p["u_eq_fix_error"]) for p in per))}
    for q in QUANTITIES:
        series = np.array([p[q] for p in per], dtype=float)
        if q == "tau_coll":
            freq = np.where(series > 0, 1.0 / np.where(series > 0, series, 1.0), np.where(series < 0, 0.0, np.nan))
            mean, sem, samples = batch_stats(freq)
            with np.errstate(divide="ignore", invalid="ignore"):
                tau = np.where(mean > 0, 1.0 / mean, np.inf)
                tau_sem = np.where(mean > 0, sem / mean**2, np.nan)
            out[q] = {"mean": _finite(tau), "sem": _finite(tau_sem), "samples": samples.tolist(),
                      "frequency_mean": _finite(mean), "frequency_sem": _finite(sem)}
            continue
        mean, sem, samples = batch_stats(series)
        out[q] = {"mean": _finite(mean), "sem": _finite(sem), "samples": samples.tolist()}
    return out


def subcell_profiles(dem_dir: Path, column: Column, *, dt: float, t_from: float, cells: int = 4,
                     bins_per_cell: int = 4, snapshots: Snapshots | None = None) -> dict[str, Any]:
    """Jet profiles finer than a cell near the inlet, from the parcels' positions in the column snapshots.

    The first ``cells`` centreline cells are cut into ``bins_per_cell`` slabs in x; per slab and
    snapshot: ``u_jet`` (mass-weighted x velocity of the jet's parcels), ``u_eq`` (mass-weighted u_eq of
    the cells those parcels were in: the fix's, piecewise constant per cell), their difference ``gap``
    and ``jet_liquid_fraction`` (the jet's share of the slab's liquid); time means and standard errors
    (batch means, ``batch_stats``) over the snapshots after ``t_from``.

    Returns
    -------
    dict
        ``x`` (slab centres [m]) and per quantity ``{"mean", "sem", "samples"}``.
    """
    use = column_snapshots(dem_dir, dt=dt, t_from=t_from) if snapshots is None else snapshots
    dx = column.length[0] / column.cells[0]
    nb = cells * bins_per_cell
    edges = np.linspace(0.0, cells * dx, nb + 1)
    ids = column.ids
    series = {q: np.full((len(use), nb), np.nan) for q in ("u_jet", "u_eq", "gap", "jet_liquid_fraction")}
    for k, (_, snap) in enumerate(use):
        slot = snap["f_bgk[1]"].astype(int) - int(ids[0])
        b = np.searchsorted(edges, snap["x"], side="right") - 1
        sel = (snap["f_bgk[1]"] >= 0) & (slot >= 0) & (slot < len(ids)) & (b >= 0) & (b < nb)
        b, jet = b[sel], snap["type"][sel] == 2
        w = (snap["f_pc"] * snap["mass"])[sel]
        film = (snap["f_pc"] * snap["f_mf"])[sel]
        wj = np.where(jet, w, 0.0)
        mj = np.bincount(b, weights=wj, minlength=nb)
        with np.errstate(invalid="ignore", divide="ignore"):
            u_jet = np.bincount(b, weights=wj * snap["vx"][sel], minlength=nb) / mj
            u_eq = np.bincount(b, weights=wj * snap["f_bgk[3]"][sel], minlength=nb) / mj
            fsum = np.bincount(b, weights=film, minlength=nb)
            share = np.bincount(b, weights=np.where(jet, film, 0.0), minlength=nb) / fsum
        series["u_jet"][k], series["u_eq"][k], series["gap"][k] = u_jet, u_eq, u_jet - u_eq
        series["jet_liquid_fraction"][k] = np.where(fsum > 0, share, np.nan)
    out: dict[str, Any] = {"x": (0.5 * (edges[1:] + edges[:-1])).tolist(), "bins_per_cell": bins_per_cell}
    for q, s in series.items():
        mean, sem, samples = batch_stats(s)
        out[q] = {"mean": _finite(mean), "sem": _finite(sem), "samples": samples.tolist()}
    return out


def noise_profiles(dem_dir: Path, column: Column, *, dt: float, t_from: float,
                   snapshots: Snapshots | None = None) -> dict[str, Any]:
    """What makes the parcel velocity spread of the centreline cells, averaged over the snapshots after
    ``t_from``: per cell and per component, the mass-weighted variance of the parcel velocities and of
    the gas velocity the parcels see (``f_cfd[2..4]``) about their cell means, and the effective number of
    parcels N_eff = (sum w)^2 / sum w^2 (w = N_p M_p), which sets the sampling bias of the variance
    (its expectation is (1 - 1/N_eff) sigma^2 for independent parcels).

    Returns
    -------
    dict
        ``x`` [m]; ``parcel_variance`` and ``gas_variance``: {"x", "y", "z"} -> per-cell means [m^2/s^2];
        ``n_eff``: per-cell mean; ``snapshots``.
    """
    use = column_snapshots(dem_dir, dt=dt, t_from=t_from) if snapshots is None else snapshots
    ids = column.ids
    n = len(ids)
    acc = {k: np.zeros((len(use), n)) for k in ("px", "py", "pz", "gx", "gy", "gz", "neff", "pall", "plin")}
    for k, (_, snap) in enumerate(use):
        slot = snap["f_bgk[1]"].astype(int) - int(ids[0])
        sel = (snap["f_bgk[1]"] >= 0) & (slot >= 0) & (slot < n)
        v = np.column_stack([snap["vx"][sel], snap["vy"][sel], snap["vz"][sel]])
        cm = cell_measures(slot[sel], n, parcel_count=snap["f_pc"][sel], mass=snap["mass"][sel], velocity=v,
                           solid_mass=snap["f_ms"][sel], film_mass=snap["f_mf"][sel])
        acc["neff"][k] = cm.n_eff()
        if all(c in snap for c in ("x", "y", "z")):   # positions: the share of a fit linear in them
            acc["pall"][k], acc["plin"][k] = _linear_fit_variance(
                slot[sel], n, snap["f_pc"][sel] * snap["mass"][sel],
                np.column_stack([snap["x"][sel], snap["y"][sel], snap["z"][sel]]), v)
        else:
            acc["pall"][k], acc["plin"][k] = np.nan, np.nan
        for d, gas in enumerate(("f_cfd[2]", "f_cfd[3]", "f_cfd[4]")):
            acc[f"p{'xyz'[d]}"][k] = cm.variance(v[:, d])
            acc[f"g{'xyz'[d]}"][k] = cm.variance(snap[gas][sel])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        avg = {k: np.nanmean(a, axis=0) for k, a in acc.items()}
    return {"x": column.x.tolist(), "snapshots": len(use),
            "parcel_variance_total": _finite(avg["pall"]),
            "parcel_variance_about_linear_fit": _finite(avg["plin"]),
            "parcel_variance": {c: _finite(avg[f"p{c}"]) for c in "xyz"},
            "gas_variance": {c: _finite(avg[f"g{c}"]) for c in "xyz"},
            "n_eff": _finite(avg["neff"])}


def _linear_fit_variance(slot: np.ndarray, n: int, w: np.ndarray, x: np.ndarray,
                         v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: the mass-weighted variance of the parcel velocities (sum of the 3 components) about their
    mean, and about their weighted least-squares fit linear in position (u = a + B (x - x_mean)); NaN for a
    cell of fewer than 8 parcels. Of N equal parcels with independent velocities the second keeps about
    (N - 4)/(N - 1) of the first (the fit's 4 coefficients per component against the mean's one): a spread
    that is a velocity field resolved inside the cell keeps much less."""
    total, about = np.full(n, np.nan), np.full(n, np.nan)
    for c in range(n):
        m = slot == c
        if m.sum() < 8:
            continue
        wc = w[m] / w[m].sum()
        dv = v[m] - wc @ v[m]
        total[c] = float(wc @ (dv**2).sum(axis=1))
        a = np.column_stack([np.ones(m.sum()), x[m] - wc @ x[m]]) * np.sqrt(wc)[:, None]
        coef, *_ = np.linalg.lstsq(a, v[m] * np.sqrt(wc)[:, None], rcond=None)
        about[c] = float(((v[m] * np.sqrt(wc)[:, None] - a @ coef) ** 2).sum())
    return total, about


def _finite(a: np.ndarray) -> list[float | None]:
    """JSON-safe list: NaN and inf become None."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, dtype=float)]


def dem_log_runs(log: Path) -> list[tuple[Path, int | None]]:
    """The DEM logs of a run and of the runs it restarted from, each with the last step it counts for.

    A restarted run starts at the step of its checkpoint, a chunk end; what an
    earlier run wrote after that step (it was stopped later) is computed again,
    so each log counts up to the first step of the next one (None: all of it).
    """
    logs = run_logs(log)
    if not logs:
        raise RuntimeError(f"{log}: no such log")
    firsts: list[int] = []
    for f in logs[1:]:
        blocks = read_thermo(f)
        if not blocks:
            raise RuntimeError(f"{f}: no thermo output: the restarted run did not start")
        firsts.append(int(blocks[0]["Step"][0]))
    return list(zip(logs, [*firsts, None]))


def read_thermo_runs(log: Path) -> list[dict[str, np.ndarray]]:
    """``read_thermo`` of a run's DEM log and of those it restarted from (``dem_log_runs``), oldest first."""
    return [b for f, last in dem_log_runs(log) for b in read_thermo(f)
            if len(b["Step"]) and (last is None or b["Step"][-1] <= last)]


def _chunk_ends(log: Path) -> list[tuple[dict[str, np.ndarray], float, float]]:
    """Per ``OUTFLOW step S parcels N liquid L`` line of a run's DEM log (and of those it restarted from): the
    thermo block that ends at step S (before that chunk's deletion), N and L.

    Raises
    ------
    RuntimeError
        An OUTFLOW line without its thermo row, or no OUTFLOW line at all.
    """
    out = [(int(a), float(b), float(c)) for f, last in dem_log_runs(log) for a, b, c in
           re.findall(r"^OUTFLOW step (\d+) parcels (\S+) liquid (\S+)", f.read_text(errors="replace"), re.M)
           if last is None or int(a) <= last]
    if not out:
        raise RuntimeError(f"{log}: no OUTFLOW lines (did the run finish a chunk?)")
    ends = {int(b["Step"][-1]): b for b in read_thermo_runs(log)}
    missing = next((step for step, _, _ in out if step not in ends), None)
    if missing is not None:
        raise RuntimeError(f"{log}: no thermo row at step {missing} for its OUTFLOW line")
    return [(ends[step], n, liquid) for step, n, liquid in out]


def parcel_balance(log: Path) -> dict[str, Any]:
    """Parcels inserted against parcels in the DEM box + parcels deleted past the outlet, at every chunk end.

    A parcel that leaves the box any other way is gone without an error: LIGGGHTS' insertion fixes recount
    the atoms at every insertion, so ``thermo_modify lost error`` never sees it. This count does.

    Returns
    -------
    dict
        ``missing``: inserted - in the box - deleted per chunk end; ``max_missing`` its largest value and
        ``first_missing_time`` the first chunk end with parcels missing (None: none missing).
    """
    deleted, missing, times = 0.0, [], []
    for b, n, _ in _chunk_ends(log):
        inserted = float(b["insb[1]"][-1]) + float(b["insj[1]"][-1])
        missing.append(int(round(inserted - deleted - float(b["Atoms"][-1]))))  # the box holds those past the outlet
        times.append(float(b["Time"][-1]))
        deleted += n
    first = next((t for t, m in zip(times, missing) if m), None)
    return {"time": times, "missing": missing, "max_missing": max(missing), "first_missing_time": first}


def liquid_balance(log: Path, *, liquid_per_jet_parcel: float) -> dict[str, Any]:
    """Liquid injected against liquid in the DEM box + liquid that left, at every chunk end.

    Parameters
    ----------
    log
        ``dem/log.liggghts`` of the run (with those it restarted from).
    liquid_per_jet_parcel
        N_p M_f of one jet parcel [kg] (all jet parcels are inserted alike).

    Returns
    -------
    dict
        Per chunk: time, injected, in domain, left (cumulative); the largest
        |injected - in domain - left| relative to the liquid injected, the
        parcels that left, and the final values.
    """
    rows = []
    left = parcels = 0.0
    for b, n, liq_out in _chunk_ends(log):
        in_box = float(b["liq"][-1])  # before this chunk's deletion, past-outlet parcels included
        left += liq_out
        parcels += n
        rows.append((float(b["Time"][-1]), float(b["insj[1]"][-1]) * liquid_per_jet_parcel, in_box - liq_out, left,
                     parcels))
    t, inj, dom, lft, npl = (np.array(c) for c in zip(*rows))
    scale = max(float(inj.max()), 1e-300)
    return {"time": t.tolist(), "injected": inj.tolist(), "in_domain": dom.tolist(), "left": lft.tolist(),
            "parcels_left": npl.tolist(), "max_relative_error": float(np.abs(inj - dom - lft).max() / scale),
            "final": {"injected": float(inj[-1]), "in_domain": float(dom[-1]), "left": float(lft[-1]),
                      "parcels_left": float(npl[-1])}}


def monotone_toward(values: list[float | None], sems: list[float | None], target: list[float | None], *,
                    k: float = 3.0) -> dict[str, Any]:
    """Does values approach target monotonically along the list, within k standard errors?

    The gap g = values - target; a step is a violation when |g| grows by more
    than k times the combined standard error of the two cells.
    """
    g = np.array([np.nan if a is None or b is None else a - b for a, b in zip(values, target)])
    e = np.array([np.nan if s is None else s for s in sems])
    ok = np.isfinite(g)
    g, e = g[ok], np.nan_to_num(e[ok], nan=0.0)
    growth = np.abs(g[1:]) - np.abs(g[:-1])
    noise = k * np.sqrt(e[1:] ** 2 + e[:-1] ** 2)
    bad = np.nonzero(growth > noise)[0]
    return {"gap": g.tolist(), "violations": int(len(bad)), "worst_excess": float((growth - noise).max()) if len(g) > 1
            else 0.0, "first_gap": float(g[0]) if len(g) else float("nan"),
            "last_gap": float(g[-1]) if len(g) else float("nan")}


def decreasing(values: list[float | None], sems: list[float | None], *, k: float = 3.0) -> dict[str, Any]:
    """Does the profile decrease along the list, within k standard errors per step?"""
    v = np.array([np.nan if a is None else a for a in values])
    e = np.array([np.nan if s is None else s for s in sems])
    ok = np.isfinite(v)
    v, e = v[ok], np.nan_to_num(e[ok], nan=0.0)
    growth = v[1:] - v[:-1]
    noise = k * np.sqrt(e[1:] ** 2 + e[:-1] ** 2)
    return {"violations": int((growth > noise).sum()), "first": float(v[0]) if len(v) else float("nan"),
            "last": float(v[-1]) if len(v) else float("nan"), "cells": int(len(v))}


def equilibrium_distance(x: list[float], u: list[float | None], ueq: list[float | None], *,
                         gap0: float, fraction: float = 0.05) -> float | None:
    """First distance from the inlet where u - u_eq < fraction * gap0 (None if never)."""
    for xi, a, b in zip(x, u, ueq):
        if a is not None and b is not None and a - b < fraction * gap0:
            return float(xi)
    return None


def render_slice(slice_file: Path, png: Path, *, length: tuple[float, float, float], title: str,
                 vmax: float, feed_speed: float, far: float = 0.25) -> int:
    """Picture of the parcels of a thin slice at its last snapshot (matplotlib), in two panels with length axes:
    coloured by speed from 0 to ``vmax`` (the jet), and by the x-velocity less ``feed_speed`` on a symmetric
    scale set by the feed's parcels beyond ``far`` (their 99th percentile of |u_x - feed_speed|), which resolves
    the far field. Marker areas grow with the particles each parcel carries (as their square root); the jet's
    parcels (type 2) are drawn over the feed's.

    Returns the number of parcels drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, snap = read_dump(slice_file)[-1]
    inside = snap["x"] <= length[0]
    x, y = snap["x"][inside] * 100, snap["y"][inside] * 100
    vx = snap["vx"][inside]
    speed = np.sqrt(snap["vx"] ** 2 + snap["vy"] ** 2 + snap["vz"] ** 2)[inside]
    count = snap["f_pc"][inside]
    kind = snap["type"][inside]
    order = np.argsort(kind, kind="stable")   # the jet (type 2) last, on top
    # area in proportion to the square root of the particles carried: a jet parcel of a few particles stays
    # visible beside the feed's heavy ones
    area = 4.0 * np.clip(np.sqrt(count / np.median(count)), 0.2, 10.0) if count.size else count
    feed_far = (kind == 1) & (x >= far * 100)
    spread = float(np.percentile(np.abs(vx[feed_far] - feed_speed), 99)) if feed_far.any() else 0.0
    spread = spread if spread > 0 else 0.01 * max(feed_speed, 1.0)
    fig, axes = plt.subplots(2, 1, figsize=(12, 6.4), sharex=True)
    panels = ((speed, dict(cmap="turbo", vmin=0.0, vmax=vmax), "speed [m/s]"),
              (vx - feed_speed, dict(cmap="coolwarm", vmin=-spread, vmax=spread),
               f"x-velocity − feed speed {feed_speed:.3g} m/s [m/s]"))
    for ax, (value, norm, label) in zip(axes, panels):
        points = ax.scatter(x[order], y[order], c=value[order], s=area[order], linewidths=0, **norm)
        bar = fig.colorbar(points, ax=ax, pad=0.01, fraction=0.03)
        bar.set_label(label)
        ax.set(xlim=(0, length[0] * 100), ylim=(0, length[1] * 100), ylabel="height y [cm]", aspect="equal")
    axes[0].set_title(f"{title}: {int(inside.sum())} parcels, marker area ∝ √(particles per parcel)", fontsize=10)
    axes[1].set_title(f"the same, coloured by the x-velocity about the feed's (scale: 99 % of the feed's parcels "
                      f"beyond {far * 100:g} cm)", fontsize=9)
    axes[1].set_xlabel("distance from inlet x [cm]")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return int(inside.sum())
