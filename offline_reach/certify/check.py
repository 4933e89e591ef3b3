"""Closed-loop check of a certificate: random states in W, the certified guard, bang-bang leads.

Shared by the CI test (2,000 states) and benchmarks/bench_certify.py (10^5).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import FollowerStopperParams
from offline_reach.certify.core import BIT_W, CertifyResult
from offline_reach.certify.sim import certificate_of, closed_loop, loop_of

__all__ = ["states_in_w", "check_closed_loop"]


def states_in_w(res: CertifyResult, n: int, rng: np.random.Generator) -> np.ndarray:
    """n states uniform within W's cells (cells drawn uniformly), as (gap, rel, ego) rows."""
    cells = np.argwhere(res.mask & BIT_W)
    pick = cells[rng.integers(0, len(cells), n)]
    u = rng.random((n, 3))
    cols = []
    for q, axis in enumerate((res.gap, res.rel_speed, res.ego_speed)):
        lo = axis[pick[:, q]]
        cols.append(lo + u[:, q] * (axis[pick[:, q] + 1] - lo))
    return np.stack(cols, axis=1)


def check_closed_loop(res: CertifyResult, n: int = 2000, horizon_s: float = 60.0, seed: int = 0,
                      config: EcuConfig | None = None, substeps: int = 10) -> dict[str, Any]:
    """Run the guarded loop; count criterion violations and periods outside the invariant."""
    # the limiter of the configuration certified (the table's own profile), as the assumptions are
    cfg = config if config is not None else (res.config or EcuConfig())
    rng = np.random.default_rng(seed)
    z0 = states_in_w(res, n, rng)
    rate = rng.uniform(0.1, 3.0, n)             # bang-bang switching rates, 1/s
    T = float(res.meta["T"])
    t0 = time.perf_counter()
    lmin, exits, fs_periods = closed_loop(z0, loop_of(int(round(horizon_s / T)), substeps, cfg), certificate_of(res),
                                          rate, seed)
    periods = n * int(round(horizon_s / T))
    return {"states": n, "horizon_s": horizon_s, "criterion_violations": int((lmin < 0).sum()),
            "min_criterion_m": float(lmin.min()), "exits_from_invariant": int(exits.sum()),
            "fs_share": float(fs_periods.sum() / periods), "wall_s": round(time.perf_counter() - t0, 2),
            "lead": "bang-bang d_min/d_max, random switching 0.1-3 /s", "ages": "at their bounds",
            "noise": "at +-bound, random sign", "limiter": "rise-limited (max_accel, max_jerk)"}


def one_period_escapes(res: CertifyResult, config: EcuConfig, n: int, seed: int = 0) -> dict[str, Any]:
    """Dense sampling of one period per action (certify_sim.sample_period): escapes from the successor
    box and violations of the between-sample criterion bound."""
    from offline_reach.certify.flow import period_boxes
    from offline_reach.certify.sim import sample_period
    ctrl = config.controller
    if not isinstance(ctrl, FollowerStopperParams):
        raise ValueError("certify needs a FollowerStopper closed loop (the fallback is the second action)")
    rng = np.random.default_rng(seed)
    axes = (res.gap, res.rel_speed, res.ego_speed)
    out: dict[str, Any] = {"samples": 0, "escapes": 0, "criterion_violations": 0}
    for action in (0, 1):
        s = sample_period(rng, n // 2, res.p, axes, action, ctrl, config.fallback())
        i, j, k = res.cell_index(s.start[:, 0], s.start[:, 1], s.start[:, 2])
        ok = i >= 0
        i, j, k = i[ok], j[ok], k[ok]
        boxes = np.stack([res.gap[i], res.gap[i + 1], res.rel_speed[j], res.rel_speed[j + 1],
                          res.ego_speed[k], res.ego_speed[k + 1]], axis=1)
        nb, lb = period_boxes(boxes, action, res.p)
        end = s.end[ok]
        esc = np.zeros(len(end), bool)
        for q in range(3):
            esc |= (end[:, q] < nb[:, 2 * q]) | (end[:, q] > nb[:, 2 * q + 1])
        out["samples"] += int(ok.sum())
        out["escapes"] += int(esc.sum())
        out["criterion_violations"] += int((s.lmin[ok] < lb).sum())
    return out


def record_soundness(res: CertifyResult, config: EcuConfig, n_period: int = 200_000, n_loop: int = 2000,
                     seed: int = 0) -> dict[str, Any]:
    """Run both checks and store their figures in res.meta['soundness_tests'] (for the table file)."""
    rec = {"one_period": one_period_escapes(res, config, n_period, seed),
           "closed_loop": check_closed_loop(res, n=n_loop, seed=seed, config=config)}
    res.meta["soundness_tests"] = rec
    return rec
