"""The cell-to-cell pattern of the solid fraction on the channel's axis, and what it is made of.

Two solid fractions describe the centreline cells of a run of ``cases/channel-injection``:

* ``theta_p``, the fix's (``profiles.theta_p``): the volume N_p V_p of the parcels that ``fix bgk/collision``
  put in the cell (the CFD cell of the parcel's centre at its last exchange), over the cell volume;
* ``theta_cfd``, bgkParcelFoam's ``thetaParcels``: each parcel's volume spread over the cells by the
  solver's volume-fraction kernel (``divided``: sub-points of a sphere of the smoothing length), which the
  gas and the particle stress see; written at the CFD's write times.

`axis_pattern` puts both side by side and measures what makes a cell-to-cell alternation of theta_p:

* the odd-even amplitude of a time-mean profile (`odd_even`), with the amplitude that the noise of its
  time mean alone would give;
* the parcels' distribution within the cells (`within_cell_distribution`): is the volume piled up at the
  cell faces, and how fast are the parcels there;
* how the parcel structure on the axis moves between snapshots (`carried_structure`): it stands still, or
  it is carried with the parcels at their speed u;
* what the time mean of snapshots taken every T keeps of a structure carried at u (`layer_train`): its
  component of wavelength lambda = u T is at the same place in every snapshot, so the time mean keeps it as
  if it stood still. On a grid whose 2 dx is near u T that component is a cell-to-cell alternation of the
  time-mean profile. A pattern that does stand still needs the parcels' velocity (or their flux across the
  flow) to alternate as much as theta_p does: the relative odd-even amplitudes of theta_p and u_eq tell the
  two apart.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ._channel import Column, Snapshots, _finite, batch_stats, cell_snapshot
from ._foam_fields import read_cell_field, write_times

__all__ = ["ODD_EVEN_DEFINITION", "axis_pattern", "carried_structure", "cfd_axis_series", "layer_train",
           "odd_even", "odd_even_amplitude", "odd_even_residual", "snapshot_interval", "within_cell_distribution"]

ODD_EVEN_DEFINITION = ("mean over the centreline cells k with x_k >= from_x and both neighbours defined of "
                       "|q_k - (q_(k-1) + q_(k+1))/2| of the time-mean profile q")
ODD_EVEN_NOISE_DEFINITION = ("the odd-even amplitude that noise alone would give: mean over the same cells of "
                             "sqrt(2/pi) x the standard error (batch means of the snapshots) of the time mean of "
                             "q_k - (q_(k-1) + q_(k+1))/2")
LAYER_TRAIN_DEFINITION = ("C(lambda) = sum N_p V_p exp(2 pi i x / lambda) / sum N_p V_p over the parcels whose "
                          "centres are in the centreline cells' cross-section at x >= from_x, per snapshot; "
                          "mean_amplitude = |time mean of C| (what the time mean of the snapshots keeps), "
                          "snapshot_amplitude = rms of |C|, noise = snapshot_amplitude / sqrt(snapshots) (what "
                          "it keeps of a structure at an independent place in every snapshot); carried: lambda "
                          "= u T, the parcels' volume-weighted x velocity u there times the snapshot interval T "
                          "(a structure carried at u is at the same place in every snapshot); two_cells: "
                          "lambda = 2 dx")
CARRIED_DEFINITION = ("the parcel volume in the centreline cells' cross-section, in slabs of dx/20, relative to "
                      "its far-field mean, per snapshot; correlation of each snapshot's variation with the next "
                      "one's shifted downstream by s, over the far field: shift = the s of the largest "
                      "correlation (0: the structure stands still; u T: it is carried with the parcels), speed "
                      "= shift / T")


def odd_even_residual(profile: np.ndarray) -> np.ndarray:
    """q_k - (q_(k-1) + q_(k+1))/2 of a profile along its last axis; NaN at both ends and next to an undefined
    value.

    Examples
    --------
    >>> odd_even_residual(np.array([1.0, 0.0, 1.0, 0.0])).tolist()
    [nan, -1.0, 1.0, nan]
    """
    q = np.asarray(profile, dtype=float)
    out = np.full(q.shape, np.nan)
    out[..., 1:-1] = q[..., 1:-1] - 0.5 * (q[..., :-2] + q[..., 2:])
    return out


def _far_cells(x: np.ndarray, from_x: float) -> np.ndarray:
    return np.asarray(x, dtype=float) >= from_x - 1e-12


def odd_even_amplitude(profile: np.ndarray | list[float | None], x: np.ndarray | list[float], *,
                       from_x: float) -> float | None:
    """The odd-even amplitude of a profile (`ODD_EVEN_DEFINITION`); None without a cell to measure.

    Parameters
    ----------
    profile
        Values per cell (None or NaN where undefined).
    x
        Cell centres [m].
    from_x
        The cells from here on count [m].

    Examples
    --------
    >>> x = np.arange(8) + 0.5
    >>> round(odd_even_amplitude(0.4 + 0.05 * (-1.0) ** np.arange(8), x, from_x=0.0), 12)
    0.1
    >>> round(odd_even_amplitude(0.4 + 0.01 * x, x, from_x=0.0), 12)
    0.0
    """
    q = np.array([np.nan if v is None else v for v in profile], dtype=float)
    r = odd_even_residual(q)[_far_cells(np.asarray(x), from_x)]
    r = r[np.isfinite(r)]
    return float(np.abs(r).mean()) if r.size else None


def odd_even(series: np.ndarray, x: np.ndarray | list[float], *, from_x: float, batches: int = 5) -> dict[str, Any]:
    """Odd-even amplitude of the time mean of a [sample, cell] series, against its noise.

    Parameters
    ----------
    series
        [sample, cell] values, NaN where undefined.
    x
        Cell centres [m].
    from_x
        The cells from here on count [m].
    batches
        Consecutive batches for the standard error (`batch_stats`; fewer samples: one batch each).

    Returns
    -------
    dict
        ``amplitude`` (`odd_even_amplitude` of the time mean), ``noise`` (`ODD_EVEN_NOISE_DEFINITION`; None
        from fewer than two samples), ``relative`` (amplitude over the mean of q in those cells),
        ``sample_amplitude`` (the mean over the samples of each one's odd-even amplitude), ``cells`` and
        ``samples``.
    """
    s = np.asarray(series, dtype=float)
    groups = max(1, min(batches, s.shape[0]))
    mean = batch_stats(s, batches=groups)[0]
    amplitude = odd_even_amplitude(mean, x, from_x=from_x)
    far = _far_cells(np.asarray(x), from_x)
    cells = far & np.isfinite(odd_even_residual(mean))
    sem = batch_stats(odd_even_residual(s), batches=groups)[1][cells]
    noise = float(math.sqrt(2.0 / math.pi) * np.nanmean(sem)) if np.isfinite(sem).any() else None
    level = float(np.nanmean(mean[far])) if np.isfinite(mean[far]).any() else None
    relative = None if amplitude is None or not level else amplitude / abs(level)
    each = [a for row in s if (a := odd_even_amplitude(row, x, from_x=from_x)) is not None]
    return {"amplitude": amplitude, "noise": noise, "relative": relative,
            "sample_amplitude": float(np.mean(each)) if each else None, "cells": int(cells.sum()),
            "samples": int(s.shape[0])}


def cfd_axis_series(cfd_dir: Path, column: Column, field: str, *, t_from: float) -> tuple[list[float], np.ndarray]:
    """A field of the CFD in the centreline cells at its write times from ``t_from``.

    Returns
    -------
    tuple
        The write times [s] and the values, [time, cell] (no rows when the case never wrote the field).
    """
    cells = int(np.prod(column.cells))
    found = write_times(cfd_dir, field, t_from=t_from)
    rows = [read_cell_field(path, cells)[column.ids] for _, path in found]
    return [t for t, _ in found], np.array(rows).reshape(len(rows), len(column.ids))


def _in_column(snap: dict[str, np.ndarray], column: Column, from_x: float) -> np.ndarray:
    """Parcels whose centres lie in the centreline cells' cross-section at from_x <= x < the outlet."""
    ylo, yhi, zlo, zhi = column.cross_section
    return ((snap["y"] >= ylo) & (snap["y"] < yhi) & (snap["z"] >= zlo) & (snap["z"] < zhi)
            & (snap["x"] >= from_x) & (snap["x"] < column.length[0]))


def _volume(snap: dict[str, np.ndarray]) -> np.ndarray:
    """N_p V_p of each parcel [m^3]."""
    return snap["f_pc"] * 4.0 / 3.0 * math.pi * snap["radius"] ** 3


def within_cell_distribution(snapshots: Snapshots, column: Column, *, from_x: float,
                             bins: int = 10) -> dict[str, Any]:
    """Where in their cells the parcels of the centreline column are, and how fast, over all snapshots.

    The parcels whose centres are in the column's cross-section at x >= ``from_x`` are sorted by their
    position within the cell, (x mod dx) / dx, into ``bins`` slabs.

    Returns
    -------
    dict
        ``bin_centres``; per slab ``volume_share`` (the slab's share of the parcel volume times ``bins``: 1
        everywhere when the volume is spread evenly), the volume-weighted means of the parcels' ``u_x``, of
        the gas x velocity at them (``u_gas_x``, the CFD's answer, ``f_cfd[2]``) and of the u_eq x of the cell
        the fix put them in (``u_eq_x``); ``volume_share_range`` (the smallest and largest share), and
        ``behind_share``: the share of the volume whose fix cell is not the cell of the parcel's position (the
        cell of an older position: the fix's cells are those of the last exchange), with ``behind_cells``, the
        volume-weighted mean of (position cell - fix cell) over those parcels.
    """
    dx = column.cell_length
    volume, ux, gas, ueq = (np.zeros(bins) for _ in range(4))
    behind = total = moved = 0.0
    for _, snap in snapshots:
        sel = _in_column(snap, column, from_x)
        x, w = snap["x"][sel], _volume(snap)[sel]
        b = np.minimum((((x / dx) % 1.0) * bins).astype(int), bins - 1)
        volume += np.bincount(b, weights=w, minlength=bins)
        ux += np.bincount(b, weights=w * snap["vx"][sel], minlength=bins)
        gas += np.bincount(b, weights=w * snap["f_cfd[2]"][sel], minlength=bins)
        ueq += np.bincount(b, weights=w * snap["f_bgk[3]"][sel], minlength=bins)
        fix_cell = snap["f_bgk[1]"][sel].astype(int) - int(column.ids[0])
        assigned = snap["f_bgk[1]"][sel] >= 0
        shift = np.floor(x / dx).astype(int) - fix_cell
        off = assigned & (shift != 0)
        behind += float(w[off].sum())
        moved += float((w * shift)[off].sum())
        total += float(w[assigned].sum())
    with np.errstate(invalid="ignore", divide="ignore"):
        share = volume / volume.sum() * bins
        out = {"bins": bins, "bin_centres": ((np.arange(bins) + 0.5) / bins).tolist(),
               "volume_share": [float(v) for v in share],
               "volume_share_range": [float(share.min()), float(share.max())],
               "u_x": [float(v) for v in ux / volume], "u_gas_x": [float(v) for v in gas / volume],
               "u_eq_x": [float(v) for v in ueq / volume],
               "behind_share": behind / total if total > 0 else None,
               "behind_cells": moved / behind if behind > 0 else None}
    return out


def _coefficients(x: np.ndarray, w: np.ndarray, wavelengths: np.ndarray) -> np.ndarray:
    """sum w exp(2 pi i x / lambda) / sum w for each wavelength."""
    if not w.sum() > 0:
        return np.full(len(wavelengths), np.nan + 0j)
    return np.exp(2j * math.pi * np.outer(x, 1.0 / wavelengths)).T @ w / w.sum()


def snapshot_interval(snapshots: Snapshots) -> float:
    """The time between two snapshots [s] (ValueError unless they are evenly spaced)."""
    times = np.array([t for t, _ in snapshots])
    if len(times) < 2:
        raise ValueError(f"{len(times)} snapshots: expected at least two for their interval")
    steps = np.diff(times)
    if np.ptp(steps) > 1e-9 * max(1.0, float(steps.mean())):
        raise ValueError(f"snapshots at uneven intervals ({steps.min():g} to {steps.max():g} s)")
    return round(float(steps.mean()), 12)


def layer_train(snapshots: Snapshots, column: Column, *, from_x: float, scan: int = 400) -> dict[str, Any]:
    """What the time mean of the snapshots keeps of the parcel structure on the axis (`LAYER_TRAIN_DEFINITION`).

    Parameters
    ----------
    snapshots
        The column snapshots, evenly spaced in time.
    column
        The centreline cells.
    from_x
        The parcels from here to the outlet count [m].
    scan
        Wavelengths scanned for the largest mean amplitude, from 0.4 times the smaller of u T and 2 dx to 1.6
        times the larger.

    Returns
    -------
    dict
        ``period`` T [s], ``speed`` u [m/s], ``cell_length`` dx [m]; ``carried`` (lambda = u T) and
        ``two_cells`` (lambda = 2 dx): ``wavelength``, ``mean_amplitude``, ``snapshot_amplitude``, ``noise``;
        ``largest``: the scanned wavelength of the largest mean amplitude and that amplitude.
    """
    period = snapshot_interval(snapshots)
    parcels = []
    for _, snap in snapshots:
        sel = _in_column(snap, column, from_x)
        parcels.append((snap["x"][sel], _volume(snap)[sel], snap["vx"][sel]))
    weights = np.concatenate([w for _, w, _ in parcels])
    speed = float(np.concatenate([w * v for _, w, v in parcels]).sum() / weights.sum())
    dx = column.cell_length
    carried, two_cells = speed * period, 2.0 * dx
    grid = np.linspace(0.4 * min(carried, two_cells), 1.6 * max(carried, two_cells), scan)
    wavelengths = np.concatenate([[carried, two_cells], grid])
    c = np.array([_coefficients(x, w, wavelengths) for x, w, _ in parcels])
    mean_amplitude = np.abs(c.mean(axis=0))
    snapshot_amplitude = np.sqrt((np.abs(c) ** 2).mean(axis=0))
    noise = snapshot_amplitude / math.sqrt(len(c))

    def at(k: int) -> dict[str, float]:
        return {"wavelength": float(wavelengths[k]), "mean_amplitude": float(mean_amplitude[k]),
                "snapshot_amplitude": float(snapshot_amplitude[k]), "noise": float(noise[k])}

    top = 2 + int(np.argmax(mean_amplitude[2:]))
    return {"period": period, "speed": speed, "cell_length": dx, "snapshots": len(c), "carried": at(0),
            "two_cells": at(1), "largest": {"wavelength": float(wavelengths[top]),
                                            "mean_amplitude": float(mean_amplitude[top])}}


def carried_structure(snapshots: Snapshots, column: Column, *, from_x: float,
                      bins_per_cell: int = 20) -> dict[str, Any]:
    """How the parcel structure on the axis moves from one snapshot to the next.

    Per snapshot, the parcels' volume in the column's cross-section is binned along x (``bins_per_cell``
    slabs a cell) and taken relative to its mean over the far field (x >= ``from_x``). The correlation of
    each snapshot's variation with the next one's shifted downstream by s is largest at the distance the
    structure moved in one snapshot interval T: 0 for a pattern that stands still, u T for one carried
    with the parcels.

    Returns
    -------
    dict
        ``period`` T [s]; ``shift`` s of the largest correlation [m] (searched from -1 to 3 u T) and
        ``speed`` = s / T; ``correlation`` at that shift and ``correlation_unshifted`` (s = 0); ``parcel_speed``
        u (volume-weighted mean x velocity of the parcels there); ``pairs`` of snapshots.
    """
    period = snapshot_interval(snapshots)
    length = column.length[0]
    width = column.cell_length / bins_per_cell
    n = int(round(length / width))
    x = (np.arange(n) + 0.5) * width
    far = x >= from_x
    rows, moved, weight = [], 0.0, 0.0
    for _, snap in snapshots:
        sel = _in_column(snap, column, 0.0)
        w = _volume(snap)[sel]
        h = np.bincount(np.minimum((snap["x"][sel] / width).astype(int), n - 1), weights=w, minlength=n)
        rows.append(h / h[far].mean() - 1.0 if h[far].mean() > 0 else np.zeros(n))
        far_parcels = snap["x"][sel] >= from_x
        moved += float((w * snap["vx"][sel])[far_parcels].sum())
        weight += float(w[far_parcels].sum())
    variation = np.array(rows)
    speed = moved / weight
    shifts = np.arange(-int(round(speed * period / width)), int(round(3 * speed * period / width)) + 1)
    reach = shifts.max()
    base = np.nonzero(far)[0]
    base = base[base + reach < n]
    before, after = variation[:-1], variation[1:]

    def correlation(shift: int) -> float:
        a, b = before[:, base], after[:, base + shift]
        return float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum()))

    values = np.array([correlation(int(k)) for k in shifts])
    best = int(np.argmax(values))
    return {"period": period, "shift": float(shifts[best] * width), "speed": float(shifts[best] * width / period),
            "correlation": float(values[best]), "correlation_unshifted": correlation(0),
            "parcel_speed": speed, "pairs": len(before)}


def _largest(profile: np.ndarray, x: np.ndarray, far: np.ndarray) -> dict[str, float | None]:
    values = np.where(far & np.isfinite(profile), profile, -np.inf)
    k = int(np.argmax(values))
    return {"value": float(values[k]), "x": float(x[k])} if np.isfinite(values[k]) else {"value": None, "x": None}


def _profile_record(times: list[float], series: np.ndarray) -> dict[str, Any]:
    """Time mean, standard error and samples per cell of a [time, cell] series (batch means, at most five)."""
    mean, sem, samples = batch_stats(series, batches=max(1, min(5, len(times))))
    return {"times": times, "mean": _finite(mean), "sem": _finite(sem), "samples": samples.tolist()}


def axis_pattern(snapshots: Snapshots, column: Column, *, cfd_dir: Path, from_x: float, closepack: float,
                 rho_s: float, rho_l: float) -> dict[str, Any]:
    """The two solid fractions on the axis side by side, their odd-even amplitudes, and what the pattern is.

    Parameters
    ----------
    snapshots
        The column snapshots of the averaging window (`column_snapshots`), evenly spaced in time.
    column
        The centreline cells.
    cfd_dir
        The run's OpenFOAM case (its time folders hold ``thetaParcels`` and, with a particle stress,
        ``tauPacking``).
    from_x
        The far field: the cells from here to the outlet [m].
    closepack
        The close pack of the collision model (theta_p beyond it is reported).
    rho_s, rho_l
        Solid and liquid densities (`cell_snapshot`).

    Returns
    -------
    dict
        ``definition`` of every measure; ``theta_cfd`` and ``tau_packing`` (None: not written, and then no
        theta_cfd entries below either) profiles on
        the axis (``times``, ``mean``, ``sem``, ``samples``); ``far_field``, per fraction (``theta_p``,
        ``theta_cfd``): the ``far_mean``, the ``largest`` time mean in the far field (``value``, ``x``) and the largest single value
        there (``largest_sample``), and ``above_closepack`` (the share of far-field cell samples above
        close pack); ``odd_even`` of theta_p, theta_cfd and u_eq (`odd_even`); ``per_write``: at each CFD write
        time, the far field's largest theta_p (the snapshot at that time) and theta_cfd, their correlation over
        the far-field cells and their odd-even amplitudes; ``within_cell`` (`within_cell_distribution`);
        ``layer_train`` (`layer_train`) and ``carried`` (`carried_structure`).
    """
    x = column.x
    far = _far_cells(x, from_x)
    per = [cell_snapshot(snap, column, rho_s, rho_l) for _, snap in snapshots]
    theta_p = np.array([p["theta_p"] for p in per], dtype=float)
    u_eq = np.array([p["u_eq"] for p in per], dtype=float)
    times_cfd, theta_cfd = cfd_axis_series(cfd_dir, column, "thetaParcels", t_from=snapshots[0][0])
    times_tau, tau = cfd_axis_series(cfd_dir, column, "tauPacking", t_from=snapshots[0][0])
    def fraction(series: np.ndarray) -> dict[str, Any]:
        mean = np.nanmean(series, axis=0)
        values = series[:, far]
        values = values[np.isfinite(values)]
        return {"far_mean": float(np.nanmean(mean[far])), "largest": _largest(mean, x, far),
                "largest_sample": float(values.max()), "above_closepack": float((values > closepack).mean())}

    snapshot_at = {round(t, 9): k for k, (t, _) in enumerate(snapshots)}
    per_write = []
    for k, t in enumerate(times_cfd):
        row: dict[str, Any] = {"time": t, "theta_cfd_largest": float(np.nanmax(theta_cfd[k, far])),
                               "theta_cfd_odd_even": odd_even_amplitude(theta_cfd[k], x, from_x=from_x)}
        j = snapshot_at.get(round(t, 9))
        if j is not None:
            ok = far & np.isfinite(theta_p[j])
            row.update(theta_p_largest=float(np.nanmax(theta_p[j, far])),
                       theta_p_odd_even=odd_even_amplitude(theta_p[j], x, from_x=from_x),
                       correlation=float(np.corrcoef(theta_p[j, ok], theta_cfd[k, ok])[0, 1]))
        per_write.append(row)
    return {
        "definition": {
            "theta_p": "the fix's: N_p V_p of the parcels in the cell the fix put them in, over the cell volume "
                       "(profiles.theta_p)",
            "theta_cfd": "bgkParcelFoam's thetaParcels of the centreline cells (the volume-fraction kernel's), at "
                         "the CFD's write times in the averaging window",
            "odd_even": ODD_EVEN_DEFINITION, "odd_even_noise": ODD_EVEN_NOISE_DEFINITION,
            "odd_even_relative": "the odd-even amplitude over the far-field mean of q: a pattern that stands "
                                 "still needs that of u_eq as large as theta_p's (or a flux across the flow)",
            "layer_train": LAYER_TRAIN_DEFINITION, "carried": CARRIED_DEFINITION,
            "within_cell": "parcels in the centreline cells' cross-section at x >= from_x, by their position in "
                           "the cell (x mod dx)/dx; volume_share: the slab's share of the volume times the slabs "
                           "(1: even); behind_share: the volume share of parcels that the fix counted in another "
                           "cell than that of their position (the cell of the exchange before)"},
        "from_x": from_x, "closepack": closepack,
        "theta_cfd": _profile_record(times_cfd, theta_cfd) if times_cfd else None,
        "tau_packing": _profile_record(times_tau, tau) if times_tau else None,
        "far_field": {"theta_p": fraction(theta_p), "theta_cfd": fraction(theta_cfd) if times_cfd else None},
        "odd_even": {"theta_p": odd_even(theta_p, x, from_x=from_x),
                     "theta_cfd": odd_even(theta_cfd, x, from_x=from_x) if times_cfd else None,
                     "u_eq": odd_even(u_eq, x, from_x=from_x)},
        "per_write": per_write,
        "within_cell": within_cell_distribution(snapshots, column, from_x=from_x),
        "layer_train": layer_train(snapshots, column, from_x=from_x),
        "carried": carried_structure(snapshots, column, from_x=from_x),
    }
