"""F: the states from which the fallback, applied from now on, keeps l >= 0 for ever (offline side).

Why it exists: a one-period cell abstraction cannot see the fallback make
progress. In 50 ms the fallback raises rel_speed by at most ~0.27 m/s, less than a
0.5 m/s cell, so the successor box always overlaps its own cell and, with
r < 0, the next lower gap cell: the abstract gap can fall a cell per period for
ever, and the greatest fixed point loses every closing state (measured:
docs/certify.md). F is the fallback's own infinite-horizon invariant, bounded in
closed form, and serves the game as its terminal set.

The bound itself (envelope, m, point bound, lattice lookup) is defined once, in
:mod:`fs_ecu.model.fallback_bound` (its doc has the argument), and compiled here
(:mod:`offline_reach.certify.shared`); this module packs the certificate's
parameter vector into it and tabulates the lattice in parallel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from offline_reach.certify.flow import P_CRIT_H, P_DMIN, P_FB_OFFSET, P_LAT_E, P_N_E, P_T, P_TAU, P_UMAX, P_UMIN
from offline_reach.certify.shared import FallbackModel, Lattice, fallback_model, m_from_envelope, max_periods_for
from offline_reach.certify.shared import envelope as _envelope
from offline_reach.certify.shared import lookup as _lookup
from offline_reach.certify.shared import point_bound as _point_bound

__all__ = ["FallbackBound", "fallback_bound", "envelope", "point_bound", "curvature", "lookup", "model_of",
           "lattice_of"]


@njit(cache=True)
def model_of(p: np.ndarray, n_sub: int = 10, e_tail: float = 0.01) -> FallbackModel:
    """The shared bound's parameters from the packed certificate vector (certify_flow.P)."""
    return fallback_model(p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_T], p[P_LAT_E], p[P_N_E],
                          p[P_FB_OFFSET], p[P_CRIT_H], n_sub, e_tail)


@njit(cache=True)
def envelope(e0: float, p: np.ndarray, n_sub: int, e_tail: float, max_periods: int) -> tuple:
    """Ego envelope under the fallback from e0 (fs_ecu.model.fallback_bound.envelope)."""
    return _envelope(e0, model_of(p, n_sub, e_tail), max_periods)


@njit(cache=True, parallel=True)
def _table(L_vals: np.ndarray, e_vals: np.ndarray, fm: FallbackModel, max_periods: int) -> np.ndarray:
    nl, ne = L_vals.size, e_vals.size
    out = np.empty((nl, ne))
    for j in prange(ne):
        ts, ints, es, tail = _envelope(e_vals[j], fm, max_periods)
        if tail < 0.0:
            for i in range(nl):
                out[i, j] = -np.inf
            continue
        for i in range(nl):
            out[i, j] = m_from_envelope(L_vals[i], ts, ints, es, tail, fm)
    return out


@njit(cache=True)
def curvature(p: np.ndarray) -> float:
    """K: the bound on |lb''| within a period (fs_ecu.model.fallback_bound)."""
    return model_of(p).K


@njit(cache=True)
def point_bound(gap: float, lead: float, ego: float, p: np.ndarray, K: float, n_sub: int = 10,
                e_tail: float = 0.01) -> float:
    """A lower bound of B at one exact state (no lattice rounding): the same bound as the table's,
    evaluated at (lead, ego) itself. Used where the lattice's rounding reads a state of F as outside
    (the rounded lookup is not monotone along a trajectory; B itself is). K is model_of(p)'s."""
    return _point_bound(gap, lead, ego, model_of(p, n_sub, e_tail))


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

    def lattice(self) -> Lattice:
        """The shared lattice (fs_ecu.model.fallback_bound.Lattice) over this m."""
        m = np.ascontiguousarray(self.m, dtype=np.float64)
        return Lattice(m.reshape(m.size), int(m.shape[0]), int(m.shape[1]), float(self.L0), float(self.e0),
                       float(self.step))


@njit(cache=True)
def lattice_of(m: np.ndarray, L0: float, e0: float, step: float) -> Lattice:
    """The shared lattice view of a tabulated m (no copy)."""
    return Lattice(m.reshape(m.size), m.shape[0], m.shape[1], L0, e0, step)


@njit(cache=True)
def lookup(gap: float, lead: float, ego: float, m: np.ndarray, L0: float, e0: float, step: float) -> float:
    """Lower bound of B(gap, lead, ego) from the lattice (rounds lead down, ego up)."""
    return _lookup(gap, lead, ego, lattice_of(m, L0, e0, step), False)


@njit(cache=True)
def _lookup_many(g: np.ndarray, L: np.ndarray, e: np.ndarray, m: np.ndarray, L0: float, e0: float,
                 step: float) -> np.ndarray:
    out = np.empty(g.size)
    gf, Lf, ef = g.ravel(), L.ravel(), e.ravel()
    lat = lattice_of(m, L0, e0, step)
    for k in range(g.size):
        out[k] = _lookup(gf[k], Lf[k], ef[k], lat, False)
    return out.reshape(g.shape)


def fallback_bound(p: np.ndarray, lead_max: float, ego_max: float, step: float = 0.125,
                   substeps: int = 10, e_tail: float = 0.01) -> FallbackBound:
    """Tabulate m on lead in [0, lead_max], ego in [0, ego_max] (lattice `step`, exact in binary if 2^-k)."""
    n_l = int(math.ceil(lead_max / step)) + 1
    n_e = int(math.ceil(ego_max / step)) + 1
    L_vals = np.arange(n_l) * step
    e_vals = np.arange(n_e) * step
    m = _table(L_vals, e_vals, model_of(p, substeps, e_tail), max_periods_for(ego_max, p[P_T]))
    return FallbackBound(0.0, 0.0, step, m)
