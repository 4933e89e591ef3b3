"""Compiled (numba) kernels: one fused pass per Runge-Kutta stage.

The numpy reference (derivatives.py + hamiltonian.py + time_integration.py)
allocates a dozen grid-sized temporaries per stage. Here one pass per stage
reads the padded values, forms the WENO5 (or first-order) one-sided
derivatives on every axis (three, or four with the actuator's ego_accel: one
kernel, compiled once per number of axes), the Lax-Friedrichs Hamiltonian, the
postprocessor min(cap, .) (cap = 0: the tube) and the stage combination

    out = c0 * v0 + c1 * (v + dt * min(cap, H_LF(v)))

in parallel over the rows of the grid (all axes but the last), with no branch in the inner loop so LLVM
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

__all__ = ["pad_extrapolate_nb", "stage_weno5_nb", "stage_upwind1_nb", "padded_empty", "padded_strides"]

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
def _core_rate(pg, pr, pe, lg, lr, le, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi,
               ag, ar, ae, local):
    """H_LF's car-following part (gap, rel, ego axes) at one point from right (p*) and left (l*) derivatives.

    local is 0 or 1 (the local alphas, or the global ag, ar, ae), blended without a branch.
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
    return h


@njit(cache=True, fastmath=True, inline="always")
def _extra_rate(p, lft, rate_lo, rate_hi, alpha, local):
    """H_LF's term of an axis past the third: its adversarial rate in [rate_lo, rate_hi], and its dissipation."""
    m = _HALF * (p + lft)
    a = local * max(abs(rate_lo), abs(rate_hi)) + (_ONE - local) * alpha
    return min(m * rate_lo, m * rate_hi) + _HALF * a * (p - lft)


@njit(cache=True, inline="always")
def _u(i):
    """A flat index as unsigned: numba then skips the negative-index wrap-around test, which would stop LLVM
    from proving the row's loads contiguous (the loop then does not vectorise: 3.6x slower)."""
    return np.uint64(i)


@njit(cache=True, fastmath=True, inline="always")
def _weno5_axis(vp, c, p, s, inv):
    """(left, right) WENO5 derivatives at flat padded index p along the axis of flat stride s (c = vp[p])."""
    m3, m2, m1 = vp[_u(p - 3 * s)], vp[_u(p - 2 * s)], vp[_u(p - s)]
    p1, p2, p3 = vp[_u(p + s)], vp[_u(p + 2 * s)], vp[_u(p + 3 * s)]
    return _weno_pair((m2 - m3) * inv, (m1 - m2) * inv, (c - m1) * inv,
                      (p1 - c) * inv, (p2 - p1) * inv, (p3 - p2) * inv)


@njit(cache=True, fastmath=True, inline="always")
def _upwind1_axis(vp, c, p, s, inv):
    """(left, right) first-order one-sided differences, as _weno5_axis."""
    return (c - vp[_u(p - s)]) * inv, (vp[_u(p + s)] - c) * inv


@njit(cache=True, inline="always")
def _row_start(row, shape, pstride):
    """Flat padded index of the first interior point of interior row `row` (all axes but the last)."""
    nd = len(shape)
    rem = row + 0   # a copy: the caller's row is a parallel loop index
    base = 3 * pstride[nd - 1]
    for d in range(nd - 2, -1, -1):
        n = shape[d]
        base += (rem % n + 3) * pstride[d]
        rem //= n
    return base


@njit(parallel=True, cache=True, fastmath=True)
def _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, extra_lo, extra_hi,
              alpha, inv_dx, local, cap, shape, pstride, weno5):
    """out = c0 * v0 + c1 * (v + dt * min(cap, H_LF(v))), v = interior of vp; any number of axes >= 3.

    Arrays are flat (C order): vp the padded values (strides `pstride`, GHOST layers per face),
    v0/out/ego_lo/ego_hi/extra_* over the interior `shape`, gap_rate/lead_* over shape[1:]
    (everything but the gap), gap_scale over the gap axis. `shape` and `pstride` are tuples, so
    numba compiles one machine code per number of axes, with the loop over the axes past the
    third unrolled (none for 3-D). The inner loop runs along the last axis, contiguous in
    every array, which LLVM vectorises.

    `weno5` (bool) picks the derivatives. It is compiled as a literal: numba builds one machine
    code per value and prunes the other branch, so each scheme's loop is the branch-free code a
    hand-specialised kernel would be (a runtime branch here cost 22 % and changed the rounding).
    All arrays and scalars float32 (see module docstring); gap_scale divides the gap rate on a
    graded gap axis (ones when uniform).
    """
    literally(weno5)
    nd = len(shape)
    n_last = shape[nd - 1]
    n_gap = shape[0]
    size = out.size
    n_rows = size // n_last
    rows_per_gap = n_rows // n_gap
    lateral = size // n_gap
    s0, s1, s2 = pstride[0], pstride[1], pstride[2]
    ig, ir, ie = inv_dx[0], inv_dx[1], inv_dx[2]
    ag, ar, ae = alpha[0], alpha[1], alpha[2]
    for row in prange(n_rows):
        base = _row_start(row, shape, pstride)
        i = row // rows_per_gap
        gs = gap_scale[i]
        q0 = row * n_last
        l0 = q0 - i * lateral
        for k in range(n_last):
            p = base + k
            q = _u(q0 + k)
            lk = _u(l0 + k)
            c = vp[_u(p)]
            if weno5:
                lg, pg = _weno5_axis(vp, c, p, s0, ig)
                lr, pr = _weno5_axis(vp, c, p, s1, ir)
                le, pe = _weno5_axis(vp, c, p, s2, ie)
            else:
                lg, pg = _upwind1_axis(vp, c, p, s0, ig)
                lr, pr = _upwind1_axis(vp, c, p, s1, ir)
                le, pe = _upwind1_axis(vp, c, p, s2, ie)
            h = _core_rate(pg, pr, pe, lg, lr, le, gap_rate[lk] * gs, lead_lo[lk], lead_hi[lk],
                           ego_lo[q], ego_hi[q], ag, ar, ae, local)
            for d in range(3, nd):
                if weno5:
                    lx, px = _weno5_axis(vp, c, p, pstride[d], inv_dx[_u(d)])
                else:
                    lx, px = _upwind1_axis(vp, c, p, pstride[d], inv_dx[_u(d)])
                eq = _u((d - 3) * size) + q
                h += _extra_rate(px, lx, extra_lo[eq], extra_hi[eq], alpha[_u(d)], local)
            out[q] = c0 * v0[q] + c1 * (c + dt * min(h, cap))


# The two schemes' kernels: compiled callers that pass the literal (a Python-level call with a
# plain bool would make numba retry the dispatch for the literal on every call: ~170 ms).
@njit(cache=True)
def stage_weno5_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, extra_lo,
                   extra_hi, alpha, inv_dx, local, cap, shape, pstride):
    """One RK stage (as _stage_nb) with WENO5 derivatives."""
    _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, extra_lo, extra_hi,
              alpha, inv_dx, local, cap, shape, pstride, True)


@njit(cache=True)
def stage_upwind1_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, extra_lo,
                     extra_hi, alpha, inv_dx, local, cap, shape, pstride):
    """One RK stage (as _stage_nb) with first-order one-sided differences."""
    _stage_nb(vp, v0, out, c0, c1, dt, gap_rate, lead_lo, lead_hi, ego_lo, ego_hi, gap_scale, extra_lo, extra_hi,
              alpha, inv_dx, local, cap, shape, pstride, False)


@njit(parallel=True, cache=True)
def pad_extrapolate_nb(v, vp, w_lo, w_hi, shape, pstride):
    """Interior copy plus face ghost layers by linear extrapolation (grid.pad_extrapolate's faces).

    Flat arrays: v over the interior `shape`, vp padded (strides `pstride`). Only face ghosts
    are filled: the one-sided derivatives read along lines through interior points, never edge
    or corner ghosts. w_lo / w_hi (ndim, 3): each axis's ghost weights (Grid.ghost_weights;
    1, 2, 3 except on a graded gap axis). Work goes by rows (all axes but the last): a row is
    copied and gets its last-axis ghosts in one parallel pass; the rows at index 0 of another
    axis carry that axis's ghosts for a whole row of lines at once, contiguous along the last
    axis. One parallel region per call: on a loaded machine each region waits for its threads.
    """
    nd = len(shape)
    g = 3
    last_axis = nd - 1
    n_last = shape[last_axis]
    n_rows = v.size // n_last
    for row in prange(n_rows):
        base = _row_start(row, shape, pstride)
        q0 = row * n_last
        for k in range(n_last):
            vp[_u(base + k)] = v[_u(q0 + k)]
        first, last = v[_u(q0)], v[_u(q0 + n_last - 1)]
        s_lo = v[_u(q0 + 1)] - first
        s_hi = last - v[_u(q0 + n_last - 2)]
        for m in range(1, g + 1):
            vp[_u(base - m)] = first - w_lo[last_axis, m - 1] * s_lo
            vp[_u(base + n_last - 1 + m)] = last + w_hi[last_axis, m - 1] * s_hi
    for d in range(last_axis):
        n = shape[d]
        s = pstride[d]
        inner = 1   # rows per step of axis d, in row numbers
        for e in range(d + 1, last_axis):
            inner *= shape[e]
        vs = inner * n_last   # interior stride of axis d
        # serial: 1/n of the grid, less work than waking the threads for another parallel region
        for line_row in range(n_rows // n):
            row = (line_row // inner) * inner * n + line_row % inner   # the row at index 0 of axis d
            base = _row_start(row, shape, pstride)
            q0 = row * n_last
            for k in range(n_last):
                q = q0 + k
                first, second = v[_u(q)], v[_u(q + vs)]
                last, before = v[_u(q + (n - 1) * vs)], v[_u(q + (n - 2) * vs)]
                s_lo = second - first
                s_hi = last - before
                for m in range(1, g + 1):
                    vp[_u(base + k - m * s)] = first - w_lo[d, m - 1] * s_lo
                    vp[_u(base + k + (n - 1 + m) * s)] = last + w_hi[d, m - 1] * s_hi


def padded_strides(shape: tuple[int, ...]) -> tuple[int, ...]:
    """C-order flat strides (in elements) of the padded array over an interior `shape`."""
    strides, acc = [], 1
    for n in reversed(shape):
        strides.append(acc)
        acc *= n + 2 * GHOST
    return tuple(reversed(strides))


def padded_empty(shape: tuple[int, ...], dtype: type = np.float32) -> np.ndarray:
    """A padded buffer (zeros, so the never-read edge/corner ghosts stay finite)."""
    return np.zeros(tuple(s + 2 * GHOST for s in shape), dtype=dtype)
