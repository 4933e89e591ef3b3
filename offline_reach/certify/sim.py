"""Ground truth for the certificate's tests: the sampled loop integrated exactly on fine steps.

Independent of certify_flow's bounds: the ego's lag is solved per fine step in
(v, e) form (saturated ramp, then exponential), the lead's speed is exact with
its stop at 0, the gap is the exact integral of both. d is constant on each fine
step. So any escape from a bound is the bound's fault, not the integrator's.

* :func:`sample_period` - one command period from sampled states, measurements
  (input ages and noise) and commands, vectorized (numpy).
* :func:`closed_loop` - the guarded loop with the certificate for many periods
  (numba): 20 Hz hold, rise limiter, ages and noise at their bounds, bang-bang leads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit, prange

from fs_ecu.model.certificate import BIT_W
from fs_ecu.model.controller import FallbackParams, FollowerStopperParams
from offline_reach.certify.fallback import curvature, lookup, point_bound
from offline_reach.certify.flow import (P_DMAX, P_DMIN, P_FB_OFFSET, P_LAT_E, P_LAT_R, P_N_E, P_N_G, P_N_R,
                                        P_T, P_TAU, P_UMAX, P_UMIN, P_CRIT_H, fs_command)
from offline_reach.certify.guard import DECIDE_FS, DECIDE_OUTSIDE, decide
from offline_reach.law import command_array, fallback_law, law_jit, rise_limited

if TYPE_CHECKING:
    from fs_ecu.model.config import EcuConfig
    from offline_reach.certify.core import CertifyResult

__all__ = ["ego_step", "lead_step", "PeriodSamples", "sample_period", "closed_loop", "scheduled_run", "runs_from_i",
           "guarded_vs_alone", "Certificate", "Loop", "Lead", "certificate_of", "loop_of"]


def ego_step(e: np.ndarray, v: np.ndarray, dt: float, tau: float, umin: float, umax: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Exact lag step with a constant command: (speed after dt, distance covered)."""
    e = np.asarray(e, float)
    v = np.broadcast_to(np.asarray(v, float), e.shape)
    e_end = np.empty_like(e)
    dist = np.empty_like(e)
    a0 = (v - e) / tau
    for sat, u in ((a0 > umax, umax), (a0 < umin, umin)):
        if not sat.any():
            continue
        es, vs = e[sat], v[sat]
        t1 = np.minimum((vs - es - u * tau) / u, dt)       # time spent saturated
        e1 = es + u * t1
        rest = dt - t1
        k = np.exp(-rest / tau)
        e_end[sat] = vs - (vs - e1) * k
        dist[sat] = es * t1 + 0.5 * u * t1 * t1 + vs * rest - (vs - e1) * tau * (1.0 - k)
    lin = ~((a0 > umax) | (a0 < umin))
    k = math.exp(-dt / tau)
    e_end[lin] = v[lin] - (v[lin] - e[lin]) * k
    dist[lin] = v[lin] * dt - (v[lin] - e[lin]) * tau * (1.0 - k)
    return e_end, dist


def lead_step(L: np.ndarray, d: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact lead step, speed clamped at 0 (a stopped lead cannot reverse): (speed, distance of max(L, 0))."""
    L = np.asarray(L, float)
    d = np.broadcast_to(np.asarray(d, float), L.shape)
    dd = np.where(L > 0.0, d, np.maximum(d, 0.0))
    nxt = L + dd * dt
    moving = L > 0.0
    stop = moving & (nxt < 0.0)
    dist = np.where(moving, 0.5 * (L + nxt) * dt, np.where(nxt > 0.0, nxt * nxt / (2.0 * np.maximum(dd, 1e-300)), 0.0))
    dist = np.where(stop, L * L / (-2.0 * np.minimum(dd, -1e-300)), dist)
    nxt = np.where(stop, 0.0, nxt)
    return nxt, dist


def _periods_d(rng: np.random.Generator, n: int, n_fine: int, dmin: float, dmax: float) -> np.ndarray:
    """(n, n_fine) lead accelerations: constants at the bounds, bang-bang with a random switch, uniform noise."""
    kind = rng.integers(0, 4, n)
    d = np.empty((n, n_fine))
    lo_first = rng.random(n) < 0.5
    sw = rng.integers(0, n_fine + 1, n)
    idx = np.arange(n_fine)[None, :]
    bang = np.where((idx < sw[:, None]) == lo_first[:, None], dmin, dmax)
    d[:] = bang
    d[kind == 0] = dmin
    d[kind == 1] = dmax
    u = kind == 3
    d[u] = rng.uniform(dmin, dmax, (int(u.sum()), n_fine))
    return d


def _pick(rng: np.random.Generator, n: int, lo: float, hi: float, p_edge: float = 0.5) -> np.ndarray:
    """Uniform in [lo, hi], at an end with probability p_edge (the bounds are where bounds break)."""
    x = rng.uniform(lo, hi, n)
    edge = rng.random(n) < p_edge
    return np.where(edge, np.where(rng.random(n) < 0.5, lo, hi), x)


@dataclass
class PeriodSamples:
    """One period from n sampled situations: start state, what the ECU read, the command, the outcome."""

    start: np.ndarray      # (n, 3) gap, rel, ego at the period start
    meas: np.ndarray       # (n, 3) measured gap, rel, ego
    v: np.ndarray          # (n,) command held over the period
    end: np.ndarray        # (n, 3)
    lmin: np.ndarray       # (n,) smallest gap - h*ego at the fine instants of the period


def _history(g: np.ndarray, L: np.ndarray, e: np.ndarray, acc_l: np.ndarray, acc_e: np.ndarray,
             t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State t after (g, L, e) under constant accelerations (lead clamped at 0, ego stops at 0)."""
    L1, dl = _lead_var(L, acc_l, t)
    t_e = np.where(acc_e < 0.0, np.minimum(e / np.maximum(-acc_e, 1e-300), t), t)
    e1 = np.maximum(e + acc_e * t, 0.0)
    de = e * t_e + 0.5 * acc_e * t_e * t_e
    return g + dl - de, L1, e1


def sample_period(rng: np.random.Generator, n: int, p: np.ndarray, axes: tuple, action: int,
                  fs: FollowerStopperParams, fb: FallbackParams, n_fine: int = 50) -> PeriodSamples:
    """Sample n situations on the grid, with input ages and noise up to their bounds, and run one period.

    The history is a valid trajectory: the state `age` ago is drawn on the grid and moved forwards with a
    constant ego acceleration in [u_min, u_max] and a constant lead acceleration in [d_min, d_max]; the
    radar frame and the ego frame are read at their own ages. Action 0 (FS) holds the FollowerStopper's
    command (fs_ecu's fs_law, compiled), the fallback's, or a limiter-lowered one; action 1 the fallback's
    (fs_ecu's fallback_law) or a lowered one.
    """
    tau, umin, umax, dmin, dmax, T = p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX], p[P_T]
    ga, ra, ea = axes
    a_r = _pick(rng, n, 0.0, p[P_LAT_R])
    a_e = _pick(rng, n, 0.0, p[P_LAT_E])
    A = np.maximum(a_r, a_e)
    g = rng.uniform(ga[0], ga[-1], n)
    e = rng.uniform(ea[0], ea[-1], n)
    L = e + rng.uniform(ra[0], ra[-1], n)
    acc_e = _pick(rng, n, umin, umax)
    acc_l = _pick(rng, n, dmin, dmax)
    g_r, L_r, e_r = _history(g, L, e, acc_l, acc_e, A - a_r)
    _, _, e_e = _history(g, L, e, acc_l, acc_e, A - a_e)
    g0, L0, e0 = _history(g, L, e, acc_l, acc_e, A)
    n_g, n_r, n_e = p[P_N_G], p[P_N_R], p[P_N_E]
    mg = g_r + _pick(rng, n, -n_g, n_g)
    mr = (L_r - e_r) + _pick(rng, n, -n_r, n_r)
    me = np.maximum(e_e + _pick(rng, n, -n_e, n_e), 0.0)
    v_fb = command_array(mg, mr, me, fb)[0]
    choice = rng.random(n)
    if action == 0:
        v_fs = command_array(mg, mr, me, fs)[0]
        top = np.maximum(v_fs, v_fb)
        v = np.where(choice < 0.55, v_fs, np.where(choice < 0.75, v_fb,
                     np.where(choice < 0.95, rng.random(n) * top, 0.0)))
    else:
        v = np.where(choice < 0.7, v_fb, rng.random(n) * v_fb)
    d = _periods_d(rng, n, n_fine, dmin, dmax)
    h = p[P_CRIT_H]
    dt = T / n_fine
    gg, LL, ee = g0.copy(), L0.copy(), e0.copy()
    lmin = gg - h * ee
    for s in range(n_fine):
        L1, dl = lead_step(LL, d[:, s], dt)
        e1, de = ego_step(ee, v, dt, tau, umin, umax)
        gg = gg + dl - de
        LL, ee = L1, e1
        np.minimum(lmin, gg - h * ee, out=lmin)
    start = np.stack([g0, L0 - e0, e0], axis=1)
    return PeriodSamples(start, np.stack([mg, mr, me], axis=1), v, np.stack([gg, LL - ee, ee], axis=1), lmin)


def _lead_var(L: np.ndarray, d: np.ndarray, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """lead_step with per-sample step lengths (history pieces)."""
    dd = np.where(L > 0.0, d, np.maximum(d, 0.0))
    nxt = L + dd * dt
    moving = L > 0.0
    stop = moving & (nxt < 0.0)
    dist = np.where(moving, 0.5 * (L + nxt) * dt,
                    np.where(nxt > 0.0, nxt * nxt / (2.0 * np.maximum(dd, 1e-300)), 0.0))
    dist = np.where(stop, L * L / (-2.0 * np.minimum(dd, -1e-300)), dist)
    return np.where(stop, 0.0, nxt), dist


# --------------------------------------------------------------- closed loop
@njit(cache=True)
def _ego_step_s(e: float, v: float, dt: float, tau: float, umin: float, umax: float) -> tuple:
    """Scalar twin of ego_step (exact lag step): (speed, distance)."""
    a0 = (v - e) / tau
    if a0 > umax or a0 < umin:
        u = umax if a0 > umax else umin
        t1 = (v - e - u * tau) / u
        if t1 > dt:
            t1 = dt
        e1 = e + u * t1
        rest = dt - t1
        k = math.exp(-rest / tau)
        return v - (v - e1) * k, e * t1 + 0.5 * u * t1 * t1 + v * rest - (v - e1) * tau * (1.0 - k)
    k = math.exp(-dt / tau)
    return v - (v - e) * k, v * dt - (v - e) * tau * (1.0 - k)


@njit(cache=True)
def _lead_step_s(L: float, d: float, dt: float) -> tuple:
    """Scalar twin of lead_step."""
    if L > 0.0:
        nxt = L + d * dt
        if nxt < 0.0:
            return 0.0, L * L / (-2.0 * d)
        return nxt, 0.5 * (L + nxt) * dt
    dd = d if d > 0.0 else 0.0
    nxt = L + dd * dt
    if nxt > 0.0:
        return nxt, nxt * nxt / (2.0 * dd)
    return nxt, 0.0


@njit(cache=True)
def _rand(state: np.ndarray, i: int) -> float:
    """xorshift64* per sample: reproducible under prange, uniform in [0, 1)."""
    x = state[i]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[i] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


class Certificate(NamedTuple):
    """The certificate's arrays every run reads (numba takes the tuple as one argument)."""

    p: np.ndarray          # packed parameters (certify.flow's P_* indices)
    ga: np.ndarray         # the grid's axes: gap, rel_speed, ego_speed
    ra: np.ndarray
    ea: np.ndarray
    mask: np.ndarray       # per-cell bits (BIT_W, BIT_FS, BIT_F)
    S_not_fs: np.ndarray   # prefix sums of cells not allowing FS / outside W (CertifyResult.sums)
    S_not_w: np.ndarray
    m: np.ndarray          # F's lattice (FallbackBound): m, its origin (lead, ego) and step
    mL0: float
    me0: float
    mstep: float


class Loop(NamedTuple):
    """A run's length, the fine steps per command period and the ECU's rise limiter."""

    n_periods: int
    n_sub: int
    max_accel: float
    max_jerk: float


class Lead(NamedTuple):
    """What one run's lead and noise do: bang-bang switching at `rate` (per s) when `sched` is empty,
    else d = sched[step // piece_steps]; noise signs random where signs[q] == 0."""

    rate: float
    sched: np.ndarray
    piece_steps: int
    signs: np.ndarray


def certificate_of(res: "CertifyResult") -> Certificate:
    """The kernels' view of a certificate (its prefix sums built once, by res.sums)."""
    s_fs, s_w = res.sums()
    fb = res.fb
    return Certificate(res.p, res.gap, res.rel_speed, res.ego_speed, res.mask, s_fs, s_w, fb.m, float(fb.L0),
                       float(fb.e0), float(fb.step))


def loop_of(n_periods: int, n_sub: int, config: "EcuConfig") -> Loop:
    """The run's clock and the configuration's limiter (its ecu block's max_accel, max_jerk)."""
    return Loop(int(n_periods), int(n_sub), float(config.ecu.max_accel), float(config.ecu.max_jerk))


@njit(cache=True)
def _in_invariant(g: float, L: float, e: float, c: Certificate, K: float) -> bool:
    """The state in I: in a W cell, or in F (B >= 0).

    The lattice lookup rounds (lead down, ego up), so along a trajectory it can dip below 0 for a
    period while B itself only grows (seen once in 10^5 RAV4 runs: 0.58 -> -0.14 -> 0.64); an exit
    needs B's exact bound below 0 too.
    """
    ga, ra, ea = c.ga, c.ra, c.ea
    gi = np.searchsorted(ga, g) - 1
    ri = np.searchsorted(ra, L - e) - 1
    ei = np.searchsorted(ea, e) - 1
    if 0 <= gi < ga.size - 1 and 0 <= ri < ra.size - 1 and 0 <= ei < ea.size - 1:
        if (c.mask[gi, ri, ei] & BIT_W) != 0:
            return True
    return lookup(g, L, e, c.m, c.mL0, c.me0, c.mstep) >= 0.0 or point_bound(g, L, e, c.p, K) >= 0.0


@njit(cache=True)
def _sign(fixed: float, rs: np.ndarray, i: int) -> float:
    """A noise sign: `fixed` unless 0, else +-1 at random."""
    if fixed != 0.0:
        return fixed
    return 1.0 if _rand(rs, i) < 0.5 else -1.0


@law_jit()
def _run_one(z: np.ndarray, loop: Loop, c: Certificate, lead: Lead, rs: np.ndarray, i: int, known0: bool = True,
             guarded: bool = True) -> tuple:
    """One run from z: (smallest l, periods outside I, periods with FS, periods flagged outside while
    the true state is in I, smallest gap).

    The lead as `lead` says (rs[i]: this run's random stream). The guard keeps "known in I" as the
    ECU does (from the previous decision; known0 at the start: True for a warm start, False for an
    entry-tested one, whose flags count from its first certified decision, the entry); OUTSIDE
    applies the fallback here.
    guarded=False: the FollowerStopper alone (same hold, ages, noise and limiter).
    """
    p = c.p
    n_sub = loop.n_sub
    sched, piece_steps, signs = lead.sched, lead.piece_steps, lead.signs
    tau, umin, umax, dmin, dmax, T = p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX], p[P_T]
    h = p[P_CRIT_H]
    dt = T / n_sub
    lag_r = int(round(p[P_LAT_R] / dt))
    lag_e = int(round(p[P_LAT_E] / dt))
    H = max(lag_r, lag_e) + 1
    off = p[P_FB_OFFSET]
    hg = np.empty(H)
    hr = np.empty(H)
    he = np.empty(H)
    g, e = z[0], z[2]
    L = z[1] + e
    scheduled = sched.size > 0
    d = dmin if _rand(rs, i) < 0.5 else dmax
    lim_v = e
    lim_rate = 0.0
    lo = g - h * e
    exits = 0
    fs_periods = 0
    flagged = 0
    known = known0
    certified = known0
    gmin = g
    step = 0
    K = curvature(p)
    for kp in range(loop.n_periods):
        in_i = not guarded or _in_invariant(g, L, e, c, K)   # (the FollowerStopper alone: not asked)
        if not in_i:
            exits += 1
        # measurement: frames as old as allowed (or the oldest there is), noise at its bound
        if step == 0:
            hg[0], hr[0], he[0] = g, L - e, e
        kr = lag_r if step >= lag_r else step
        ke = lag_e if step >= lag_e else step
        sg = _sign(signs[0], rs, i)
        sr = _sign(signs[1], rs, i)
        se = _sign(signs[2], rs, i)
        mg = hg[(step - kr) % H] + sg * p[P_N_G]
        mr = hr[(step - kr) % H] + sr * p[P_N_R]
        me = he[(step - ke) % H] + se * p[P_N_E]
        if me < 0.0:
            me = 0.0
        dec = (decide(mg, mr, me, known, c.ga, c.ra, c.ea, c.S_not_fs, c.S_not_w, p, c.m, c.mL0, c.me0, c.mstep)
               if guarded else DECIDE_FS)
        if dec == DECIDE_OUTSIDE and in_i and certified:
            flagged += 1           # certified once (entry passed, or warm) and still in I, yet "outside"
        known = dec != DECIDE_OUTSIDE
        certified = certified or known
        if dec == DECIDE_FS:
            target = fs_command(mg, mr, me, p)
            fs_periods += 1
        else:
            target = fallback_law(me, off)
        # the ECU's limiter (the model's rise_limited): rise bounded (accel, jerk), fall unlimited
        lim_v, lim_rate = rise_limited(lim_v, lim_rate, target, T, loop.max_accel, loop.max_jerk)
        v = lim_v
        for s in range(n_sub):
            if scheduled:
                q = step // piece_steps
                d = sched[q if q < sched.size else sched.size - 1]
            elif _rand(rs, i) < lead.rate * dt:
                d = dmax if d == dmin else dmin
            L1, dl = _lead_step_s(L, d, dt)
            e1, de = _ego_step_s(e, v, dt, tau, umin, umax)
            g = g + dl - de
            L, e = L1, e1
            step += 1
            hg[step % H], hr[step % H], he[step % H] = g, L - e, e
            l_now = g - h * e
            if l_now < lo:
                lo = l_now
            if g < gmin:
                gmin = g
    return lo, exits, fs_periods, flagged, gmin


@law_jit(parallel=True)
def closed_loop(z0: np.ndarray, loop: Loop, c: Certificate, switch_rate: np.ndarray, seed: int) -> tuple:
    """The certified guard in the loop from each z0, ages and noise at their bounds.

    Each sample's lead plays bang-bang (d_min / d_max) switching at random with its own rate
    (switch_rate, per s); commands go through the ECU's rise limiter (loop.max_accel, loop.max_jerk).
    Returns per sample: smallest l at the fine instants, periods outside I (neither in a W cell
    nor proven in F) at period starts, periods with FS.
    """
    n = z0.shape[0]
    lmin = np.empty(n)
    exits = np.zeros(n, dtype=np.int64)
    fs_periods = np.zeros(n, dtype=np.int64)
    rs = _seeds(n, seed)
    none = np.empty(0)
    rand_signs = np.zeros(3)
    for i in prange(n):
        lead = Lead(switch_rate[i], none, 1, rand_signs)
        lmin[i], exits[i], fs_periods[i], _, _ = _run_one(z0[i], loop, c, lead, rs, i)
    return lmin, exits, fs_periods


@njit(cache=True)
def _seeds(n: int, seed: int) -> np.ndarray:
    rs = np.empty(n, dtype=np.uint64)
    for i in range(n):
        rs[i] = np.uint64(seed * 1000003 + i * 7919 + 1) * np.uint64(0x9E3779B97F4A7C15) | np.uint64(1)
    return rs


@law_jit()
def scheduled_run(z: np.ndarray, sched: np.ndarray, piece_steps: int, loop: Loop, c: Certificate,
                  signs: np.ndarray, seed: int) -> tuple:
    """One guarded run against a given piecewise-constant lead (the optimised adversary's objective)."""
    rs = _seeds(1, seed)
    lo, exits, fs, _, _ = _run_one(z, loop, c, Lead(0.0, sched, piece_steps, signs), rs, 0)
    return lo, exits, fs


@law_jit(parallel=True)
def runs_from_i(z0: np.ndarray, known0: np.ndarray, loop: Loop, c: Certificate, switch_rate: np.ndarray,
                seed: int) -> tuple:
    """The ECU's certified rule from each z0 (known0: warm start, else entry-tested), bang-bang leads
    switching anywhere inside a period: per run smallest l, periods outside I, periods flagged outside
    while the true state is in I."""
    n = z0.shape[0]
    lmin = np.empty(n)
    exits = np.zeros(n, dtype=np.int64)
    flagged = np.zeros(n, dtype=np.int64)
    rs = _seeds(n, seed)
    none = np.empty(0)
    rand_signs = np.zeros(3)
    for i in prange(n):
        lead = Lead(switch_rate[i], none, 1, rand_signs)
        lmin[i], exits[i], _, flagged[i], _ = _run_one(z0[i], loop, c, lead, rs, i, known0[i], True)
    return lmin, exits, flagged


@law_jit()
def _pair(z: np.ndarray, lead: Lead, loop: Loop, c: Certificate, seed: int) -> tuple:
    """One lead against the guarded loop and against the FollowerStopper alone (same noise draws)."""
    rs = _seeds(1, seed)
    lg, _, _, _, gg = _run_one(z, loop, c, lead, rs, 0, True, True)
    rs = _seeds(1, seed)
    _, _, _, _, ga_ = _run_one(z, loop, c, lead, rs, 0, True, False)
    return gg, ga_, lg


@law_jit(parallel=True)
def guarded_vs_alone(z0: np.ndarray, leads: np.ndarray, piece_steps: np.ndarray, loop: Loop, c: Certificate,
                     signs: np.ndarray, seed: int) -> tuple:
    """Each row's lead schedule (leads[i], pieces of piece_steps[i] fine steps: switching anywhere inside
    a period) against the certified guard and against the FollowerStopper alone: smallest gap of each,
    smallest l of the guarded run."""
    n = z0.shape[0]
    g_guard = np.empty(n)
    g_alone = np.empty(n)
    l_guard = np.empty(n)
    for i in prange(n):
        lead = Lead(0.0, leads[i], piece_steps[i], signs)
        g_guard[i], g_alone[i], l_guard[i] = _pair(z0[i], lead, loop, c, seed + i)
    return g_guard, g_alone, l_guard
