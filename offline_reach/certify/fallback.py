"""F: the states from which the fallback, applied from now on, keeps l >= 0 for ever.

Why it exists: a one-period cell abstraction cannot see the fallback make
progress. In 50 ms the fallback raises rel_speed by at most ~0.27 m/s, less than a
0.5 m/s cell, so the successor box always overlaps its own cell and, with
r < 0, the next lower gap cell: the abstract gap can fall a cell per period for
ever, and the greatest fixed point loses every closing state (measured:
docs/certify.md). F is the fallback's own infinite-horizon invariant, bounded in
closed form, and serves the game as its terminal set.

The bound.  The fallback's command depends on the measured ego speed only
(limiter: any v in [0, v_fb]), so the ego does not depend on the lead. Its
speed stays below the envelope e+(t) that takes, every period, the largest
admissible command (w = max(w_fb, -e): a monotone map, by induction
e(t) <= e+(t)). The gap and l = gap - h*ego are pointwise non-decreasing in the
lead's speed, whose lowest profile is max(L0 + d_min t, 0). So for all t >= 0

    l(t) >= g0 + Phi(t; L0) - int_0^t e+ - h e+(t) =: lb(t),

B(z) = inf_t lb(t) >= 0 means every continuation under the fallback keeps
l >= 0, between samples included. F = {B >= 0} is invariant at period
boundaries: from a successor z', the envelope and the lead bound from z' lie
on the safe side of those from z shifted by T, so B(z') >= B(z).

Numerics.  lb is evaluated exactly at `substeps` points per period; within a
period lb is C^1 with |lb''| <= |d_min| + U + h U / tau (U = max(-u_min, u_max)),
so the minimum over each sub-interval is at least the smaller end value minus
K dt^2 / 8. After the ego is in its v = 0 tail (e <= e_tail, pure exponential
decay) the rest is bounded by g - e tau - h e. m(L0, e0) = B - g0 is tabulated
on a lattice; B is non-decreasing in g0 and L0 and non-increasing in e0, so a
lookup rounds L0 down and e0 up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from offline_reach.certify.flow import (P_CRIT_H, P_DMIN, P_FB_OFFSET, P_LAT_E, P_N_E, P_T, P_TAU, P_UMAX,
                                        P_UMIN, ego_delta, ego_delta_integral)

__all__ = ["FallbackBound", "fallback_bound", "envelope", "point_bound", "curvature"]


@njit(cache=True)
def envelope(e0: float, p: np.ndarray, n_sub: int, e_tail: float, max_periods: int) -> tuple:
    """Ego envelope under the fallback from e0: times, int e+, e+ at every sub-point; tail speed."""
    tau, umin, umax, T = p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_T]
    fb_w = -umin * p[P_LAT_E] + p[P_N_E] - p[P_FB_OFFSET]
    n_max = max_periods * n_sub + 1
    ts = np.empty(n_max)
    ints = np.empty(n_max)
    es = np.empty(n_max)
    ts[0] = 0.0
    ints[0] = 0.0
    es[0] = e0
    k = 0
    e = e0
    base_int = 0.0
    dt = T / n_sub
    idx = 1
    tail = -1.0
    while k < max_periods:
        w = fb_w if fb_w > -e else -e
        if w >= 0.0:
            break          # a fallback that does not brake: no envelope (the caller reports no F)
        if w == -e and e <= e_tail and e < -umin * tau:
            tail = e
            break
        for j in range(1, n_sub + 1):
            s = j * dt
            ts[idx] = k * T + s
            ints[idx] = base_int + e * s + ego_delta_integral(s, w, tau, umin, umax)
            es[idx] = e + ego_delta(s, w, tau, umin, umax)
            idx += 1
        base_int = ints[idx - 1]
        e = es[idx - 1]
        k += 1
    return ts[:idx], ints[:idx], es[:idx], tail


@njit(cache=True, inline="always")
def _lead_gain(L0: float, t: float, d_min: float) -> float:
    """Distance covered by the slowest admissible lead in time t: max(L0 + d_min s, 0) integrated."""
    if L0 <= 0.0:
        return 0.0
    if d_min < 0.0 and t >= L0 / (-d_min):
        return L0 * L0 / (-2.0 * d_min)
    return L0 * t + 0.5 * d_min * t * t


@njit(cache=True)
def _m_from_envelope(L0: float, ts: np.ndarray, ints: np.ndarray, es: np.ndarray, tail: float, tau: float,
                     d_min: float, h: float, corr: float) -> float:
    """m(L0, e0) = B - g0 for a lead speed L0, given the envelope of e0 (module doc: the bound)."""
    t_end = ts[ts.size - 1]
    best = np.inf
    for q in range(ts.size):
        lb = _lead_gain(L0, ts[q], d_min) - ints[q] - h * es[q]
        if lb < best:
            best = lb
    best -= corr
    # tail: lead contribution only grows, the ego covers at most e*tau more
    lt = _lead_gain(L0, t_end, d_min) - ints[ts.size - 1] - tail * tau - h * tail
    if lt < best:
        best = lt
    return best


@njit(cache=True, parallel=True)
def _table(L_vals: np.ndarray, e_vals: np.ndarray, p: np.ndarray, n_sub: int, e_tail: float,
           max_periods: int, d_min: float, h: float, K: float) -> np.ndarray:
    nl, ne = L_vals.size, e_vals.size
    out = np.empty((nl, ne))
    dt = p[P_T] / n_sub
    corr = K * dt * dt / 8.0
    tau = p[P_TAU]
    for j in prange(ne):
        ts, ints, es, tail = envelope(e_vals[j], p, n_sub, e_tail, max_periods)
        if tail < 0.0:
            for i in range(nl):
                out[i, j] = -np.inf
            continue
        for i in range(nl):
            out[i, j] = _m_from_envelope(L_vals[i], ts, ints, es, tail, tau, d_min, h, corr)
    return out


@njit(cache=True)
def curvature(p: np.ndarray) -> float:
    """K: the bound on |lb''| within a period (module doc, numerics)."""
    U = max(-p[P_UMIN], p[P_UMAX])
    return -p[P_DMIN] + U + p[P_CRIT_H] * U / p[P_TAU]


@njit(cache=True)
def point_bound(gap: float, lead: float, ego: float, p: np.ndarray, K: float, n_sub: int = 10,
                e_tail: float = 0.01) -> float:
    """A lower bound of B at one exact state (no lattice rounding): the same bound as the table's,
    evaluated at (lead, ego) itself. Used where the lattice's rounding reads a state of F as outside
    (the rounded lookup is not monotone along a trajectory; B itself is, module doc)."""
    if ego < 0.0 or lead < 0.0:
        return -np.inf
    max_periods = int(math.ceil((ego / 0.5 + 5.0) / p[P_T])) + 200
    ts, ints, es, tail = envelope(ego, p, n_sub, e_tail, max_periods)
    if tail < 0.0:
        return -np.inf
    dt = p[P_T] / n_sub
    return gap + _m_from_envelope(lead, ts, ints, es, tail, p[P_TAU], p[P_DMIN], p[P_CRIT_H], K * dt * dt / 8.0)


@dataclass
class FallbackBound:
    """m(L0, e0) on a lattice: B(g0, L0, e0) >= g0 + m[floor L0, ceil e0]."""

    L0: float
    e0: float
    step: float
    m: np.ndarray          # (nL, ne)

    def lower(self, gap: np.ndarray, lead: np.ndarray, ego: np.ndarray) -> np.ndarray:
        """A lower bound of B at arrays of states (-inf where the lattice does not reach)."""
        return _lookup_many(np.asarray(gap, float), np.asarray(lead, float), np.asarray(ego, float),
                            self.m, self.L0, self.e0, self.step)


@njit(cache=True)
def lookup(gap: float, lead: float, ego: float, m: np.ndarray, L0: float, e0: float, step: float) -> float:
    """Lower bound of B(gap, lead, ego) from the lattice (rounds lead down, ego up)."""
    nl, ne = m.shape
    x = (lead - L0) / step
    if x < 0.0:
        i = 0              # m is constant for lead <= 0 and the lattice starts at 0
        if L0 > 0.0:
            return -np.inf
    else:
        i = int(math.floor(x))
        if i > nl - 1:
            i = nl - 1     # m non-decreasing in lead: the last column is a lower bound
    y = (ego - e0) / step
    j = int(math.ceil(y)) if y > 0.0 else 0
    if j > ne - 1:
        return -np.inf
    return gap + m[i, j]


@njit(cache=True)
def _lookup_many(g: np.ndarray, L: np.ndarray, e: np.ndarray, m: np.ndarray, L0: float, e0: float,
                 step: float) -> np.ndarray:
    out = np.empty(g.size)
    gf, Lf, ef = g.ravel(), L.ravel(), e.ravel()
    for k in range(g.size):
        out[k] = lookup(gf[k], Lf[k], ef[k], m, L0, e0, step)
    return out.reshape(g.shape)


def fallback_bound(p: np.ndarray, lead_max: float, ego_max: float, step: float = 0.125,
                   substeps: int = 10, e_tail: float = 0.01) -> FallbackBound:
    """Tabulate m on lead in [0, lead_max], ego in [0, ego_max] (lattice `step`, exact in binary if 2^-k)."""
    n_l = int(math.ceil(lead_max / step)) + 1
    n_e = int(math.ceil(ego_max / step)) + 1
    L_vals = np.arange(n_l) * step
    e_vals = np.arange(n_e) * step
    dmin, h = p[P_DMIN], p[P_CRIT_H]
    K = curvature(p)
    max_periods = int(math.ceil((ego_max / 0.5 + 5.0) / p[P_T])) + 200
    m = _table(L_vals, e_vals, p, substeps, e_tail, max_periods, dmin, h, K)
    return FallbackBound(0.0, 0.0, step, m)
