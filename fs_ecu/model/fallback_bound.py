"""F's closed-form bound: the states from which the fallback, applied from now on, keeps l >= 0 for ever.

One definition for both sides: the ECU calls these functions as plain Python (the certified decision
reads F from a per-table lattice, :func:`lookup`), and offline_reach compiles the very same functions
with numba (``offline_reach.certify.shared`` registers them), so the certificate's F and the running
guard's F are one bound. Everything here is scalar arithmetic and indexing that numba compiles
unchanged; no numba import (the lean ECU install has none).

The bound (docs/certify.md, "F").  The fallback reads the ego speed only (the limiter may lower its
command: any v in [0, v_fb]), so the ego does not depend on the lead. Its speed stays below the
envelope e+ that takes, every period, the largest admissible command (w = max(w_fb, -e), a monotone
map, so e <= e+ by induction). The gap and l = gap - h*ego are pointwise non-decreasing in the lead's
speed, whose lowest profile is max(L0 + d_min t, 0). So for all t >= 0

    l(t) >= g0 + Phi(t; L0) - int_0^t e+ - h e+(t) =: lb(t),   B(z) = inf_t lb(t),

and B >= 0 proves the fallback safe for ever, between samples included. F = {B >= 0} is invariant at
period boundaries. lb is evaluated exactly at `n_sub` points per period; within a period it is C^1
with |lb''| <= K = |d_min| + U + h U / tau, so each sub-interval's minimum is at least the smaller end
value minus K dt^2 / 8. Once the ego is in its v = 0 tail (e <= e_tail, pure exponential decay) the
rest is bounded by g - e tau - h e. m(L0, e0) = B - g0 is tabulated on a lattice; B is non-decreasing
in g0 and L0 and non-increasing in e0, so a lower-bound lookup rounds L0 down and e0 up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["FallbackModel", "Lattice", "fallback_model", "ego_delta", "ego_delta_integral", "lead_gain",
           "envelope", "m_from_envelope", "point_bound", "lookup", "max_periods_for", "NO_F"]


class FallbackModel(NamedTuple):
    """What F's bound depends on: the velocity loop, the lead's bound, the fallback's largest command."""

    tau: float        # velocity-loop lag (s)
    u_min: float      # ego acceleration bounds (m/s^2)
    u_max: float
    d_min: float      # the lead's largest deceleration (m/s^2, < 0)
    T: float          # command period (s)
    fb_w: float       # largest fallback command minus the true speed: -u_min*age_e + e_ego - offset
    h: float          # the criterion's headway: l = gap - h*ego
    K: float          # |lb''| bound within a period (module doc)
    n_sub: int        # evaluation points per period
    e_tail: float     # speed below which the v = 0 tail is bounded in closed form


class Lattice(NamedTuple):
    """m(L0, e0) = B - g0 on a lattice, flattened row-major (lead, ego): a per-table precomputation."""

    m: Sequence[float] | np.ndarray
    n_lead: int
    n_ego: int
    L0: float
    e0: float
    step: float


def fallback_model(tau: float, u_min: float, u_max: float, d_min: float, T: float, latency_ego_s: float,
                   e_ego: float, fb_offset: float, h: float, n_sub: int = 10, e_tail: float = 0.01) -> FallbackModel:
    """The bound's parameters from the certificate's assumptions (ego age and error, fallback offset)."""
    U = max(-u_min, u_max)
    K = -d_min + U + h * U / tau
    return FallbackModel(float(tau), float(u_min), float(u_max), float(d_min), float(T),
                         -u_min * latency_ego_s + e_ego - fb_offset, float(h), float(K), int(n_sub), float(e_tail))


def ego_delta(s: float, w0: float, tau: float, umin: float, umax: float) -> float:
    """G(s; w0): ego speed change after s under a held command with v - e0 = w0 (closed form)."""
    if w0 > umax * tau:
        s1 = (w0 - umax * tau) / umax
        if s <= s1:
            return umax * s
        return w0 - umax * tau * math.exp(-(s - s1) / tau)
    if w0 < umin * tau:
        s1 = (umin * tau - w0) / (-umin)
        if s <= s1:
            return umin * s
        return w0 - umin * tau * math.exp(-(s - s1) / tau)
    return w0 * (1.0 - math.exp(-s / tau))


def ego_delta_integral(s: float, w0: float, tau: float, umin: float, umax: float) -> float:
    """Integral of G(.; w0) over [0, s] (closed form): the ego's extra distance."""
    if w0 > umax * tau or w0 < umin * tau:
        u = umax if w0 > 0.0 else umin
        s1 = (w0 - u * tau) / u
        if s <= s1:
            return 0.5 * u * s * s
        q = s - s1
        return 0.5 * u * s1 * s1 + w0 * q - u * tau * tau * (1.0 - math.exp(-q / tau))
    return w0 * (s - tau * (1.0 - math.exp(-s / tau)))


def lead_gain(L0: float, t: float, d_min: float) -> float:
    """Distance covered by the slowest admissible lead in time t: max(L0 + d_min s, 0) integrated."""
    if L0 <= 0.0:
        return 0.0
    if d_min < 0.0 and t >= L0 / (-d_min):
        return L0 * L0 / (-2.0 * d_min)
    return L0 * t + 0.5 * d_min * t * t


def max_periods_for(ego: float, T: float) -> int:
    """Periods an envelope from `ego` may need before its tail (braking at >= 0.5 m/s^2, plus 5 s)."""
    return int(math.ceil((ego / 0.5 + 5.0) / T)) + 200


def envelope(e0: float, fm: FallbackModel, max_periods: int) -> tuple:
    """Ego envelope under the fallback from e0: times, int e+, e+ at every sub-point; tail speed
    (negative: the fallback does not brake, or the envelope did not reach its tail: no F)."""
    tau, umin, umax, T, fb_w, n_sub, e_tail = fm.tau, fm.u_min, fm.u_max, fm.T, fm.fb_w, fm.n_sub, fm.e_tail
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


def m_from_envelope(L0: float, ts: np.ndarray, ints: np.ndarray, es: np.ndarray, tail: float,
                    fm: FallbackModel) -> float:
    """m(L0, e0) = B - g0 for a lead speed L0, given the envelope of e0 (module doc: the bound)."""
    d_min, h, tau = fm.d_min, fm.h, fm.tau
    dt = fm.T / fm.n_sub
    n = len(ts)
    best = math.inf
    for q in range(n):
        lb = lead_gain(L0, ts[q], d_min) - ints[q] - h * es[q]
        if lb < best:
            best = lb
    best -= fm.K * dt * dt / 8.0
    # tail: the lead's contribution only grows, the ego covers at most e*tau more
    lt = lead_gain(L0, ts[n - 1], d_min) - ints[n - 1] - tail * tau - h * tail
    if lt < best:
        best = lt
    return best


def point_bound(gap: float, lead: float, ego: float, fm: FallbackModel) -> float:
    """A lower bound of B at one exact state (no lattice rounding): the lattice's bound evaluated at
    (lead, ego) itself. Costs an envelope (thousands of steps): offline checks, not the ECU's cycle."""
    if ego < 0.0 or lead < 0.0:
        return -math.inf
    ts, ints, es, tail = envelope(ego, fm, max_periods_for(ego, fm.T))
    if tail < 0.0:
        return -math.inf
    return gap + m_from_envelope(lead, ts, ints, es, tail, fm)


def lookup(gap: float, lead: float, ego: float, lat: Lattice, upper: bool) -> float:
    """B(gap, lead, ego) read from the lattice in O(1).

    upper False: a lower bound of B (lead rounded down, ego up; -inf where the lattice does not reach):
    B >= 0 there proves the state in F. upper True: the other rounding (lead up, ego down; +inf where
    the lattice gives no estimate), an estimate from above, for "could this box hold a state of F"
    (never a proof).
    """
    x = (lead - lat.L0) / lat.step
    y = (ego - lat.e0) / lat.step
    nl, ne = lat.n_lead, lat.n_ego
    if not (x == x and y == y and gap == gap and lat.step < math.inf):
        return -math.inf       # no state, or a lattice that proves (and estimates) nothing
    if upper:
        if x > nl - 1:
            return math.inf    # m grows with the lead: beyond the lattice nothing bounds it from above
        i = int(math.ceil(x)) if x > 0.0 else 0
        j = ne - 1 if y > ne - 1 else (int(math.floor(y)) if y > 0.0 else 0)   # m falls with the ego
        v = lat.m[i * ne + j]
        # a -inf node has no envelope (a standing ego's fallback does not brake): no estimate, not B = -inf
        return math.inf if v == -math.inf else gap + v
    else:
        if x < 0.0:
            i = 0              # m is constant for lead <= 0 and the lattice starts at 0
            if lat.L0 > 0.0:
                return -math.inf
        else:
            i = nl - 1 if x > nl - 1 else int(math.floor(x))   # m non-decreasing in lead: the last column bounds
        if y > ne - 1:
            return -math.inf
        j = int(math.ceil(y)) if y > 0.0 else 0
    return gap + lat.m[i * ne + j]


#: A lattice that proves nothing (a certificate stored without its F bound): every lookup is -inf.
#: (An infinite step puts every state on its one node.)
NO_F = Lattice([-math.inf], 1, 1, 0.0, 0.0, math.inf)
