"""An independent numpy implementation of one collision step (Eqs. 4-19, 53-57),
written from docs/model.md, used as the tests' oracle.

It follows the equations literally (Eq. 55, 56, 57 as written), not the fix's
rearranged convex-combination form, so agreement checks the algebra too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Parcels:
    count: np.ndarray          # N_p (n,)
    solid: np.ndarray          # M_s (n,)
    film: np.ndarray           # M_f,i (n, NS)
    velocity: np.ndarray       # u (n, 3)
    temp: np.ndarray | None    # T_f (n,) or None


@dataclass
class Model:
    solid_density: float
    film_density: np.ndarray   # (NS,)
    cp: np.ndarray | None      # (NS,) or None
    closepack: float = 0.58
    k_solid: float = 0.01
    k_liquid: float = 0.1
    ratio: float = 4.0
    tau_fixed: tuple[float, float] | None = None


def cell_index(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: tuple[int, int, int]) -> np.ndarray:
    """Linear cell id, i + nx (j + ny k), for periodic boxes."""
    n_arr = np.array(n)
    ijk = np.floor((x - lo) / (hi - lo) * n_arr).astype(int) % n_arr
    return ijk[:, 0] + n[0] * (ijk[:, 1] + n[1] * ijk[:, 2])


def volume(p: Parcels, m: Model) -> np.ndarray:
    return p.solid / m.solid_density + (p.film / m.film_density).sum(axis=1)


def cell_state(p: Parcels, m: Model, cell_volume: float) -> dict[str, float | np.ndarray]:
    """Old-time quantities of one cell (all parcels of `p` are in it)."""
    mass = p.solid + p.film.sum(axis=1)
    nm = p.count * mass
    m_tot = nm.sum()
    u_eq = (nm[:, None] * p.velocity).sum(axis=0) / m_tot
    u_rms = np.sqrt((nm * ((p.velocity - u_eq) ** 2).sum(axis=1)).sum() / m_tot)
    vol = volume(p, m)
    r = np.cbrt(3.0 * vol / (4.0 * np.pi))
    theta_p = (p.count * vol).sum() / cell_volume
    theta_s = (p.count * p.solid / m.solid_density).sum() / cell_volume
    theta_cp = min(m.closepack * theta_p / theta_s, 1.0) if theta_s > 0 else 1.0
    r32 = (p.count * r**3).sum() / (p.count * r**2).sum()
    core = p.solid > 0
    ns = p.film.shape[1]
    solid_total = (p.count * p.solid)[core].sum()
    phi_i = (p.count[core, None] * p.film[core]).sum(axis=0) / solid_total if solid_total > 0 else np.zeros(ns)
    t_eq = None
    if p.temp is not None and m.cp is not None:
        cap = (p.film[core] * m.cp).sum(axis=1) * p.count[core]
        t_eq = (cap * p.temp[core]).sum() / cap.sum() if cap.sum() > 0 else 0.0
    return dict(u_eq=u_eq, u_rms=u_rms, theta_p=theta_p, theta_s=theta_s, theta_cp=theta_cp, r32=r32,
                phi_i=phi_i, t_eq=t_eq, solid_total=solid_total,
                phi=(p.count * p.film.sum(axis=1)).sum() / solid_total if solid_total > 0 else np.inf)


def weights(p: Parcels, m: Model, dt: float, cell_volume: float) -> tuple[float, float]:
    """beta_n, beta_t of Eqs. 53-54 (with Eqs. 11-13, 36, 61 unless tau is fixed)."""
    s = cell_state(p, m, cell_volume)
    if m.tau_fixed is not None:
        tau_u, tau_t = m.tau_fixed
    else:
        if s["u_rms"] == 0:
            return 1.0, 0.0
        freq = (np.inf if s["theta_p"] >= s["theta_cp"] else
                s["u_rms"] / s["r32"] * s["theta_p"] * s["theta_cp"] / (s["theta_cp"] - s["theta_p"]))
        phi = s["phi"]
        k_sum = m.k_liquid if np.isinf(phi) else (m.k_solid + phi * m.k_liquid) / (1 + phi)
        k_t = k_sum / m.ratio
        k_u = k_sum - k_t
        if np.isinf(freq):
            return 0.0, 1.0
        tau_u, tau_t = 1 / (freq * k_u), 1 / (freq * k_t)
    x, y = dt / tau_u, dt / tau_t
    return 1.0 / (1.0 + x + y), y / (1.0 + y)


def step_cell(p: Parcels, m: Model, dt: float, cell_volume: float) -> Parcels:
    """One collision step of the parcels of one cell, Eqs. 55-57 as written."""
    if len(p.count) < 2:
        return p
    s = cell_state(p, m, cell_volume)
    beta_n, beta_t = weights(p, m, dt, cell_volume)
    exchange = (p.solid > 0) & (s["solid_total"] > 0)
    bt = np.where(exchange, beta_t, 0.0)  # no film exchange: film kept (docs/model.md, section 6)
    phi_ms = s["phi_i"][None, :] * p.solid[:, None]
    film_new = np.where(exchange[:, None], (1 - bt[:, None]) * p.film + bt[:, None] * phi_ms, p.film)  # Eq. 55
    m_old = p.solid + p.film.sum(axis=1)
    m_new = p.solid + film_new.sum(axis=1)
    eq_mass = np.where(exchange, p.solid + phi_ms.sum(axis=1), m_old)
    mom = (beta_n * m_old[:, None] * p.velocity + (1 - beta_n - bt)[:, None] * m_old[:, None] * s["u_eq"]
           + bt[:, None] * eq_mass[:, None] * s["u_eq"])                                        # Eq. 56
    v_new = mom / m_new[:, None]
    t_new = None
    if p.temp is not None and m.cp is not None:
        h_old = (p.film * m.cp).sum(axis=1) * p.temp
        h_eq = (phi_ms * m.cp).sum(axis=1) * (s["t_eq"] or 0.0)
        h_new = (1 - bt) * h_old + bt * h_eq                                                    # Eq. 57
        cap_new = (film_new * m.cp).sum(axis=1)
        t_new = np.where(exchange & (cap_new > 0), h_new / np.where(cap_new > 0, cap_new, 1.0), p.temp)
    return Parcels(p.count, p.solid, film_new, v_new, t_new)
