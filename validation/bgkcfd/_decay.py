"""Decay lengths of profiles along a line: the approach to equilibrium as a fitted length, not as the
first cell centre below a threshold (which can only take the values of the cell centres of its grid).

A profile y(x) that relaxes toward a target t is fitted as y - t = A exp(-x / lambda) by weighted
least squares on log(y - t), over the leading points whose distance from the target stands above
their noise (``k`` standard errors). With sigma the standard error of y, the standard error of
log(y - t) is sigma / (y - t), which gives the weights. The fitted lambda (with its standard error)
is a continuous function of the data, so it converges with the grid at the order of the profile.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = ["decay_length"]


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
