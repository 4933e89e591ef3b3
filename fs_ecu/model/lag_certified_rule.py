"""The certified decision behind the actuator, in O(1): one definition for the ECU and offline_reach.

The invariant is I = the states the fallback reaches from F (:mod:`fs_ecu.model.lag_fallback_bound`):
forward invariant under the fallback by construction, and l >= 0 on it. A command decided now reaches
the actuator a dead time later, so the decision is about the state at that instant: the measurement
moved forwards by its age plus the dead time's bound (:func:`lag_candidate`), with the actual
acceleration moved by any request over the same time. Then

* FS       one period of the FollowerStopper's command (any request its velocity law makes from it, on
           any speed the car may read then; the limiter only lowers it) from that box ends in F, with
           l >= 0 throughout (the box after the period, at its worst corner, has B >= 0, and B <= l);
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
from fs_ecu.model.lag_fallback_bound import LagLattice, accel_upper, lag_lookup

__all__ = ["LagDecisionData", "lag_candidate", "lag_decide", "lookahead_box", "fs_request_bound"]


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
    tau: float        # the velocity law's lag (s): the request is clip((v - e)/tau, u_min, u_max)
    f: LagLattice


def lag_candidate(mg: float, mr: float, me: float, a_meas_hi: float, d: LagDecisionData) -> tuple:
    """(g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi): the true state when a command decided now reaches the
    actuator. `a_meas_hi`: an upper bound of the actual acceleration at the speed's measurement
    (u_max or above: none known)."""
    th = d.theta
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = motion_box(mg, mr, me, d.u_min, d.u_max, d.d_min, d.d_max, d.lat_r + th,
                                                    d.lat_e + th, d.n_g, d.n_r, d.n_e)
    a0 = a_meas_hi if a_meas_hi < d.u_max else d.u_max     # NaN fails the test: u_max, nothing known
    return g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, accel_upper(a0, d.u_max, d.lat_e + th, d.tau_lo, d.tau_hi)


def fs_request_bound(v_fs: float, me: float, d: LagDecisionData) -> float:
    """Largest request the car's velocity law makes from the command `v_fs` over one period: it reads the
    speed at most the ego age plus a period after the measurement `me` (a >= u_min), noise off.
    A command not known (NaN, inf: a maneuver's, say) may request anything: u_max."""
    if not (-1e12 < v_fs < 1e12):
        return d.u_max
    e_seen = me - d.n_e + d.u_min * (d.lat_e + d.T)
    if e_seen < 0.0:
        e_seen = 0.0
    q = (v_fs - e_seen) / d.tau
    return d.u_min if q < d.u_min else (d.u_max if q > d.u_max else q)


def lookahead_box(g_lo: float, L_lo: float, e_hi: float, a_hi: float, q_hi: float, d: LagDecisionData) -> tuple:
    """(gap, lead, ego, accel) worst corner over one period of requests <= q_hi from the box's worst
    corner: every state of the period is no worse (gap above, lead above, ego and accel below)."""
    T = d.T
    a0 = a_hi if a_hi > 0.0 else 0.0          # a stop and pull-away restarts a from 0
    q = q_hi if q_hi > 0.0 else 0.0
    a_T = accel_upper(a0, q, T, d.tau_lo, d.tau_hi)
    a_top = a0 if a0 > a_T else a_T           # accel_upper is monotone in time: its largest at an end
    e_top = e_hi + T * a_top                  # the acceleration stays below a_top all period
    L_T = L_lo + d.d_min * T
    return g_lo - T * e_top, (L_T if L_T > 0.0 else 0.0), e_top, a_top


def lag_decide(mg: float, mr: float, me: float, a_meas_hi: float, v_fs: float, known: bool,
               d: LagDecisionData) -> int:
    """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one measurement (the module doc's rule); `v_fs`: the
    command FS would send now (the limiter only lowers it; NaN or inf: not known, any request)."""
    if not (-1e12 < mg < 1e12 and -1e12 < mr < 1e12 and -1e12 < me < 1e12):
        return DECIDE_OUTSIDE
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi = lag_candidate(mg, mr, me, a_meas_hi, d)
    L_lo = r_lo + e_lo
    if L_lo < 0.0:
        L_lo = 0.0
    g1, L1, e1, a1 = lookahead_box(g_lo, L_lo, e_hi, a_hi, fs_request_bound(v_fs, me, d), d)
    if lag_lookup(g1, L1, e1, a1, d.f, False) >= 0.0:
        return DECIDE_FS
    if lag_lookup(g_lo, L_lo, e_hi, a_hi, d.f, False) >= 0.0:
        return DECIDE_FB
    if known and lag_lookup(g_hi, r_hi + e_hi, e_lo, d.u_min, d.f, True) >= 0.0:
        return DECIDE_FB
    return DECIDE_OUTSIDE
