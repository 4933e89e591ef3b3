"""Soundness tightening: tightened tables pass verification on independent off-node samples."""

from __future__ import annotations

import numpy as np
import pytest

from offline_reach.sim.simulate import ClosedLoop
from offline_reach.tables.tighten import (TightenSettings, convexity, float32_floor, tighten_table,
                                     tightening_adversaries)
from offline_reach.tables.verify import DEFAULT_SEED, VerifySettings, verify_table
from reach_b2_helpers import target_table

FAST = TightenSettings(rounds=1, samples_per_round=1500, screen_dt=0.025)


def test_float32_floor_never_rounds_up():
    rng = np.random.default_rng(0)
    v = rng.normal(0, 50, 100_000)
    f = float32_floor(v)
    assert f.dtype == np.float32
    assert np.all(f.astype(np.float64) <= v)
    assert np.all(v - f.astype(np.float64) <= 2 * np.spacing(np.abs(v).astype(np.float32)).astype(np.float64))


def test_convexity_margin_covers_interpolation_overshoot():
    x = np.linspace(0, 4, 9)
    h = x[1] - x[0]
    conv = np.broadcast_to(x[:, None, None] ** 2, (9, 5, 5)).copy()
    c = convexity(conv)
    assert np.allclose(c, 2 * h**2)                 # second difference of x^2
    assert 0.5 * c.max() >= h**2 / 4                # >= max overshoot of linear interpolation
    lin = np.broadcast_to(3 * x[:, None, None], (9, 5, 5)).copy()
    assert np.allclose(convexity(lin), 0)
    assert np.allclose(convexity(-conv), 0)         # concave: interpolation undershoots, no margin


def test_tightened_table_passes_independent_verification():
    # V = l is an upper bound of the truth everywhere (the start of any HJ solve); it fails verify,
    # the tightened one must pass on samples of another seed.
    raw = target_table(horizon_s=2.0)
    before = verify_table(raw, VerifySettings(n_samples=1500, seed=11, dt=0.01))
    assert not before.passed and before.n_false_safe > 0
    tight, record = tighten_table(raw, FAST)
    assert np.all(tight.value <= raw.value)
    assert record["nodes_lowered"] > 0 and record["rounds"][0]["seed"] != DEFAULT_SEED
    after = verify_table(tight, VerifySettings(n_samples=3000, seed=DEFAULT_SEED, dt=0.01))
    assert after.passed, after.summary()
    assert after.n_false_safe == 0 and after.excess_max <= 0.05
    assert tight.meta["soundness"]["settings"]["floor"] == FAST.floor


def test_fallback_tightening_uses_the_exact_worst_case_only():
    from fs_ecu.model.config import load_config
    cfg = load_config("paper")
    raw = target_table(horizon_s=2.0, controller=cfg.fallback())
    loop = ClosedLoop.from_meta(raw.meta)
    advs = tightening_adversaries(loop, 2.0, raw)
    assert [a.name for a in advs] == ["const_dmin"]
    tight, _ = tighten_table(raw, FAST)
    rep = verify_table(tight, VerifySettings(n_samples=1500, seed=DEFAULT_SEED, dt=0.01))
    assert rep.passed, rep.summary()


def test_bad_horizon_is_refused():
    raw = target_table()
    raw.meta["horizon_s"] = float("nan")
    with pytest.raises(ValueError, match="horizon_s"):
        tighten_table(raw, FAST)


def test_far_field_shift_keeps_signs_order_and_only_lowers():
    from offline_reach.tables.tighten import far_field_shift
    rng = np.random.default_rng(2)
    v = np.sort(rng.normal(0, 5, 10_000))
    w = far_field_shift(v, 0.75, 1.0)
    assert np.all(w <= v)
    assert np.all(np.diff(w) > 0)                       # strictly increasing: finite differences keep sign
    assert np.array_equal(w > 0, v > 0)                 # the safe set is unchanged
    near = np.abs(v) <= 1.0
    assert np.array_equal(w[near], v[near])
    far = np.abs(v) >= 2.0
    assert np.allclose(v[far] - w[far], 0.75)
    with pytest.raises(ValueError):
        far_field_shift(v, 1.0)
