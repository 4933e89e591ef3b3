"""Compiled (numba) kernels: one fused pass per Runge-Kutta stage.

The numpy reference (derivatives.py + hamiltonian.py + time_integration.py)
allocates a dozen grid-sized temporaries per stage. Here one pass per stage
reads the padded values, forms the WENO5 (or first-order) one-sided
derivatives on all three axes, the Lax-Friedrichs Hamiltonian, the
postprocessor min(cap, .) (cap = 0: the tube) and the stage combination

    out = c0 * v0 + c1 * (v + dt * min(cap, H_LF(v)))

in parallel over the gap axis, with no branch in the inner loop so LLVM
vectorises it (AVX2: 4 points per instruction). The WENO5 weights are
formed with a single division (the three nonlinear weights share the
denominator: alpha_k ~ c_k * prod_{m != k} (s_m + eps)^2), which is the same
number up to rounding; tests/test_reach_solver_numerics.py checks this path
against the numpy reference.

The compiled path computes in float32 (like hj_reachability under JAX's
default): twice the SIMD width of float64. V is at most a few hundred metres,
so float32 resolves it to ~1e-5 m and a whole solve accumulates ~1e-4 m of
rounding, far below the scheme's own error (~0.03 m at 61^3, see
docs/offline_reach_solver.md); results are returned as float64.

Threading: numba's OpenMP layer spin-waits at every parallel-region barrier,
which on an oversubscribed machine (our shared 2-core box) tripled the wall
time; unless NUMBA_THREADING_LAYER is set, this module selects numba's
'workqueue' layer, which sleeps instead.

numba is a dependency for this module only (see pyproject.toml). cache=True
stores the machine code next to this file; a fresh install compiles once
(about 10-20 s on a 2-core machine) and later imports load it in ~0.5 s.
"""

from __future__ import annotations

import os

import numba
import numpy as np
from numba import literally, njit, prange

from offline_reach.solver.derivatives import WENO_EPS
from offline_reach.solver.grid import GHOST

__all__ = ["pad_extrapolate_nb", "stage_weno5_nb", "stage_upwind1_nb", "padded_empty"]

_EPS = WENO_EPS

if "NUMBA_THREADING_LAYER" not in os.environ:
    try:
        numba.config.THREADING_LAYER = "workqueue"
    except Exception:  # a layer is already running in this process: keep it
        pass


F = np.float32
_C1_3, _C7_6, _C11_6, _C1_6, _C5_6 = F(1.0 / 3.0), F(7.0 / 6.0), F(11.0 / 6.0), F(1.0 / 6.0), F(5.0 / 6.0)
_C13_12, _Q, _HALF, _ONE, _TWO, _THREE, _FOUR = F(13.0 / 12.0), F(0.25), F(0.5), F(1.0), F(2.0), F(3.0), F(4.0)
_W1, _W2, _W3, _EPS32 = F(0.1), F(0.6), F(0.3), F(_EPS)


@njit(cache=True, fastmath=True, inline="always")
def _weno_pair(d0, d1, d2, d3, d4, d5):
    """Left and right WENO5 derivatives at a point from its six neighbouring differences.

    Same formulas as derivatives.weno5_side (left: v = d0..d4, right: v = d5..d1),
    sharing what the two sides have in common: two of the three candidate
    stencils (phi) and two second differences; weights use one division.
    """
    # candidate derivatives: left (pl1, m1, m2), right (pr1, m2, m1)
    pl1 = d0 * _C1_3 - d1 * _C7_6 + d2 * _C11_6
    m1 = d2 * _C5_6 - d1 * _C1_6 + d3 * _C1_3
    m2 = d2 * _C1_3 + d3 * _C5_6 - d4 * _C1_6
    pr1 = d5 * _C1_3 - d4 * _C7_6 + d3 * _C11_6
    e0 = d0 - _TWO * d1 + d2
    e1 = d1 - _TWO * d2 + d3
    e2 = d2 - _TWO * d3 + d4
    e3 = d3 - _TWO * d4 + d5
    e0 = _C13_12 * e0 * e0
    e1 = _C13_12 * e1 * e1
    e2 = _C13_12 * e2 * e2
    e3 = _C13_12 * e3 * e3
    t = d0 - _FOUR * d1 + _THREE * d2
    sl1 = e0 + _Q * t * t + _EPS32
    t = d1 - d3
    sl2 = e1 + _Q * t * t + _EPS32
    t = _THREE * d2 - _FOUR * d3 + d4
    sl3 = e2 + _Q * t * t + _EPS32
    t = d5 - _FOUR * d4 + _THREE * d3
    sr1 = e3 + _Q * t * t + _EPS32
    t = d4 - d2
    sr2 = e2 + _Q * t * t + _EPS32
    t = _THREE * d3 - _FOUR * d2 + d1
    sr3 = e1 + _Q * t * t + _EPS32
    b1, b2, b3 = sl1 * sl1, sl2 * sl2, sl3 * sl3
    a1, a2, a3 = _W1 * b2 * b3, _W2 * b1 * b3, _W3 * b1 * b2
    left = (a1 * pl1 + a2 * m1 + a3 * m2) / (a1 + a2 + a3)
    b1, b2, b3 = sr1 * sr1, sr2 * sr2, sr3 * sr3
    a1, a2, a3 = _W1 * b2 * b3, _W2 * b1 * b3, _W3 * b1 * b2
    right = (a1 * pr1 + a2 * m2 + a3 * m1) / (a1 + a2 + a3)
    return left, right


@njit(cache=True, fastmath=True, inline="always")
def _tube_rate(pg, pr, pe, lg, lr, le, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi,
               ag, ar, ae, local, cap):
    """min(cap, H_LF) at one point from right (p*) and left (l*) derivatives; local is 0 or 1.

    cap is the postprocessor (hamiltonian.Postprocess): 0 for the tube, float32 max for none.
    """
    mg = _HALF * (pg + lg)
    mr = _HALF * (pr + lr)
    me = _HALF * (pe + le)
    q = me - mr
    h = mg * gap_rate + min(mr * lead_lo, mr * lead_hi) + max(q * ego_lo, q * ego_hi)
    # local alphas (max over u, d of |f_i| here); blended without a branch
    la0 = abs(gap_rate)
    la1 = max(abs(lead_hi - ego_lo), abs(lead_lo - ego_hi))
    la2 = max(abs(ego_lo), abs(ego_hi))
    a0 = local * la0 + (_ONE - local) * ag
    a1 = local * la1 + (_ONE - local) * ar
    a2 = local * la2 + (_ONE - local) * ae
    h += _HALF * (a0 * (pg - lg) + a1 * (pr - lr) + a2 * (pe - le))
    return min(h, cap)


@njit(cache=True, fastmath=True, inline="always")
def _weno5_derivs(vp, ii, jj, kk, ig, ir, ie):
    """(left, right) WENO5 derivatives on the gap, rel and ego axes at padded index (ii, jj, kk)."""
    c = vp[ii, jj, kk]
    lg, pg = _weno_pair((vp[ii - 2, jj, kk] - vp[ii - 3, jj, kk]) * ig,
                        (vp[ii - 1, jj, kk] - vp[ii - 2, jj, kk]) * ig,
                        (c - vp[ii - 1, jj, kk]) * ig,
                        (vp[ii + 1, jj, kk] - c) * ig,
                        (vp[ii + 2, jj, kk] - vp[ii + 1, jj, kk]) * ig,
                        (vp[ii + 3, jj, kk] - vp[ii + 2, jj, kk]) * ig)
    lr, pr = _weno_pair((vp[ii, jj - 2, kk] - vp[ii, jj - 3, kk]) * ir,
                        (vp[ii, jj - 1, kk] - vp[ii, jj - 2, kk]) * ir,
                        (c - vp[ii, jj - 1, kk]) * ir,
                        (vp[ii, jj + 1, kk] - c) * ir,
                        (vp[ii, jj + 2, kk] - vp[ii, jj + 1, kk]) * ir,
                        (vp[ii, jj + 3, kk] - vp[ii, jj + 2, kk]) * ir)
    le, pe = _weno_pair((vp[ii, jj, kk - 2] - vp[ii, jj, kk - 3]) * ie,
                        (vp[ii, jj, kk - 1] - vp[ii, jj, kk - 2]) * ie,
                        (c - vp[ii, jj, kk - 1]) * ie,
                        (vp[ii, jj, kk + 1] - c) * ie,
                        (vp[ii, jj, kk + 2] - vp[ii, jj, kk + 1]) * ie,
                        (vp[ii, jj, kk + 3] - vp[ii, jj, kk + 2]) * ie)
    return lg, pg, lr, pr, le, pe


@njit(cache=True, fastmath=True, inline="always")
def _upwind1_derivs(vp, ii, jj, kk, ig, ir, ie):
    """(left, right) first-order one-sided differences, as _weno5_derivs."""
    c = vp[ii, jj, kk]
    return ((c - vp[ii - 1, jj, kk]) * ig, (vp[ii + 1, jj, kk] - c) * ig,
            (c - vp[ii, jj - 1, kk]) * ir, (vp[ii, jj + 1, kk] - c) * ir,
            (c - vp[ii, jj, kk - 1]) * ie, (vp[ii, jj, kk + 1] - c) * ie)


@njit(parallel=True, cache=True, fastmath=True)
def _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale,
              alpha, inv_dx, local, cap, weno5):
    """out = c0 * v0 + c1 * (v + dt * min(cap, H_LF(v))), v = interior of vp.

    `weno5` (bool) picks the derivatives. It is compiled as a literal: numba builds one machine
    code per value and prunes the other branch, so each scheme's loop is the branch-free code a
    hand-specialised kernel would be (a runtime branch here cost 22 % and changed the rounding).
    All arrays and scalars float32 (see module docstring); gap_scale (n_gap,) divides the gap rate
    on a graded gap axis (ones when uniform).
    """
    literally(weno5)
    n0, n1, n2 = out.shape
    g = 3
    ig, ir, ie = inv_dx[0], inv_dx[1], inv_dx[2]
    ag, ar, ae = alpha[0], alpha[1], alpha[2]
    for i in prange(n0):
        ii = i + g
        gs = gap_scale[i]
        for j in range(n1):
            jj = j + g
            for k in range(n2):
                kk = k + g
                if weno5:
                    lg, pg, lr, pr, le, pe = _weno5_derivs(vp, ii, jj, kk, ig, ir, ie)
                else:
                    lg, pg, lr, pr, le, pe = _upwind1_derivs(vp, ii, jj, kk, ig, ir, ie)
                r = _tube_rate(pg, pr, pe, lg, lr, le, gap_rate[j, k] * gs, lead_lo[j, k], lead_hi[j, k],
                               ego_lo[i, j, k], ego_hi[i, j, k], ag, ar, ae, local, cap)
                out[i, j, k] = c0 * v0[i, j, k] + c1 * (vp[ii, jj, kk] + dt * r)


# The two schemes' kernels: compiled callers that pass the literal (a Python-level call with a
# plain bool would make numba retry the dispatch for the literal on every call: ~170 ms).
@njit(cache=True)
def stage_weno5_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale,
                   alpha, inv_dx, local, cap):
    """One RK stage (as _stage_nb) with WENO5 derivatives."""
    _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, alpha, inv_dx,
              local, cap, True)


@njit(cache=True)
def stage_upwind1_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale,
                     alpha, inv_dx, local, cap):
    """One RK stage (as _stage_nb) with first-order one-sided differences."""
    _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, alpha, inv_dx,
              local, cap, False)


@njit(parallel=True, cache=True)
def pad_extrapolate_nb(v, vp, w_lo, w_hi):
    """Interior copy plus face ghost layers by linear extrapolation (grid.pad_extrapolate's faces).

    Only face ghosts are filled: the one-sided derivatives read along lines through
    interior points, never edge or corner ghosts. w_lo / w_hi: the gap axis's ghost
    weights (Grid.gap_ghost_weights; 1, 2, 3 when uniform).
    """
    n0, n1, n2 = v.shape
    g = 3
    for i in prange(n0):
        for j in range(n1):
            for k in range(n2):
                vp[i + g, j + g, k + g] = v[i, j, k]
            s_lo = v[i, j, 1] - v[i, j, 0]
            s_hi = v[i, j, n2 - 1] - v[i, j, n2 - 2]
            for m in range(1, g + 1):
                vp[i + g, j + g, g - m] = v[i, j, 0] - m * s_lo
                vp[i + g, j + g, g + n2 - 1 + m] = v[i, j, n2 - 1] + m * s_hi
        for k in range(n2):
            s_lo = v[i, 1, k] - v[i, 0, k]
            s_hi = v[i, n1 - 1, k] - v[i, n1 - 2, k]
            for m in range(1, g + 1):
                vp[i + g, g - m, k + g] = v[i, 0, k] - m * s_lo
                vp[i + g, g + n1 - 1 + m, k + g] = v[i, n1 - 1, k] + m * s_hi
    for j in prange(n1):
        for k in range(n2):
            s_lo = v[1, j, k] - v[0, j, k]
            s_hi = v[n0 - 1, j, k] - v[n0 - 2, j, k]
            for m in range(1, g + 1):
                vp[g - m, j + g, k + g] = v[0, j, k] - w_lo[m - 1] * s_lo
                vp[g + n0 - 1 + m, j + g, k + g] = v[n0 - 1, j, k] + w_hi[m - 1] * s_hi


def padded_empty(shape: tuple[int, int, int], dtype: type = np.float32) -> np.ndarray:
    """A padded buffer (zeros, so the never-read edge/corner ghosts stay finite)."""
    return np.zeros(tuple(s + 2 * GHOST for s in shape), dtype=dtype)
