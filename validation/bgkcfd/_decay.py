"""Decay lengths of profiles along a line: the approach to equilibrium as a fitted length, not as the
first cell centre below a threshold (which can only take the values of the cell centres of its grid).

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

__all__ = ["decay_length", "decay_to_plateau"]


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
    xs, ls = xa[:n], np.log(gap[:n])
    w = (gap[:n] / sa[:n]) ** 2 if sem is not None else np.ones(n)
    a = np.column_stack([np.ones(n), xs])
    cov = np.linalg.inv(a.T @ (w[:, None] * a))
    c0, c1 = cov @ (a.T @ (w * ls))
    resid = ls - (c0 + c1 * xs)
    chi2 = float(np.sum(w * resid**2) / (n - 2)) if n > 2 else None
    # with unit weights the covariance comes from the residuals; with sems it is scaled by chi2 > 1
    scale = (chi2 if sem is None else max(1.0, chi2)) if chi2 is not None else 1.0
    slope_sem = math.sqrt(cov[1, 1] * scale)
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
