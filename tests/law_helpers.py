"""The test oracle of the FollowerStopper's switching gaps, and states that straddle them.

The law (fs_ecu.model.controller.fs_law) forms x_j only where it needs it and exposes none; the
tests that probe its region switches need the very floats it compares against, so the oracle
repeats the paper's formula in the law's operation order (omega_j + v_rel*^2 * inv2a_j + h_j v_ego).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fs_ecu.model.controller import FollowerStopperParams


def switching_gaps(rel_speed: Any, ego_speed: Any, p: FollowerStopperParams) -> tuple[Any, Any, Any]:
    """x_1, x_2, x_3 (m) for floats or arrays, bit for bit the ones fs_law compares the gap with."""
    omega1, omega2, omega3, inv2a1, inv2a2, inv2a3, h1, h2, h3, _ = p.law
    vr = np.minimum(np.asarray(rel_speed, dtype=float), 0.0)
    vr2 = vr * vr
    ego = np.asarray(ego_speed, dtype=float)
    xs = (omega1 + vr2 * inv2a1 + h1 * ego, omega2 + vr2 * inv2a2 + h2 * ego, omega3 + vr2 * inv2a3 + h3 * ego)
    if np.ndim(xs[0]) == 0:
        return tuple(float(x) for x in xs)   # type: ignore[return-value]  # tuple() of a generator of three floats
    return xs


def straddling_states(rng: np.random.Generator, n: int, p: FollowerStopperParams
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3n states: n on or 1-3 ulps either side of a random switching gap; n at the clips (rel_speed at
    +-0 or a hair from it: v_rel*; lead speed exactly 0 or r: v); n uniform."""
    rel = rng.uniform(-20.0, 15.0, n)
    ego = rng.uniform(0.0, 35.0, n)
    x = np.stack(switching_gaps(rel, ego, p))[rng.integers(0, 3, n), np.arange(n)]
    on = x + rng.integers(-3, 4, n) * np.spacing(x)          # on the gap, or 1-3 ulps off it
    rel_c = rng.choice([-1e-300, -0.0, 0.0, 1e-300, -1e-9, 1e-9], n)
    ego_c = rng.uniform(0.0, 35.0, n)
    lead_edge = rng.random(n) < 0.5
    rel_c = np.where(lead_edge, np.where(rng.random(n) < 0.5, -ego_c, p.r - ego_c), rel_c)
    gap_c = rng.uniform(0.0, 90.0, n)
    gap = np.concatenate([on, gap_c, rng.uniform(0.0, 120.0, n)])
    return gap, np.concatenate([rel, rel_c, rng.uniform(-20.0, 15.0, n)]), np.concatenate([ego, ego_c, rng.uniform(0.0, 35.0, n)])
