"""Fits to profiles along a line: trends beyond their noise, and the approach to equilibrium as a fitted
decay length, not as the first cell centre below a threshold (which can only take the values of the cell
centres of its grid).

``fitted_trend`` says whether a profile rises or falls beyond its noise over a range of cells (a sum of
many small steps that a per-cell step check cannot see).

A profile y(x) that relaxes toward a known target t is fitted as y - t = A exp(-x / lambda) by weighted
least squares on log(y - t), over the leading points whose distance from the target stands above
their noise (``k`` standard errors). With sigma the standard error of y, the standard error of
log(y - t) is sigma / (y - t), which gives the weights. The fitted lambda (with its standard error)
is a continuous function of the data, so it converges with the grid at the order of the profile.

A profile that relaxes toward a level it finds itself (the droplets' share of the liquid, which falls
fast near the nozzle and then levels off) is fitted as y = c + A exp(-x / lambda) with c, A and lambda
free (`decay_to_plateau`).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = ["decay_length", "decay_to_plateau", "fitted_trend", "observed_order", "weighted_line"]


def weighted_line(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[float, float, float, float]:
    """Weighted least-squares line y = a + b x.

    Returns
    -------
    a, b, b_sem, chi2_per_dof
        ``b_sem`` = (sum_i w_i (x_i - x_w)^2)^(-1/2), the error propagated from independent points of
        variance 1 / w_i (not scaled by the residuals); ``chi2_per_dof`` the weighted residuals over
        n - 2 (NaN for two points).
    """
    wsum = float(w.sum())
    xw = float(w @ x) / wsum
    dx = x - xw
    sxx = float((w * dx) @ dx)
    if not sxx > 0:
        raise ValueError(f"weighted_line: x = {x.tolist()}: expected points at more than one position")
    b = float((w * dx) @ y) / sxx
    a = float(w @ y) / wsum - b * xw
    resid = y - a - b * x
    chi2 = float((w * resid) @ resid) / (len(x) - 2) if len(x) > 2 else float("nan")
    return a, b, 1.0 / math.sqrt(sxx), chi2


def decay_length(x: Sequence[float], y: Sequence[float | None], sem: Sequence[float | None] | None = None, *,
                 target: float | Sequence[float | None] = 0.0, k: float = 3.0, min_points: int = 3,
                 x_max: float | None = None) -> dict[str, Any]:
    """Fit y - target = A exp(-x / lambda) over the leading points that stand above the noise.

    Parameters
    ----------
    x
        Positions along the line [m], increasing.
    y
        Profile values (None or NaN where undefined: the fit stops there).
    sem
        Standard errors of y (None: unit weights; a point then counts as above the noise while
        y - target > 0).
    target
        The equilibrium the profile approaches: a number or a profile of the same length (e.g. u_eq);
        its standard error is not included.
    k
        A point is used while y - target > k sem; the fit takes the leading run of such points.
    min_points
        Fewer usable points give ``lambda`` None.
    x_max
        Ignore points beyond this position.

    Returns
    -------
    dict
        ``lambda`` [m] and ``lambda_sem`` (None if not fitted or if the slope is not negative by more
        than two standard errors), ``amplitude`` (A), ``points`` (used),
        ``x_range`` ([first, last] used), ``reduced_chi2`` of the fit (None with unit weights or
        two points), ``criterion`` (how points were chosen).
    """
    xa = np.asarray(x, dtype=float)
    ya = np.array([np.nan if v is None else v for v in y], dtype=float)
    if xa.shape != ya.shape or xa.ndim != 1:
        raise ValueError(f"decay_length: x and y: expected equal 1-d lengths, got {xa.shape} and {ya.shape}")
    ta = np.array([np.nan if v is None else v for v in np.broadcast_to(np.asarray(target, dtype=object), xa.shape)],
                  dtype=float)
    sa = (np.ones_like(xa) if sem is None else
          np.array([np.nan if v is None else v for v in sem], dtype=float))
    gap = ya - ta
    above = np.isfinite(gap) & np.isfinite(sa) & (gap > (k * sa if sem is not None else 0.0)) & (gap > 0)
    if sem is not None:
        above &= sa > 0
    if x_max is not None:
        above &= xa <= x_max
    n = int(np.argmin(above)) if not above.all() else len(above)  # the leading run
    out: dict[str, Any] = {"lambda": None, "lambda_sem": None, "amplitude": None, "points": n,
                           "x_range": [float(xa[0]), float(xa[n - 1])] if n else None, "reduced_chi2": None,
                           "criterion": f"leading points with y - target > {k:g} sem, fit of log(y - target)"}
    if n < max(2, min_points):
        return out
    w = (gap[:n] / sa[:n]) ** 2 if sem is not None else np.ones(n)
    c0, c1, c1_sem, red = weighted_line(xa[:n], np.log(gap[:n]), w)
    chi2 = red if n > 2 else None
    # with unit weights the error comes from the residuals; with sems it is scaled by chi2 > 1
    scale = (chi2 if sem is None else max(1.0, chi2)) if chi2 is not None else 1.0
    slope_sem = c1_sem * math.sqrt(scale)
    if not c1 < -2.0 * slope_sem:
        return out  # the profile does not decay significantly over these points
    lam = -1.0 / c1
    out.update({"lambda": float(lam), "lambda_sem": float(slope_sem * lam**2), "amplitude": float(math.exp(c0)),
                "reduced_chi2": chi2 if sem is not None else None})
    return out


def decay_to_plateau(x: Sequence[float], y: Sequence[float | None], sem: Sequence[float | None], *,
                     x_max: float | None = None, min_points: int = 5) -> dict[str, Any]:
    """Fit y = c + A exp(-x / lambda) (weighted by 1 / sem^2) over the defined points up to ``x_max``.

    For a given lambda the fit is linear in (c, A); lambda minimises chi^2 (golden-section search in
    log lambda between a tenth of the smallest spacing and ten times the fitted range). Its standard
    error comes from the curvature of chi^2 (Delta chi^2 = max(1, reduced chi^2)).

    Parameters
    ----------
    x, y, sem
        Positions [m], values and their standard errors (None/NaN: point left out).
    x_max
        Ignore points beyond this position.
    min_points
        Fewer usable points give ``lambda`` None.

    Returns
    -------
    dict
        ``lambda`` and ``lambda_sem`` [m], ``plateau`` (c), ``amplitude`` (A), ``points``,
        ``x_range``, ``reduced_chi2``; ``lambda`` None if fewer points, if A <= 0 (no decay) or if the
        best lambda lies at an end of the search range (the profile shows no length of its own).
    """
    xa = np.asarray(x, dtype=float)
    ya = np.array([np.nan if v is None else v for v in y], dtype=float)
    sa = np.array([np.nan if v is None else v for v in sem], dtype=float)
    if not (xa.shape == ya.shape == sa.shape) or xa.ndim != 1:
        raise ValueError(f"decay_to_plateau: x, y and sem: expected equal 1-d lengths, got {xa.shape}, "
                         f"{ya.shape}, {sa.shape}")
    use = np.isfinite(ya) & np.isfinite(sa) & (sa > 0)
    if x_max is not None:
        use &= xa <= x_max
    xs, ys, ws = xa[use], ya[use], 1.0 / sa[use] ** 2
    out: dict[str, Any] = {"lambda": None, "lambda_sem": None, "plateau": None, "amplitude": None,
                           "points": int(use.sum()), "x_range": [float(xs[0]), float(xs[-1])] if use.any() else None,
                           "reduced_chi2": None, "criterion": "weighted fit of c + A exp(-x / lambda)"}
    if len(xs) < max(4, min_points):
        return out

    def solve(lam: float) -> tuple[float, float, float]:
        a = np.column_stack([np.ones_like(xs), np.exp(-(xs - xs[0]) / lam)])
        coef = np.linalg.solve(a.T @ (ws[:, None] * a), a.T @ (ws * ys))
        return float(np.sum(ws * (ys - a @ coef) ** 2)), float(coef[0]), float(coef[1])

    lo, hi = math.log(0.1 * float(np.min(np.diff(xs)))), math.log(10.0 * float(xs[-1] - xs[0]))
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a_, b_ = lo, hi
    c_, d_ = b_ - g * (b_ - a_), a_ + g * (b_ - a_)
    fc, fd = solve(math.exp(c_))[0], solve(math.exp(d_))[0]
    for _ in range(80):
        if fc < fd:
            b_, d_, fd = d_, c_, fc
            c_ = b_ - g * (b_ - a_)
            fc = solve(math.exp(c_))[0]
        else:
            a_, c_, fc = c_, d_, fd
            d_ = a_ + g * (b_ - a_)
            fd = solve(math.exp(d_))[0]
    best = 0.5 * (a_ + b_)
    chi2, plateau, amp = solve(math.exp(best))
    red = chi2 / (len(xs) - 3)
    out.update(reduced_chi2=red, plateau=plateau)
    if amp <= 0 or best - lo < 1e-3 * (hi - lo) or hi - best < 1e-3 * (hi - lo):
        return out
    # curvature of chi^2 in lambda by central differences
    lam = math.exp(best)
    h = 1e-3 * lam
    curv = (solve(lam + h)[0] - 2.0 * chi2 + solve(lam - h)[0]) / h**2
    lam_sem = math.sqrt(2.0 * max(1.0, red) / curv) if curv > 0 else None
    out.update({"lambda": lam, "lambda_sem": lam_sem, "amplitude": amp * math.exp(xs[0] / lam)})
    return out


def fitted_trend(x: list[float], values: list[float | None], sems: list[float | None], *, log: bool = True,
                 k: float = 3.0) -> dict[str, Any]:
    """Weighted least-squares straight line through a profile, and whether it rises or falls beyond its noise.

    A per-cell step check (``decreasing``) weighs each step against the noise
    of its two cells, so a profile that rises by many small steps passes it;
    the slope of a line through all the cells sums those steps. The line is
    fitted to y = ln(value) (``log``) or y = value against x, each cell
    weighted by 1/s^2 with s its standard error (s = sem / value for ln), so
    that the noisy cells at the jet's front count little. The slope is linear
    in the cells' values; its standard error is the one propagated from
    their standard errors, taken as independent: (sum_i w_i (x_i -
    x_w)^2)^(-1/2), x_w the weighted mean position. It holds whether or not
    the profile is a straight line; ``chi2_per_dof`` says how far it is from one.

    Parameters
    ----------
    x
        Cell positions [m].
    values, sems
        The profile's means and standard errors (``centreline_profiles``);
        cells whose value is None are left out, the others need a standard
        error > 0.
    log
        Fit ln(value) (a relative rate [1/m]) instead of the value.
    k
        Standard errors the slope must pass to count as a rise or a fall.

    Returns
    -------
    dict
        ``slope`` [1/m for ln, value/m otherwise], ``slope_sem``, ``z`` =
        slope / slope_sem, ``rises`` (z > k), ``falls`` (z < -k), ``cells``,
        ``x_first``, ``x_last``, ``chi2_per_dof`` of the residuals, and
        ``change``: the fitted ratio (ln) or difference (value) between the
        last and the first fitted cell.

    Examples
    --------
    >>> t = fitted_trend([0.0, 1.0, 2.0], [1.0, 0.5, 0.25], [0.01, 0.005, 0.0025])
    >>> round(t["slope"], 4), round(t["change"], 4), t["falls"], t["rises"]
    (-0.6931, 0.25, True, False)
    """
    if not (len(x) == len(values) == len(sems)):
        raise ValueError(f"fitted_trend: x, values and sems have lengths {len(x)}, {len(values)}, {len(sems)}: "
                         "expected one of each per cell")
    if not k > 0:
        raise ValueError(f"fitted_trend: k = {k}: expected a positive number of standard errors")
    cells = [(float(xi), v, s) for xi, v, s in zip(x, values, sems) if v is not None]
    if len(cells) < 3:
        raise ValueError(f"fitted_trend: {len(cells)} cells with a value: expected at least 3 for a trend")
    for xi, v, s in cells:
        if s is None or not (math.isfinite(s) and s > 0):
            raise ValueError(f"fitted_trend: cell at x = {xi} has standard error {s}: expected a finite value > 0")
        if log and not v > 0:
            raise ValueError(f"fitted_trend: cell at x = {xi} has value {v}: expected > 0 with log = True")
    xs = np.array([c[0] for c in cells])
    v = np.array([c[1] for c in cells], dtype=float)
    s = np.array([c[2] for c in cells], dtype=float)
    y, sy = (np.log(v), s / v) if log else (v, s)
    if not np.ptp(xs) > 0:
        raise ValueError(f"fitted_trend: x = {xs.tolist()}: expected cells at more than one position")
    _, slope, se, chi2 = weighted_line(xs, y, 1.0 / sy**2)
    z = slope / se
    span = float(xs[-1] - xs[0])
    return {"slope": slope, "slope_sem": se, "z": z, "rises": bool(z > k), "falls": bool(z < -k),
            "cells": len(cells), "x_first": float(xs[0]), "x_last": float(xs[-1]), "chi2_per_dof": chi2,
            "change": float(math.exp(slope * span)) if log else slope * span}


def observed_order(h: Sequence[float], f: Sequence[float]) -> float | None:
    """The order p of f(h) = f0 + C h^p through three grids h[0] > h[1] > h[2] (any refinement ratios): the
    root of (f0 - f1)/(f1 - f2) = (h0^p - h1^p)/(h1^p - h2^p) in [0.05, 10]; None if the differences change
    sign (no monotone convergence) or no root lies there."""
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 == 0 or d2 == 0 or (d1 > 0) != (d2 > 0):
        return None
    target = d1 / d2

    def g(p: float) -> float:
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - target

    lo, hi = 0.05, 10.0
    if g(lo) * g(hi) > 0:
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
