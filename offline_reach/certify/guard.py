"""The certified decision from a measurement: which cells may hold the true state, what they allow.

The ECU sees z(t - a) + noise, not z(t). The true state lies in the measured
state moved forwards by every motion possible in the input age (radar up to
LAT_R, ego up to LAT_E) and widened by the noise: :func:`candidate_box`. The
decision is certified only over all cells that box touches:

* FS      every candidate cell allows the FollowerStopper (mask bit0);
* FB      otherwise, while the state is known to be in the invariant I (it was at
          the previous period, or every candidate cell is in W): the fallback keeps
          I from every state of I (docs/certify.md);
* OUTSIDE not known to be in I: the certificate says nothing (the supervisor's
          own rule applies; the integration flags OUTSIDE_CERTIFIED).

Each test is O(1): prefix sums of "not FS" and "not W" over the cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from offline_reach.certify.fallback import lookup
from offline_reach.certify.flow import P_DMAX, P_DMIN, P_LAT_E, P_LAT_R, P_N_E, P_N_G, P_N_R, P_UMAX, P_UMIN
from offline_reach.certify.game import box_count, index_range

__all__ = ["candidate_box", "decide", "DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE"]

DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE = 0, 1, 2


@njit(cache=True)
def candidate_box(mg: float, mr: float, me: float, p: np.ndarray) -> tuple:
    """Box of true states (g_lo, g_hi, r_lo, r_hi, e_lo, e_hi) consistent with a measurement."""
    umin, umax, dmin, dmax = p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX]
    ar, ae = p[P_LAT_R], p[P_LAT_E]
    ng, nr, ne = p[P_N_G], p[P_N_R], p[P_N_E]
    rise = dmax - umin
    fall = umax - dmin
    e_lo = me - ne + umin * ae
    if e_lo < 0.0:
        e_lo = 0.0
    e_hi = me + ne + umax * ae
    rp_lo, rp_hi = mr - nr, mr + nr            # rel at the radar frame's time
    r_lo = rp_lo - fall * ar
    r_hi = rp_hi + rise * ar
    # gap since the radar frame: g' = max(r, -e) >= max(rp_lo - fall s, -e_big), <= max(rp_hi + rise s, 0)
    e_big = e_hi - umin * ar
    f1 = rp_lo * ar - 0.5 * fall * ar * ar
    if f1 > 0.0:
        f1 = 0.0
    f2 = -e_big * ar
    g_lo = mg - ng + (f1 if f1 > f2 else f2)
    top = rp_hi + rise * ar
    g_hi = mg + ng + ar * (top if top > 0.0 else 0.0)
    return g_lo, g_hi, r_lo, r_hi, e_lo, e_hi


@njit(cache=True)
def _part_in_f(b0: float, b1: float, b2: float, b3: float, b4: float, b5: float, ga: np.ndarray,
               ra: np.ndarray, m: np.ndarray, mL0: float, me0: float, mstep: float) -> bool:
    """Whether the parts of a box beyond the far gap / rel edges lie in F."""
    if b1 > ga[ga.size - 1] and lookup(ga[ga.size - 1], b2 + b4, b5, m, mL0, me0, mstep) < 0.0:
        return False
    if b3 > ra[ra.size - 1] and lookup(b0, ra[ra.size - 1] + b4, b5, m, mL0, me0, mstep) < 0.0:
        return False
    return True


@njit(cache=True)
def decide(mg: float, mr: float, me: float, known_in_I: bool, ga: np.ndarray, ra: np.ndarray,
           ea: np.ndarray, S_not_fs: np.ndarray, S_not_w: np.ndarray, p: np.ndarray, m: np.ndarray,
           mL0: float, me0: float, mstep: float) -> int:
    """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one measurement (see the module doc)."""
    b = candidate_box(mg, mr, me, p)
    gi0, gi1, gb, gab = index_range(ga, b[0], b[1])
    ri0, ri1, rb, rab = index_range(ra, b[2], b[3])
    ei0, ei1, eb, eab = index_range(ea, b[4], b[5])
    inside = not (gb or gab or rb or rab or eb or eab)
    if inside and box_count(S_not_fs, gi0, gi1, ri0, ri1, ei0, ei1) == 0:
        return DECIDE_FS
    if known_in_I:
        return DECIDE_FB
    if gb or rb or eab:
        return DECIDE_OUTSIDE
    if (gab or rab) and not _part_in_f(b[0], b[1], b[2], b[3], b[4], b[5], ga, ra, m, mL0, me0, mstep):
        return DECIDE_OUTSIDE
    if box_count(S_not_w, gi0, gi1, ri0, ri1, ei0, ei1) == 0:
        return DECIDE_FB
    return DECIDE_OUTSIDE
