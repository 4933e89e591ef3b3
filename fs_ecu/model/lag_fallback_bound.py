"""F behind the actuator: the states from which the fallback keeps l >= 0 for ever on a lagged car.

One definition for both sides, as :mod:`fs_ecu.model.fallback_bound` is for the car without an
actuator: the ECU calls these functions as plain Python, offline_reach compiles the very same ones
with numba (``offline_reach.certify.shared``). Scalar arithmetic and indexing only, no numba import.

The model (:mod:`fs_ecu.model.actuator`): the ego's actual acceleration a follows the request
q(t) = clip((v - e)/tau, u_min, u_max), computed on the speed a dead time theta earlier, through
a' = (q(t - theta) - a)/tau_a with tau_a anywhere in [tau_lo, tau_hi]; a stays in [u_min, u_max]; a
stopped car is held. Time 0 is the instant the fallback's first request reaches the actuator (the
decision's dead time is an extra command age, :func:`lag_candidate`). The argument (docs/certify.md,
"The certificate behind the actuator"):

1. The fallback's request.  v = max(e_meas - offset, 0) with e_meas at most ``latency_ego_s`` old and
   ``e_ego`` off, held for T; the speed the car's law reads is at most T later, and a >= u_min, so
   v - e_seen <= -u_min (T + latency_ego_s) + e_ego - offset. Hence q <= q_fb := max(u_min, that / tau)
   while v > 0, and q = max(u_min, -e_seen/tau) when v = 0: in both cases q <= -min(e_seen, s0)/tau
   with s0 = -q_fb tau. A fallback that does not provably brake (q_fb >= 0) has no F.
2. Braking (phase A).  While the speed read is >= s0, q <= q_fb, so a <= A(t) = q_fb + (a0 - q_fb)
   e^(-t/tau*), tau* = tau_hi above q_fb (the slowest approach), tau_lo below (the fastest rise), for
   any switching of tau_a; the speed is below E = e0 + int A and the way covered below X = int E.
3. The final stop (from the first t1 at which the speed read is below s0).  Then q <= 0, so a > 0
   decays at least at 1/tau_hi: e <= S = e(t1) + a(t1)+ tau_hi. Integrating tau_a a' <= -min(e(t -
   theta), s0)/tau - a over [t1, stop], with tau_a constant over this last stop (the one assumption
   beyond the interval), bounds the way: D <= kappa tau (e(t1) + tau_hi (a(t1) - u_min)) + theta S',
   kappa = max(1, S'/s0), S' the speed's bound since t1 - theta.

So l(t) >= g0 + Phi(t; L0) - X(t) - h E(t) up to t1, and >= g0 + Phi(t1) - X(t1) - D - h S after,
t1 unknown: B = g0 + m(L0, e0, a0) is the smaller over both and over every t1 (evaluated on steps
dt, each step's ends taken at their worse side: no curvature term). B is non-decreasing in g0 and
L0 and non-increasing in e0 and a0, so a lower-bound lookup rounds L0 down and e0, a0 up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from fs_ecu.model.fallback_bound import lead_gain

__all__ = ["LagFallbackModel", "LagLattice", "lag_fallback_model", "lag_terms", "m_from_terms", "lag_point_bound",
           "lag_lookup", "accel_upper", "speed_upper", "travel_upper", "max_steps_for", "NO_LAG_F"]


class LagFallbackModel(NamedTuple):
    """What F's bound behind the actuator depends on."""

    tau: float        # velocity law's lag (s): q = clip((v - e)/tau, u_min, u_max)
    u_min: float      # request and acceleration bounds (m/s^2)
    u_max: float
    d_min: float      # the lead's largest deceleration (m/s^2, < 0)
    h: float          # the criterion's headway: l = gap - h*ego
    tau_lo: float     # the actuator's lag interval (s)
    tau_hi: float
    theta: float      # the dead time's bound (s)
    q_fb: float       # the fallback request's bound while the speed read is >= s0 (< 0, else no F)
    s0: float         # -q_fb * tau
    dt: float         # evaluation step of the bound (s)


class LagLattice(NamedTuple):
    """m(L0, e0, a0) = B - g0 on a lattice, flattened row-major (lead, ego, accel)."""

    m: Sequence[float] | np.ndarray
    n_lead: int
    n_ego: int
    n_acc: int
    L0: float
    e0: float
    a0: float
    step: float       # lead and ego step (m/s)
    a_step: float     # accel step (m/s^2)


def lag_fallback_model(tau: float, u_min: float, u_max: float, d_min: float, T: float, latency_ego_s: float,
                       e_ego: float, fb_offset: float, h: float, tau_lo: float, tau_hi: float, theta: float,
                       dt: float = 0.01) -> LagFallbackModel:
    """The bound's parameters from the loop and the certificate's assumptions (item 1 of the module doc)."""
    q = (-u_min * (T + latency_ego_s) + e_ego - fb_offset) / tau
    q_fb = u_min if q < u_min else q
    return LagFallbackModel(float(tau), float(u_min), float(u_max), float(d_min), float(h), float(tau_lo),
                            float(tau_hi), float(theta), float(q_fb), float(-q_fb * tau), float(dt))


def accel_upper(a0: float, target: float, t: float, tau_lo: float, tau_hi: float) -> float:
    """Largest actual acceleration after t from a <= a0 with every request <= target: the slowest decay
    (tau_hi) from above the target, the fastest rise (tau_lo) from below."""
    tau = tau_hi if a0 >= target else tau_lo
    return target + (a0 - target) * math.exp(-t / tau)


def speed_upper(e0: float, a0: float, target: float, t: float, tau_lo: float, tau_hi: float) -> float:
    """e0 + the integral of accel_upper over [0, t]."""
    tau = tau_hi if a0 >= target else tau_lo
    return e0 + target * t + (a0 - target) * tau * (-math.expm1(-t / tau))


def travel_upper(e0: float, a0: float, target: float, t: float, tau_lo: float, tau_hi: float) -> float:
    """The integral of speed_upper over [0, t] (the way covered, before the clamp at 0)."""
    tau = tau_hi if a0 >= target else tau_lo
    return e0 * t + 0.5 * target * t * t + (a0 - target) * tau * (t + tau * math.expm1(-t / tau))


def max_steps_for(ego: float, a0: float, fm: LagFallbackModel) -> int:
    """Steps the braking phase may last from (ego, a0): until E(t - theta) < s0, with room to spare."""
    q = fm.q_fb
    if q >= 0.0:
        return 1
    t_brake = (ego + max(a0, 0.0) * fm.tau_hi + fm.u_max * fm.theta) / (-q) + fm.theta + 2.0 * fm.tau_hi + 1.0
    return int(math.ceil(t_brake / fm.dt)) + 10


def lag_terms(e0: float, a0: float, fm: LagFallbackModel, n_max: int) -> tuple:
    """(ts, cs, n): B - g0 = min over i < n of Phi(L0, ts[i]) - cs[i] (module doc); n = 0: no F.

    Step i covers [t_i, t_i + dt]: cs[i] is the larger of the braking term X(t_i + dt) + h Emax_i and
    the final-stop term X(t_i + dt) + D_i + h S_i for t1 in that step.
    """
    ts = np.empty(n_max)
    cs = np.empty(n_max)
    u_min, u_max, q, s0, dt = fm.u_min, fm.u_max, fm.q_fb, fm.s0, fm.dt
    tlo, thi, theta, h, tau = fm.tau_lo, fm.tau_hi, fm.theta, fm.h, fm.tau
    if q >= 0.0 or not (e0 >= 0.0) or not (a0 == a0):
        return ts, cs, 0
    if a0 > u_max:
        a0 = u_max
    if a0 < u_min:
        a0 = u_min
    x = 0.0                      # X(t_i)
    a_i = a0
    e_i = e0
    n = 0
    for i in range(n_max):
        t0 = i * dt
        t1 = t0 + dt
        a_n = accel_upper(a0, q, t1, tlo, thi)
        e_n = speed_upper(e0, a0, q, t1, tlo, thi)
        a_top = a_i if a_i > a_n else a_n
        e_max = e_i + dt * (a_top if a_top > 0.0 else 0.0)
        if e_max < 0.0:
            e_max = 0.0
        x += dt * e_max
        # the final stop entered at some t1 in [t0, t0 + dt]
        if t0 < theta:
            a_win = u_max            # the window [t1 - theta, t1] reaches before time 0: any acceleration
        else:
            a_back = accel_upper(a0, q, t0 - theta, tlo, thi)
            a_win = a_back if a_back > a_top else a_top
        s_hat = s0 + theta * (a_win if a_win > 0.0 else 0.0)    # the speed's bound on [t1 - theta, t1]
        e1 = e_max if e_max < s_hat else s_hat
        S = e1 + thi * (a_top if a_top > 0.0 else 0.0)
        Sp = S if S > s_hat else s_hat
        kappa = Sp / s0 if Sp > s0 else 1.0
        D = kappa * tau * (e1 + thi * (a_top - u_min)) + theta * Sp
        c1 = x + h * e_max
        c2 = x + D + h * S
        ts[i] = t0
        cs[i] = c1 if c1 > c2 else c2
        n = i + 1
        # the braking phase has surely ended once the speed read, E(t - theta), is below s0
        if t1 >= theta and speed_upper(e0, a0, q, t1 - theta, tlo, thi) < s0:
            return ts, cs, n
        a_i, e_i = a_n, e_n
    return ts, cs, -n            # the phase did not end within n_max steps: no proof (caller: no F)


def m_from_terms(L0: float, ts: np.ndarray, cs: np.ndarray, n: int, d_min: float) -> float:
    """m = B - g0 for a lead speed L0 from lag_terms' arrays (-inf when n <= 0: no proof)."""
    if n <= 0:
        return -math.inf
    best = math.inf
    for i in range(n):
        v = lead_gain(L0, ts[i], d_min) - cs[i]
        if v < best:
            best = v
    return best


def lag_point_bound(gap: float, lead: float, ego: float, a0: float, fm: LagFallbackModel) -> float:
    """A lower bound of B at one exact state (no lattice rounding); offline checks, not the ECU's cycle."""
    if ego < 0.0 or lead < 0.0:
        return -math.inf
    ts, cs, n = lag_terms(ego, a0, fm, max_steps_for(ego, a0, fm))
    return gap + m_from_terms(lead, ts, cs, n, fm.d_min)


def lag_lookup(gap: float, lead: float, ego: float, acc: float, lat: LagLattice, upper: bool) -> float:
    """B(gap, lead, ego, acc) read from the lattice in O(1).

    upper False: a lower bound (lead rounded down, ego and acc up; -inf where the lattice does not
    reach): B >= 0 proves the state in F. upper True: the other rounding (+inf where the lattice
    gives no estimate), an estimate from above for "could this box hold a state of F", never a proof.
    """
    x = (lead - lat.L0) / lat.step
    y = (ego - lat.e0) / lat.step
    z = (acc - lat.a0) / lat.a_step
    nl, ne, na = lat.n_lead, lat.n_ego, lat.n_acc
    if not (x == x and y == y and z == z and gap == gap and lat.step < math.inf):
        return -math.inf
    if upper:
        if x > nl - 1:
            return math.inf
        i = int(math.ceil(x)) if x > 0.0 else 0
        j = ne - 1 if y > ne - 1 else (int(math.floor(y)) if y > 0.0 else 0)
        k = na - 1 if z > na - 1 else (int(math.floor(z)) if z > 0.0 else 0)
        v = lat.m[(i * ne + j) * na + k]
        return math.inf if v == -math.inf else gap + v
    if x < 0.0:
        if lat.L0 > 0.0:
            return -math.inf
        i = 0
    else:
        i = nl - 1 if x > nl - 1 else int(math.floor(x))
    if y > ne - 1 or z > na - 1:
        return -math.inf
    j = int(math.ceil(y)) if y > 0.0 else 0
    k = int(math.ceil(z)) if z > 0.0 else 0
    return gap + lat.m[(i * ne + j) * na + k]


#: A lattice that proves nothing: every lookup is -inf.
NO_LAG_F = LagLattice([-math.inf], 1, 1, 1, 0.0, 0.0, 0.0, math.inf, math.inf)
