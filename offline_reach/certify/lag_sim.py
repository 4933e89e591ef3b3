"""Ground truth for the certificate behind the actuator: the guarded loop on a lagged, delayed car.

Independent of the certificate's bounds: per fine step the car's velocity law makes its request from
the held command and the true speed, a delay line holds it for the dead time, and the lag's exact step
(the model's :func:`~fs_ecu.model.actuator.advance_actuator`) moves the actual acceleration, with
tau_a as the run's lag play chooses; the way covered is that step's exact integral; a stopped car is
held. The lead plays bang-bang (d_min / d_max) switching at random anywhere inside a period; the
ECU's measurements are as old as allowed, with noise at its bound; the decision is the ECU's own
rule (:func:`fs_ecu.model.lag_certified_rule.lag_decide`), compiled; commands pass its rise limiter.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import prange

from fs_ecu.model.certificate import DECIDE_FS, DECIDE_OUTSIDE
from offline_reach.certify.flow import P_CRIT_H, P_DMAX, P_DMIN, P_FB_OFFSET, P_LAT_E, P_LAT_R, P_N_E, P_N_G, \
    P_N_R, P_T, P_TAU, P_UMAX, P_UMIN, fs_command
from offline_reach.certify.lagged import _data_of
from offline_reach.certify.shared import lag_decide
from offline_reach.certify.sim import Lead, _lead_step_s, _rand, _seeds, _sign
from offline_reach.law import fallback_law, law_jit, rise_limited

if TYPE_CHECKING:
    from offline_reach.certify.lagged import LagCertifyResult

__all__ = ["check_lagged", "states_in_cells", "LagLoop", "lag_runs", "lag_pairs", "PLAY_LO", "PLAY_HI", "PLAY_SLOW_BRAKE",
           "PLAY_RANDOM"]

#: lag plays: tau_a at the interval's low end, at its high end, "slow to brake, quick to pull" (tau_hi
#: while the request seen is below a, tau_lo otherwise), or a fresh random end every period
PLAY_LO, PLAY_HI, PLAY_SLOW_BRAKE, PLAY_RANDOM = 0, 1, 2, 3


class LagLoop(NamedTuple):
    """A run's clock, the ECU's limiter and the car's actuator."""

    n_periods: int
    n_sub: int
    max_accel: float
    max_jerk: float
    tau_lo: float      # the lag the plant plays (may differ from the certificate's: the power check)
    tau_hi: float
    n_delay: int       # dead time in fine steps


@law_jit()
def _run(z: np.ndarray, loop: LagLoop, p: np.ndarray, m: np.ndarray, shape: np.ndarray, origin: np.ndarray,
         sc: np.ndarray, lead: Lead, play: int, accel_known: bool, rs: np.ndarray, i: int, guarded: bool) -> tuple:
    """One run from z = (gap, rel, ego, accel), warm (known in I): (smallest l, periods with FS,
    periods flagged outside while certified, smallest gap). `guarded` False: the FollowerStopper alone
    (its command every period, the same limiter, lead, noise and lag play)."""
    d = _data_of(m, shape, origin, sc)
    n_sub = loop.n_sub
    tau, umin, umax, dmin, dmax, T = p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX], p[P_T]
    h = p[P_CRIT_H]
    off = p[P_FB_OFFSET]
    dt = T / n_sub
    lag_r = int(round(p[P_LAT_R] / dt))
    lag_e = int(round(p[P_LAT_E] / dt))
    H = max(lag_r, lag_e) + 1
    hg = np.empty(H)
    hr = np.empty(H)
    he = np.empty(H)
    ha = np.empty(H)
    nd = loop.n_delay
    line = np.empty(nd if nd > 0 else 1)
    g, e, a = z[0], z[2], z[3]
    L = z[1] + e
    d_lead = dmin if _rand(rs, i) < 0.5 else dmax
    sched, piece_steps, signs = lead.sched, lead.piece_steps, lead.signs
    scheduled = sched.size > 0
    x0 = math.exp(-dt / loop.tau_lo)
    g0 = -math.expm1(-dt / loop.tau_lo) / (dt / loop.tau_lo)
    x1 = math.exp(-dt / loop.tau_hi)
    g1 = -math.expm1(-dt / loop.tau_hi) / (dt / loop.tau_hi)
    w0 = dt + loop.tau_lo * math.expm1(-dt / loop.tau_lo)     # the way's lag term per unit (a - seen) tau_a
    w1 = dt + loop.tau_hi * math.expm1(-dt / loop.tau_hi)
    lim_v = e
    lim_rate = 0.0
    lo = g - h * e
    gmin = g
    fs_periods = 0
    flagged = 0
    known = True
    step = 0
    for q in range(line.size):
        line[q] = a                  # the requests in flight: what the car is doing (any is allowed)
    hi_now = _rand(rs, i) < 0.5
    for kp in range(loop.n_periods):
        if step == 0:
            hg[0], hr[0], he[0], ha[0] = g, L - e, e, a
        kr = lag_r if step >= lag_r else step
        ke = lag_e if step >= lag_e else step
        mg = hg[(step - kr) % H] + _sign(signs[0], rs, i) * p[P_N_G]
        mr = hr[(step - kr) % H] + _sign(signs[1], rs, i) * p[P_N_R]
        me = he[(step - ke) % H] + _sign(signs[2], rs, i) * p[P_N_E]
        if me < 0.0:
            me = 0.0
        a_hi = ha[(step - ke) % H] if accel_known else umax
        v_fs = fs_command(mg, mr, me, p)
        dec = lag_decide(mg, mr, me, a_hi, v_fs, known, d) if guarded else DECIDE_FS
        if dec == DECIDE_OUTSIDE:
            flagged += 1
        known = dec != DECIDE_OUTSIDE
        if dec == DECIDE_FS:
            target = v_fs
            fs_periods += 1
        else:
            target = fallback_law(me, off)
        lim_v, lim_rate = rise_limited(lim_v, lim_rate, target, T, loop.max_accel, loop.max_jerk)
        v = lim_v
        if play == PLAY_RANDOM:
            hi_now = _rand(rs, i) < 0.5
        for s in range(n_sub):
            if scheduled:
                q = step // piece_steps
                d_lead = sched[q if q < sched.size else sched.size - 1]
            elif _rand(rs, i) < lead.rate * dt:
                d_lead = dmax if d_lead == dmin else dmin
            req = (v - e) / tau
            req = umin if req < umin else (umax if req > umax else req)
            if e <= 0.0 and req < 0.0:
                req = 0.0                       # a stopped car does not roll back
            if nd > 0:
                slot = step % nd
                seen = line[slot]
                line[slot] = req
            else:
                seen = req
            if play == PLAY_LO:
                hi = False
            elif play == PLAY_HI:
                hi = True
            elif play == PLAY_SLOW_BRAKE:
                hi = seen < a
            else:
                hi = hi_now
            decay, gain, w = (x1, g1, w1) if hi else (x0, g0, w0)
            tau_a = loop.tau_hi if hi else loop.tau_lo
            a_end = seen + (a - seen) * decay
            mean = seen + (a - seen) * gain
            e_end = e + mean * dt
            way = e * dt + 0.5 * seen * dt * dt + (a - seen) * tau_a * w
            if e_end < 0.0:
                e_end = 0.0
                way = 0.5 * e * dt if way > 0.5 * e * dt else (way if way > 0.0 else 0.0)
            L1, dl = _lead_step_s(L, d_lead, dt)
            g = g + dl - way
            L, e = L1, e_end
            a = 0.0 if (e <= 0.0 and a_end < 0.0) else a_end
            step += 1
            hg[step % H], hr[step % H], he[step % H], ha[step % H] = g, L - e, e, a
            l_now = g - h * e
            if l_now < lo:
                lo = l_now
            if g < gmin:
                gmin = g
    return lo, fs_periods, flagged, gmin


@law_jit(parallel=True)
def lag_runs(z0: np.ndarray, loop: LagLoop, p: np.ndarray, m: np.ndarray, shape: np.ndarray, origin: np.ndarray,
             sc: np.ndarray, rate: np.ndarray, play: np.ndarray, accel_known: bool, seed: int) -> tuple:
    """The certified guard from each z0 (warm starts in I): per run smallest l, FS periods, flagged
    periods, smallest gap."""
    n = z0.shape[0]
    lmin = np.empty(n)
    fs = np.zeros(n, dtype=np.int64)
    flagged = np.zeros(n, dtype=np.int64)
    gmin = np.empty(n)
    rs = _seeds(n, seed)
    none = np.empty(0)
    rand_signs = np.zeros(3)
    for i in prange(n):
        lead = Lead(rate[i], none, 1, rand_signs)
        lmin[i], fs[i], flagged[i], gmin[i] = _run(z0[i], loop, p, m, shape, origin, sc, lead, play[i],
                                                   accel_known, rs, i, True)
    return lmin, fs, flagged, gmin


@law_jit(parallel=True)
def lag_pairs(z0: np.ndarray, leads: np.ndarray, piece_steps: np.ndarray, loop: LagLoop, p: np.ndarray,
              m: np.ndarray, shape: np.ndarray, origin: np.ndarray, sc: np.ndarray, play: np.ndarray,
              signs: np.ndarray, accel_known: bool, seed: int) -> tuple:
    """Each row's lead schedule (leads[i], pieces of piece_steps[i] fine steps) against the certified guard
    and against the FollowerStopper alone, same noise draws and lag play: smallest gap of each, smallest
    l of the guarded run."""
    n = z0.shape[0]
    g_guard = np.empty(n)
    g_alone = np.empty(n)
    l_guard = np.empty(n)
    for i in prange(n):
        lead = Lead(0.0, leads[i], piece_steps[i], signs)
        rs = _seeds(1, seed + i)
        l_guard[i], _, _, g_guard[i] = _run(z0[i], loop, p, m, shape, origin, sc, lead, play[i], accel_known, rs, 0,
                                            True)
        rs = _seeds(1, seed + i)
        _, _, _, g_alone[i] = _run(z0[i], loop, p, m, shape, origin, sc, lead, play[i], accel_known, rs, 0, False)
    return g_guard, g_alone, l_guard


def states_in_cells(mask: np.ndarray, bit: int, axes: tuple, n: int, rng: np.random.Generator) -> np.ndarray:
    """n states uniform within the cells carrying `bit` (cells drawn uniformly), one row per state."""
    cells = np.argwhere(mask & bit)
    pick = cells[rng.integers(0, len(cells), n)]
    u = rng.random((n, len(axes)))
    cols = [axis[pick[:, q]] + u[:, q] * (axis[pick[:, q] + 1] - axis[pick[:, q]]) for q, axis in enumerate(axes)]
    return np.stack(cols, axis=1)


def lag_setup(res: "LagCertifyResult", horizon_s: float, substeps: int,
              lag: tuple[float, float] | None = None) -> tuple[LagLoop, np.ndarray, tuple]:
    """(the run's LagLoop, the packed loop parameters, the flattened decision data) for runs against
    `res`: the dead time at its bound (whole fine steps), the lag interval the certificate's or `lag`."""
    from offline_reach.certify.lagged import _flat
    from offline_reach.certify.params import CertifyParams, pack
    cfg = res.config
    if cfg is None:
        raise ValueError("the check needs the certified configuration")
    p = pack(cfg, CertifyParams(**res.meta["params"]))
    act = cfg.vehicle.actuator_interval
    lo, hi = lag if lag is not None else (act.tau_lo, act.tau_hi)
    dt = p[P_T] / substeps
    loop = LagLoop(int(round(horizon_s / p[P_T])), substeps, float(cfg.ecu.max_accel), float(cfg.ecu.max_jerk),
                   float(lo), float(hi), int(math.floor(act.dead_time_max / dt + 1e-9)))
    return loop, p, _flat(res.data)


def check_lagged(res: "LagCertifyResult", n: int = 2000, horizon_s: float = 60.0, seed: int = 0,
                 substeps: int = 10, lag: tuple[float, float] | None = None, accel_known: bool = True) -> dict:
    """The guarded loop from n warm states in W (the certified cells): criterion violations, periods
    flagged outside, the FS share. `lag` plays another interval than the certificate's (the power
    check); the dead time is played at its bound (as whole fine steps), the lag plays are spread
    over the runs (each end, slow-to-brake-quick-to-pull, a random end every period)."""
    import time
    from fs_ecu.model.certificate import BIT_W
    loop, p, (m, shape, origin, sc) = lag_setup(res, horizon_s, substeps, lag)
    rng = np.random.default_rng(seed)
    z0 = states_in_cells(res.mask, BIT_W, res.axes, n, rng)
    rate = rng.uniform(0.1, 3.0, n)
    play = np.arange(n, dtype=np.int64) % 4
    t0 = time.perf_counter()
    lmin, fs, flagged, gmin = lag_runs(z0, loop, p, m, shape, origin, sc, rate, play, bool(accel_known), int(seed))
    periods = n * loop.n_periods
    return {"states": n, "horizon_s": horizon_s, "lag_played": [loop.tau_lo, loop.tau_hi],
            "dead_time_steps": loop.n_delay,
            "criterion_violations": int((lmin < 0).sum()), "min_criterion_m": float(lmin.min()),
            "collisions": int((gmin < 0).sum()), "flagged_periods": int(flagged.sum()),
            "fs_share": float(fs.sum() / periods), "accel_known": bool(accel_known),
            "wall_s": round(time.perf_counter() - t0, 2)}
