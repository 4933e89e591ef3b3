"""The certified decision from one measurement, in O(1): one definition for the ECU and offline_reach.

The ECU calls :func:`decide` as plain Python on lists; offline_reach compiles this very function with
numba (``offline_reach.certify.shared``) for its closed-loop checks, on arrays. The data both pass is
a :class:`DecisionData` built once per certificate (:func:`decision_data`): the axes, two prefix sums
(cells not allowing the FollowerStopper, cells not in W), the input bounds and F's lattice.

The true state lies in the measurement moved forwards by every motion possible in the input age and
widened by the noise (:func:`candidate_box`). The guard decides on the invariant I = W u F, as the
proof does (docs/certify.md, "The guard's rule"):

* FS       every candidate cell allows the FollowerStopper; or any command for one period keeps the
           whole box in F (the box moved by the ego's fastest acceleration and the lead's hardest
           braking has B >= 0: F is reached whatever is commanded; l >= 0 over the period follows
           from B <= l). The second holds far beyond the grid's far edges, where a lead 160 m ahead
           is followed, not braked for;
* FB       otherwise, when every candidate cell is in W, or the whole box lies in F (B's lower bound
           at its worst corner; grid-free, so also beyond the near rel edge the grid ends at), or
           the state is known to be in I (it was at the previous, engaged cycle) and the box can hold
           a state of I (it touches a W cell, or B's estimate from above at its best corner is >= 0);
* OUTSIDE  not known to be in I: the certificate says nothing (the supervisor's HJ rule decides,
           flagged OUTSIDE_CERTIFIED). A "known" box that can hold no state of I contradicts the
           motion bounds (a cut-in, a new target): the knowledge is dropped.

FB keeps I from every state of I (W's fixed point; F's invariance), and FS from each case above, so
I holds at every command instant and l >= 0 at every time, by induction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from fs_ecu.model.fallback_bound import Lattice, lookup


# the ECU passes lists (plain-float indexing is fastest per cycle), numba arrays
Floats = Sequence[float] | np.ndarray
Ints = Sequence[int] | np.ndarray

__all__ = ["DecisionData", "decision_data", "candidate_box", "motion_box", "decide", "box_count", "cell_range",
           "DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE", "BIT_FS", "BIT_W", "BIT_F"]

DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE = 0, 1, 2
BIT_FS, BIT_W, BIT_F = 1, 2, 4


class DecisionData(NamedTuple):
    """One certificate, ready for :func:`decide` (lists for the ECU, arrays for numba)."""

    u_min: float
    u_max: float
    d_min: float
    d_max: float
    lat_r: float      # largest radar age (s)
    lat_e: float      # largest ego-speed age (s)
    n_g: float        # error bounds: gap (m), rel (m/s), ego (m/s)
    n_r: float
    n_e: float
    T: float          # command period (s)
    ga: Floats
    ra: Floats
    ea: Floats
    g_inv: float      # cells per unit on each axis (the index guess; exact for any axis by correction)
    r_inv: float
    e_inv: float
    s_fs: Ints   # prefix sums (n_g+1, n_r+1, n_e+1) flattened: cells not allowing FS
    s_w: Ints    # ... cells not in W
    s0: int               # strides of the flattened prefix sums
    s1: int
    f: Lattice


def _prefix(bad: np.ndarray) -> np.ndarray:
    """S[i, j, k] = bad cells in [0, i) x [0, j) x [0, k), flattened (int64)."""
    s = np.zeros(tuple(n + 1 for n in bad.shape), dtype=np.int64)
    s[1:, 1:, 1:] = bad.astype(np.int64).cumsum(0).cumsum(1).cumsum(2)
    return s.ravel()


def decision_data(axes: tuple, mask: np.ndarray, u_min: float, u_max: float, d_min: float, d_max: float,
                  params: Any, lattice: Lattice, seq: Callable[[np.ndarray], Any] = np.ascontiguousarray
                  ) -> DecisionData:
    """The per-certificate precomputation. `params`: the certificate's assumptions (a mapping with
    T, latency_radar_s, latency_ego_s, e_gap, e_rel, e_ego); `seq` turns arrays into the sequence
    type of the caller (np.ndarray.tolist for plain Python: scalar reads from lists are faster)."""
    ga, ra, ea = (np.asarray(a, dtype=np.float64) for a in axes)
    shape = (ga.size - 1, ra.size - 1, ea.size - 1)
    mask = np.asarray(mask)
    if tuple(mask.shape) != shape:
        raise ValueError(f"mask shape {mask.shape} does not match the axes' cells {shape}")
    s_fs, s_w = _prefix((mask & BIT_FS) == 0), _prefix((mask & BIT_W) == 0)
    s1 = shape[2] + 1
    lat = Lattice(seq(np.asarray(lattice.m, dtype=np.float64).ravel()), int(lattice.n_lead), int(lattice.n_ego),
                  float(lattice.L0), float(lattice.e0), float(lattice.step))
    return DecisionData(float(u_min), float(u_max), float(d_min), float(d_max),
                        float(params["latency_radar_s"]), float(params["latency_ego_s"]),
                        float(params["e_gap"]), float(params["e_rel"]), float(params["e_ego"]), float(params["T"]),
                        seq(ga), seq(ra), seq(ea),
                        float(shape[0] / (ga[-1] - ga[0])), float(shape[1] / (ra[-1] - ra[0])),
                        float(shape[2] / (ea[-1] - ea[0])),
                        seq(s_fs), seq(s_w), (shape[1] + 1) * s1, s1, lat)


def candidate_box(mg: float, mr: float, me: float, d: DecisionData) -> tuple:
    """Box of true states (g_lo, g_hi, r_lo, r_hi, e_lo, e_hi) consistent with a measurement."""
    umin, umax, dmin, dmax, ar, ae, ng, nr, ne, _, _, _, _, _, _, _, _, _, _, _, _ = d   # one unpack: cheapest read
    return motion_box(mg, mr, me, umin, umax, dmin, dmax, ar, ae, ng, nr, ne)


def motion_box(mg: float, mr: float, me: float, umin: float, umax: float, dmin: float, dmax: float, ar: float,
               ae: float, ng: float, nr: float, ne: float) -> tuple:
    """The measurement moved forwards by every motion possible in the radar's age `ar` and the ego
    speed's age `ae` (accelerations in [umin, umax] and [dmin, dmax]), widened by the noise."""
    fall = umax - dmin
    e_lo = me - ne + umin * ae
    if e_lo < 0.0:
        e_lo = 0.0
    e_hi = me + ne + umax * ae
    rp_lo, rp_hi = mr - nr, mr + nr            # rel at the radar frame's time
    # gap since the radar frame: g' = max(r, -e) >= max(rp_lo - fall s, -e_big), <= max(rp_hi + rise s, 0)
    top = rp_hi + (dmax - umin) * ar
    f1 = rp_lo * ar - 0.5 * fall * ar * ar
    if f1 > 0.0:
        f1 = 0.0
    f2 = -(e_hi - umin * ar) * ar
    g_lo = mg - ng + (f1 if f1 > f2 else f2)
    g_hi = mg + ng + ar * (top if top > 0.0 else 0.0)
    return g_lo, g_hi, rp_lo - fall * ar, top, e_lo, e_hi


def cell_range(a: Floats, lo: float, hi: float, inv: float) -> tuple:
    """Cells [i0, i1] (cell i = [a[i], a[i+1]], closed) touched by [lo, hi], clipped to the axis:
    i0 the largest i with a[i] < lo, i1 the largest with a[i] <= hi. Each from a guess by the axis'
    mean spacing, then exact steps: O(1) on a uniform axis, exact on any increasing one."""
    n = len(a)
    x0 = a[0]
    q = (lo - x0) * inv
    i = -1 if q < 0.0 else (n - 1 if q > n - 1 else int(q))
    while i >= 0 and a[i] >= lo:
        i -= 1
    while i + 1 < n and a[i + 1] < lo:
        i += 1
    q = (hi - x0) * inv
    k = -1 if q < 0.0 else (n - 1 if q > n - 1 else int(q))
    while k >= 0 and a[k] > hi:
        k -= 1
    while k + 1 < n and a[k + 1] <= hi:
        k += 1
    return (i if i > 0 else 0), (k if k < n - 2 else n - 2)


def box_count(s: Ints, s0: int, s1: int, i0: int, i1: int, j0: int, j1: int, k0: int, k1: int) -> int:
    """Bad cells in [i0, i1] x [j0, j1] x [k0, k1] (inclusive) in O(1); 0 for an empty range."""
    if i1 < i0 or j1 < j0 or k1 < k0:
        return 0
    a, b, c, e, f, g = i0 * s0, (i1 + 1) * s0, j0 * s1, (j1 + 1) * s1, k0, k1 + 1
    return (s[b + e + g] - s[a + e + g] - s[b + c + g] - s[b + e + f]
            + s[a + c + g] + s[a + e + f] + s[b + c + f] - s[a + c + f])


def decide(mg: float, mr: float, me: float, known: bool, d: DecisionData) -> int:
    """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one measurement (the module doc's rule)."""
    if not (-1e12 < mg < 1e12 and -1e12 < mr < 1e12 and -1e12 < me < 1e12):   # NaN, inf, absurd: no state
        return DECIDE_OUTSIDE
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = candidate_box(mg, mr, me, d)
    _, umax, dmin, _, _, _, _, _, _, T, ga, ra, ea, g_inv, r_inv, e_inv, s_fs, s_w, s0, s1, f = d
    g_top, r_top, e_top = ga[len(ga) - 1], ra[len(ra) - 1], ea[len(ea) - 1]
    inside = g_lo >= ga[0] and g_hi <= g_top and r_lo >= ra[0] and r_hi <= r_top and e_lo >= ea[0] and e_hi <= e_top
    i0, i1 = cell_range(ga, g_lo, g_hi, g_inv)
    j0, j1 = cell_range(ra, r_lo, r_hi, r_inv)
    k0, k1 = cell_range(ea, e_lo, e_hi, e_inv)
    if inside and box_count(s_fs, s0, s1, i0, i1, j0, j1, k0, k1) == 0:
        return DECIDE_FS
    L_lo = r_lo + e_lo
    # one period of any command: ego up by <= u_max T, gap down by <= the ego's way, lead down by d_min T
    L_next = L_lo + dmin * T
    if lookup(g_lo - (e_hi + 0.5 * umax * T) * T, L_next if L_next > 0.0 else 0.0, e_hi + umax * T, f, False) >= 0.0:
        return DECIDE_FS
    # a box beyond an edge of the grid has an empty range on that axis (cell_range: i1 = i0 - 1): no cell, none bad
    n_cells = (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1)
    not_w = box_count(s_w, s0, s1, i0, i1, j0, j1, k0, k1)
    if inside and not_w == 0:
        return DECIDE_FB
    if lookup(g_lo, L_lo, e_hi, f, False) >= 0.0:
        return DECIDE_FB
    if known and (not_w < n_cells or lookup(g_hi, r_hi + e_hi, e_lo, f, True) >= 0.0):
        return DECIDE_FB
    return DECIDE_OUTSIDE
