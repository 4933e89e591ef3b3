"""The certificate's two claims, checked on the ECU's own rule (compiled: the same definition).

1. From I = W u F the guard never says "outside" while the true state is in I
   (:func:`check_runs_from_i`): starts in W's cells and in F beyond them (below the lowest W cell,
   beyond the grid's edges), warm (known in I) and entry-tested (known from the first certified
   decision), bang-bang leads switching anywhere inside a period, input ages and noise at their bounds.
2. No collision where the FollowerStopper alone has none (:func:`compare_with_fs_alone`): what is
   proven is l >= 0 from I, so the guarded loop started in I never collides; an adversarial search
   (a random screen of leads, then refinement of the worst) looks for a lead that makes it collide
   while the FollowerStopper alone, same start, same lead, does not. How much smaller the guarded
   loop's smallest gap can be is reported too: it is not a claim (the guard may brake later than
   FS would, as long as l >= 0 holds).

Both run the modelled, lagless loop (the certificate's assumptions): the velocity law at once, the
command held for T, the rise limiter. The comparison runs behind the actuator too
(:func:`compare_lagged_with_fs_alone`: the lagged, delayed car, the certificate behind the actuator).
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from fs_ecu.model.config import EcuConfig
from offline_reach.certify.check import states_in_w
from offline_reach.certify.core import BIT_W, CertifyResult
from offline_reach.certify.flow import P_DMAX, P_DMIN
from offline_reach.certify.lag_sim import lag_pairs, lag_setup, states_in_cells
from offline_reach.certify.lagged import LagCertifyResult
from offline_reach.certify.sim import certificate_of, guarded_vs_alone, loop_of, runs_from_i

__all__ = ["states_in_f", "check_runs_from_i", "compare_with_fs_alone", "lag_states_in_f",
           "compare_lagged_with_fs_alone"]


def _sample_outside_w(n: int, draw: Callable[[int], np.ndarray], keep: Callable[[np.ndarray], np.ndarray],
                      width: int, max_tries: int) -> np.ndarray:
    """n rows of `draw(m)` (m candidates a try) whose lead does not reverse (rel + ego >= 0) and that
    `keep` accepts; fewer if `max_tries` draws do not find them."""
    out: list[np.ndarray] = []
    have = 0
    for _ in range(max_tries):
        z = draw(20 * n)
        z = z[z[:, 1] + z[:, 2] >= 0.0]                         # the lead does not reverse
        ok = keep(z)
        out.append(z[ok])
        have += int(ok.sum())
        if have >= n:
            break
    return np.concatenate(out)[:n] if out else np.empty((0, width))


def states_in_f(res: CertifyResult, n: int, rng: np.random.Generator, max_tries: int = 200) -> np.ndarray:
    """n states in F outside W's cells (gap to 1.5x the grid's top, rel 15 m/s beyond both edges)."""
    g_hi = 1.5 * float(res.gap[-1])
    r_lo, r_hi = float(res.rel_speed[0]) - 15.0, float(res.rel_speed[-1]) + 15.0
    e_hi = float(res.ego_speed[-1])

    def draw(m: int) -> np.ndarray:
        return np.column_stack([rng.uniform(0.0, g_hi, m), rng.uniform(r_lo, r_hi, m), rng.uniform(0.0, e_hi, m)])

    def keep(z: np.ndarray) -> np.ndarray:
        return res.in_f(z[:, 0], z[:, 1], z[:, 2]) & ((res.mask_at(z[:, 0], z[:, 1], z[:, 2]) & BIT_W) == 0)

    return _sample_outside_w(n, draw, keep, 3, max_tries)


def check_runs_from_i(res: CertifyResult, n: int = 2000, horizon_s: float = 60.0, seed: int = 0,
                      config: EcuConfig | None = None, substeps: int = 10) -> dict[str, Any]:
    """Runs from I (half in W's cells, half in F beyond them; half warm, half entry-tested): how many
    periods the guard flags "outside" while the true state is in I, exits from I, l's minimum."""
    cfg = config if config is not None else (res.config or EcuConfig())
    rng = np.random.default_rng(seed)
    z_f = states_in_f(res, n // 2, rng)
    z0 = np.concatenate([states_in_w(res, n - len(z_f), rng), z_f])
    known0 = rng.random(len(z0)) < 0.5
    T = float(res.meta["T"])
    t0 = time.perf_counter()
    lmin, exits, flagged = runs_from_i(z0, known0, loop_of(int(round(horizon_s / T)), substeps, cfg),
                                       certificate_of(res), rng.uniform(0.1, 3.0, len(z0)), seed)
    return {"runs": len(z0), "in_w": len(z0) - len(z_f), "in_f_outside_w": len(z_f), "warm": int(known0.sum()),
            "horizon_s": horizon_s, "flagged_periods": int(flagged.sum()), "flagged_runs": int((flagged > 0).sum()),
            "exits_from_invariant": int(exits.sum()), "criterion_violations": int((lmin < 0).sum()),
            "min_criterion_m": float(lmin.min()), "wall_s": round(time.perf_counter() - t0, 1),
            "lead": "bang-bang d_min/d_max, switching at random fine steps (0.1-3 /s)",
            "ages": "at their bounds", "noise": "at +-bound, random sign"}


def _schedules(rng: np.random.Generator, n: int, pieces: int, d_lo: float, d_hi: float) -> np.ndarray:
    """Piecewise-constant lead accelerations: bang-bang, uniform and hold-then-brake pieces."""
    kind = rng.integers(0, 3, n)
    d = np.where(rng.random((n, pieces)) < 0.5, d_lo, d_hi)
    d[kind == 1] = rng.uniform(d_lo, d_hi, (int((kind == 1).sum()), pieces))
    brake_at = rng.integers(0, pieces, n)
    hold = (kind == 2)[:, None] & (np.arange(pieces)[None, :] >= brake_at[:, None])
    return np.where(hold, d_lo, d)


def _search(z0: np.ndarray, run: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple], rng: np.random.Generator,
            d_lo: float, d_hi: float, steps_total: int, substeps: int, pieces: int, refine: int, rounds: int,
            children: int) -> dict[str, Any]:
    """The adversarial search of :func:`compare_with_fs_alone` on any pair of loops: `run(z, leads,
    piece_steps)` gives (guarded smallest gap, FS alone's, guarded smallest l) per row."""
    base = steps_total // pieces
    piece_steps = base + rng.integers(1, substeps, len(z0))           # never a whole number of periods
    piece_steps[piece_steps % substeps == 0] += 1
    sched = _schedules(rng, len(z0), pieces, d_lo, d_hi)
    t0 = time.perf_counter()
    g_guard, g_alone, l_guard = run(z0, sched, piece_steps)
    evaluated = len(z0)
    worst_rows = []
    picks = np.unique(np.concatenate([np.argsort(g_guard)[:refine], np.argsort(g_guard - g_alone)[:refine]]))
    for q in picks:
        z, s, ps = z0[q], sched[q].copy(), piece_steps[q]
        score = min(g_guard[q], g_guard[q] - g_alone[q])
        best = (g_guard[q], g_alone[q], l_guard[q])
        for _ in range(rounds):
            kids = np.repeat(s[None, :], children, axis=0)
            flip = rng.random(kids.shape) < 0.15
            kids[flip] = np.where(rng.random(int(flip.sum())) < 0.5, d_lo, d_hi)
            redraw = rng.random(kids.shape) < 0.05
            kids[redraw] = rng.uniform(d_lo, d_hi, int(redraw.sum()))
            gg, ga_, lg = run(np.repeat(z[None, :], children, axis=0), kids, np.full(children, ps))
            evaluated += children
            sc = np.minimum(gg, gg - ga_)
            k = int(np.argmin(sc))
            if sc[k] < score:
                score, s, best = sc[k], kids[k], (gg[k], ga_[k], lg[k])
            worst_rows.append((gg, ga_, lg))
        worst_rows.append((np.array([best[0]]), np.array([best[1]]), np.array([best[2]])))
    all_gg = np.concatenate([g_guard] + [r[0] for r in worst_rows])
    all_ga = np.concatenate([g_alone] + [r[1] for r in worst_rows])
    all_lg = np.concatenate([l_guard] + [r[2] for r in worst_rows])
    worse = all_ga - all_gg
    return {"leads": int(evaluated), "screen": int(len(z0)), "refined": int(len(picks)),
            "guarded_collides_fs_alone_not": int(((all_gg < 0.0) & (all_ga >= 0.0)).sum()),
            "guarded_collisions": int((all_gg < 0.0).sum()), "fs_alone_collisions": int((all_ga < 0.0).sum()),
            "criterion_violations": int((all_lg < 0.0).sum()), "min_criterion_m": float(all_lg.min()),
            "min_gap_guarded_m": float(all_gg.min()),
            "min_gap_fs_alone_m": float(all_ga.min()),
            "guarded_below_fs_alone_by_0_1_m": int((worse > 0.1).sum()),
            "largest_shortfall_m": float(worse.max()), "wall_s": round(time.perf_counter() - t0, 1),
            "lead": "piecewise-constant d in [d_min, d_max], pieces no multiple of T; worst refined by mutation"}


def compare_with_fs_alone(res: CertifyResult, screen: int = 2000, refine: int = 8, rounds: int = 6,
                          children: int = 64, pieces: int = 40, horizon_s: float = 40.0, seed: int = 0,
                          config: EcuConfig | None = None, substeps: int = 10) -> dict[str, Any]:
    """Adversarial leads against the guarded loop and the FollowerStopper alone, from the same states
    in I. Screen: `screen` random (state, lead) pairs, pieces of a random length that is no multiple of
    the period (the lead switches inside periods). Refinement: for the `refine` pairs where the
    guarded gap is smallest and the `refine` where it is smallest against FS alone's, `rounds` rounds
    of `children` mutations each (pieces flipped to a bound or redrawn), keeping the worst.
    Counts the leads where the guarded loop collides and FS alone does not (the claim: none)."""
    cfg = config if config is not None else (res.config or EcuConfig())
    rng = np.random.default_rng(seed)
    T = float(res.meta["T"])
    n_periods = int(round(horizon_s / T))
    z_f = states_in_f(res, screen // 4, rng)
    z0 = np.concatenate([states_in_w(res, screen - len(z_f), rng), z_f])
    signs = np.array([1.0, 1.0, -1.0])                                   # noise that raises FS's command
    loop, cert = loop_of(n_periods, substeps, cfg), certificate_of(res)

    def run(z: np.ndarray, s: np.ndarray, ps: np.ndarray) -> tuple:
        return guarded_vs_alone(z, s, ps, loop, cert, signs, seed)

    out = _search(z0, run, rng, float(res.p[P_DMIN]), float(res.p[P_DMAX]), n_periods * substeps, substeps, pieces,
                  refine, rounds, children)
    return {**out, "horizon_s": horizon_s, "ages": "at their bounds", "noise": "gap +, rel +, ego - at bound"}


def lag_states_in_f(res: LagCertifyResult, n: int, rng: np.random.Generator, max_tries: int = 200) -> np.ndarray:
    """n states (gap, rel, ego, accel) in F (the lattice's lower bound of B >= 0) outside W's cells: gap to
    1.5x the grid's top, rel 15 m/s beyond both edges, any acceleration the car can have."""
    ga, ra, ea, _ = res.axes
    g_hi, r_lo, r_hi = 1.5 * float(ga[-1]), float(ra[0]) - 15.0, float(ra[-1]) + 15.0
    u_lo, u_hi = float(res.data.u_min), float(res.data.u_max)

    def draw(m: int) -> np.ndarray:
        return np.column_stack([rng.uniform(0.0, g_hi, m), rng.uniform(r_lo, r_hi, m),
                                rng.uniform(0.0, float(ea[-1]), m), rng.uniform(u_lo, u_hi, m)])

    def keep(z: np.ndarray) -> np.ndarray:
        return res.in_f(z) & ((res.mask_at(z) & BIT_W) == 0)

    return _sample_outside_w(n, draw, keep, 4, max_tries)


def compare_lagged_with_fs_alone(res: LagCertifyResult, screen: int = 2000, refine: int = 8, rounds: int = 6,
                                 children: int = 64, pieces: int = 40, horizon_s: float = 40.0, seed: int = 0,
                                 substeps: int = 10, accel_known: bool = True,
                                 lag: tuple[float, float] | None = None) -> dict[str, Any]:
    """:func:`compare_with_fs_alone` behind the actuator: the guarded loop (the certificate behind the
    actuator deciding) and the FollowerStopper alone on the lagged, delayed car of
    :mod:`offline_reach.certify.lag_sim`, the lag played over the interval (each end, slow to brake and
    quick to pull, a random end every period: spread over the leads), the dead time at its bound.
    `lag` plays another interval (the power check)."""
    rng = np.random.default_rng(seed)
    loop, p, (m, shape, origin, sc) = lag_setup(res, horizon_s, substeps, lag)
    z_f = lag_states_in_f(res, screen // 4, rng)
    z0 = np.concatenate([states_in_cells(res.mask, BIT_W, res.axes, screen - len(z_f), rng), z_f])
    signs = np.array([1.0, 1.0, -1.0])                                   # noise that raises FS's command

    def run(z: np.ndarray, s: np.ndarray, ps: np.ndarray) -> tuple:
        play = np.arange(len(z), dtype=np.int64) % 4
        return lag_pairs(z, s, ps.astype(np.int64), loop, p, m, shape, origin, sc, play, signs, bool(accel_known),
                         seed)

    out = _search(z0, run, rng, float(res.data.d_min), float(res.data.d_max), loop.n_periods * substeps, substeps,
                  pieces, refine, rounds, children)
    return {**out, "horizon_s": horizon_s, "lag_played": [loop.tau_lo, loop.tau_hi], "dead_time_steps": loop.n_delay,
            "ages": "at their bounds", "noise": "gap +, rel +, ego - at bound", "accel_known": bool(accel_known)}
