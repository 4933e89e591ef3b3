"""The certified decision behind the actuator, in O(1): one definition for the ECU and offline_reach.

The invariant is I = the states the fallback reaches from F (:mod:`fs_ecu.model.lag_fallback_bound`):
forward invariant under the fallback by construction, and l >= 0 on it. A command decided now reaches
the actuator a dead time later, so the decision is about the state at that instant: the measurement
moved forwards by its age plus the dead time's bound (:func:`lag_candidate`), with the actual
acceleration moved by any request over the same time. Then

* FS       one period of *any* request from that box ends in F, with l >= 0 throughout (the box
           after the period, at its worst corner, has B >= 0, and B <= l);
* FB       otherwise, when the box lies in F (B's lower bound at its worst corner >= 0), or the state
           is known to be in I (the previous decision was certified: the fallback from a state of F,
           or an FS period that ended in F) and B's estimate from above at the box's best corner is
           >= 0 (a box that can hold no state of F contradicts the motion bounds: a cut-in);
* OUTSIDE  not known: the certificate says nothing.

FB from I stays in I (the fallback continues from a state of F), FS ends in F, so I holds at every
instant a decision reaches the actuator and l >= 0 at every time, by induction. The measured
acceleration enters as an upper bound only (B is non-increasing in it): without one, u_max.
"""

from __future__ import annotations

from typing import NamedTuple

from fs_ecu.model.certified_rule import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, motion_box
from fs_ecu.model.lag_fallback_bound import LagLattice, accel_upper, lag_lookup, speed_upper

__all__ = ["LagDecisionData", "lag_candidate", "lag_decide", "lookahead_box"]


class LagDecisionData(NamedTuple):
    """One certificate behind the actuator, ready for :func:`lag_decide`."""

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
    tau_lo: float     # the actuator's lag interval (s)
    tau_hi: float
    theta: float      # dead time's bound (s)
    f: LagLattice


def lag_candidate(mg: float, mr: float, me: float, a_meas_hi: float, d: LagDecisionData) -> tuple:
    """(g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi): the true state when a command decided now reaches the
    actuator. `a_meas_hi`: an upper bound of the actual acceleration at the speed's measurement
    (u_max or above: none known)."""
    th = d.theta
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = motion_box(mg, mr, me, d.u_min, d.u_max, d.d_min, d.d_max, d.lat_r + th,
                                                    d.lat_e + th, d.n_g, d.n_r, d.n_e)
    a0 = a_meas_hi if a_meas_hi < d.u_max else d.u_max
    if not (a0 == a0):
        a0 = d.u_max
    return g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, accel_upper(a0, d.u_max, d.lat_e + th, d.tau_lo, d.tau_hi)


def lookahead_box(g_lo: float, L_lo: float, e_hi: float, a_hi: float, d: LagDecisionData) -> tuple:
    """(gap, lead, ego, accel) worst corner over one period of any request from the box's worst corner:
    every state of the period is no worse (gap above, lead above, ego and accel below)."""
    T, umax = d.T, d.u_max
    a0 = a_hi if a_hi > 0.0 else 0.0          # a stop and pull-away restarts a from 0
    a_T = accel_upper(a0, umax, T, d.tau_lo, d.tau_hi)
    e_T = speed_upper(e_hi, a0, umax, T, d.tau_lo, d.tau_hi)
    e_top = e_hi if e_hi > e_T else e_T       # accel_upper rises toward u_max: the speed bound is convex
    if e_top < umax * T:
        e_top = umax * T
    L_T = L_lo + d.d_min * T
    return g_lo - T * e_top, (L_T if L_T > 0.0 else 0.0), e_top, a_T


def lag_decide(mg: float, mr: float, me: float, a_meas_hi: float, known: bool, d: LagDecisionData) -> int:
    """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one measurement (the module doc's rule)."""
    if not (-1e12 < mg < 1e12 and -1e12 < mr < 1e12 and -1e12 < me < 1e12):
        return DECIDE_OUTSIDE
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi = lag_candidate(mg, mr, me, a_meas_hi, d)
    L_lo = r_lo + e_lo
    if L_lo < 0.0:
        L_lo = 0.0
    g1, L1, e1, a1 = lookahead_box(g_lo, L_lo, e_hi, a_hi, d)
    if lag_lookup(g1, L1, e1, a1, d.f, False) >= 0.0:
        return DECIDE_FS
    if lag_lookup(g_lo, L_lo, e_hi, a_hi, d.f, False) >= 0.0:
        return DECIDE_FB
    if known and lag_lookup(g_hi, r_hi + e_hi, e_lo, d.u_min, d.f, True) >= 0.0:
        return DECIDE_FB
    return DECIDE_OUTSIDE
