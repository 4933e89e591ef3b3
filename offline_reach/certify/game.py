"""The safety game on the grid cells: per-cell transitions, then the greatest fixed point.

A successor box is inside the invariant I = F u (union of W's cells) when its
in-grid part touches W cells only and every part beyond a far edge (gap, rel
above the grid) lies in F, or when the whole box lies in F. Any other exit
(below rel_speed's near edge, above the ego edge) is outside. The in-grid test
is O(1) per cell and action: a 3-D prefix sum (summed-area table) of the cells
not in W, queried at the box's index range.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from offline_reach.certify.fallback import lookup
from offline_reach.certify.flow import ACTION_FB, ACTION_FS, period_box
from offline_reach.law import law_jit

__all__ = ["transitions", "fcells", "prefix_sum", "box_count", "greatest_fixed_point", "index_range"]


@njit(cache=True)
def index_range(axis: np.ndarray, lo: float, hi: float) -> tuple:
    """Cells [i0, i1] (cell i = [axis[i], axis[i+1]], closed) touched by [lo, hi], clipped; and
    whether the interval goes below / above the axis."""
    n_cells = axis.size - 1
    i0 = int(np.searchsorted(axis, lo, side="left")) - 1
    i1 = int(np.searchsorted(axis, hi, side="right")) - 1
    below = lo < axis[0]
    above = hi > axis[axis.size - 1]
    if i0 < 0:
        i0 = 0
    if i1 > n_cells - 1:
        i1 = n_cells - 1
    return i0, i1, below, above


@law_jit(parallel=True)
def transitions(ga: np.ndarray, ra: np.ndarray, ea: np.ndarray, p: np.ndarray,
                m: np.ndarray, m_L0: float, m_e0: float, m_step: float) -> tuple:
    """For every cell and action: criterion bound over the period, touched index range, exit flags.

    Returns lmin (2, nc), rng (2, nc, 6) int32, flags (2, nc) uint8 with
    bit0 = leaves through a near edge / the ego edge, bit1 = a beyond-far-edge part not in F,
    bit2 = the whole box lies in F.
    """
    ng, nr, ne = ga.size - 1, ra.size - 1, ea.size - 1
    nc = ng * nr * ne
    lmin = np.empty((2, nc))
    rng = np.empty((2, nc, 6), dtype=np.int32)
    flags = np.zeros((2, nc), dtype=np.uint8)
    g_max, r_max = ga[ga.size - 1], ra[ra.size - 1]
    for c in prange(nc):
        i = c // (nr * ne)
        j = (c // ne) % nr
        k = c % ne
        out = np.empty(6)
        for a in range(2):
            act = ACTION_FS if a == 0 else ACTION_FB
            lmin[a, c] = period_box(ga[i], ga[i + 1], ra[j], ra[j + 1], ea[k], ea[k + 1], act, p, out)
            gi0, gi1, gb, gab = index_range(ga, out[0], out[1])
            ri0, ri1, rb, rab = index_range(ra, out[2], out[3])
            ei0, ei1, eb, eab = index_range(ea, out[4], out[5])
            rng[a, c, 0], rng[a, c, 1], rng[a, c, 2] = gi0, gi1, ri0
            rng[a, c, 3], rng[a, c, 4], rng[a, c, 5] = ri1, ei0, ei1
            f = 0
            if gb or rb or eab:
                f |= 1
            if gab and lookup(g_max, out[2] + out[4], out[5], m, m_L0, m_e0, m_step) < 0.0:
                f |= 2
            if rab and lookup(out[0], r_max + out[4], out[5], m, m_L0, m_e0, m_step) < 0.0:
                f |= 2
            if lookup(out[0], out[2] + out[4], out[5], m, m_L0, m_e0, m_step) >= 0.0:
                f |= 4
            flags[a, c] = f
    return lmin, rng, flags


@njit(cache=True, parallel=True)
def fcells(ga: np.ndarray, ra: np.ndarray, ea: np.ndarray, m: np.ndarray, m_L0: float, m_e0: float,
           m_step: float, n_sub: int) -> np.ndarray:
    """Cells lying wholly in F: B's bound at the cell's worst corner, the ego range split in n_sub
    pieces (lead = rel + ego is then bounded per piece, which keeps the rel/ego correlation)."""
    ng, nr, ne = ga.size - 1, ra.size - 1, ea.size - 1
    out = np.zeros(ng * nr * ne, dtype=np.uint8)
    for c in prange(ng * nr * ne):
        i = c // (nr * ne)
        j = (c // ne) % nr
        k = c % ne
        ok = True
        de = (ea[k + 1] - ea[k]) / n_sub
        for q in range(n_sub):
            e_a = ea[k] + q * de
            e_b = ea[k + 1] if q == n_sub - 1 else ea[k] + (q + 1) * de
            if lookup(ga[i], ra[j] + e_a, e_b, m, m_L0, m_e0, m_step) < 0.0:
                ok = False
                break
        out[c] = 1 if ok else 0
    return out


@njit(cache=True)
def prefix_sum(bad: np.ndarray) -> np.ndarray:
    """S[i, j, k] = number of bad cells in [0, i) x [0, j) x [0, k)."""
    ng, nr, ne = bad.shape
    S = np.zeros((ng + 1, nr + 1, ne + 1), dtype=np.int32)
    for i in range(ng):
        for j in range(nr):
            run = 0
            for k in range(ne):
                run += bad[i, j, k]
                S[i + 1, j + 1, k + 1] = S[i + 1, j, k + 1] + run
        for j in range(nr + 1):
            for k in range(ne + 1):
                S[i + 1, j, k] += S[i, j, k]
    return S


@njit(cache=True)
def box_count(S: np.ndarray, i0: int, i1: int, j0: int, j1: int, k0: int, k1: int) -> int:
    """Bad cells in [i0, i1] x [j0, j1] x [k0, k1] (inclusive) in O(1); 0 for an empty range."""
    if i1 < i0 or j1 < j0 or k1 < k0:
        return 0
    a, b = i0, i1 + 1
    c, d = j0, j1 + 1
    e, f = k0, k1 + 1
    return (S[b, d, f] - S[a, d, f] - S[b, c, f] - S[b, d, e]
            + S[a, c, f] + S[a, d, e] + S[b, c, e] - S[a, c, e])


@njit(cache=True, parallel=True)
def _sweep(W: np.ndarray, S: np.ndarray, fcell: np.ndarray, lmin: np.ndarray, rng: np.ndarray,
           flags: np.ndarray, newW: np.ndarray, ok: np.ndarray) -> int:
    nc = W.size
    removed = 0
    for c in prange(nc):
        good_any = False
        for a in range(2):
            g = False
            if lmin[a, c] >= 0.0:
                f = flags[a, c]
                if f & 4:
                    g = True
                elif (f & 3) == 0:
                    r = rng[a, c]
                    g = box_count(S, r[0], r[1], r[2], r[3], r[4], r[5]) == 0
            ok[a, c] = 1 if g else 0
            good_any = good_any or g
        keep = W[c] == 1 and (fcell[c] == 1 or good_any)
        newW[c] = 1 if keep else 0
        if W[c] == 1 and not keep:
            removed += 1
    return removed


def greatest_fixed_point(shape: tuple, fcell: np.ndarray, lmin: np.ndarray, rng: np.ndarray,
                         flags: np.ndarray, max_iter: int = 100000) -> tuple:
    """W = F-cells u {c: some action's tube keeps l >= 0 and its box stays in F u W}; iterate from the
    cells where some action keeps l >= 0 down to the fixed point. Returns (W, ok (2, nc), iterations)."""
    nc = fcell.size
    W = ((fcell == 1) | (lmin[0] >= 0.0) | (lmin[1] >= 0.0)).astype(np.uint8)
    newW = np.empty_like(W)
    ok = np.zeros((2, nc), dtype=np.uint8)
    it = 0
    while it < max_iter:
        it += 1
        S = prefix_sum((1 - W).reshape(shape))
        removed = _sweep(W, S, fcell, lmin, rng, flags, newW, ok)
        W, newW = newW, W
        if removed == 0:
            break
    # ok[] from the last sweep is relative to the final W (that sweep removed nothing)
    return W, ok, it
