"""One-period bounds of the certificate against dense exact sampling (states x leads x ages x noise)."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.controller import follower_stopper
from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import config_of_table
from offline_reach.certify.flow import ACTION_FB, ACTION_FS, ego_delta, ego_delta_integral, fs_command, period_boxes
from offline_reach.certify.params import CertifyParams, pack
from offline_reach.certify.sim import ego_step, lead_step, sample_period

SAMPLES_PER_CASE = 125_000   # 2 profiles x 2 actions x 2 seeds x 125k = 10^6 in this file


@pytest.fixture(scope="module", params=["paper", "original_distance"])
def loop(request):
    table = SafetyTable.load(resolve_table(request.param))
    cfg = config_of_table(table)
    return table, cfg, pack(cfg, CertifyParams.from_config(cfg))


def _cells(axes, z):
    ok = np.ones(len(z), bool)
    idx = []
    for q, a in enumerate(axes):
        ok &= (z[:, q] >= a[0]) & (z[:, q] <= a[-1])
        idx.append(np.clip(np.searchsorted(a, z[:, q]) - 1, 0, a.size - 2))
    return ok, idx


@pytest.mark.parametrize("action", [ACTION_FS, ACTION_FB])
@pytest.mark.parametrize("seed", [11, 12])
def test_no_escape_and_between_sample_bound(loop, action, seed):
    table, cfg, p = loop
    axes = (table.gap, table.rel_speed, table.ego_speed)
    s = sample_period(np.random.default_rng(seed), SAMPLES_PER_CASE, p, axes, action, cfg.controller, cfg.fallback())
    ok, (i, j, k) = _cells(axes, s.start)
    assert ok.mean() > 0.9
    i, j, k = i[ok], j[ok], k[ok]
    boxes = np.stack([table.gap[i], table.gap[i + 1], table.rel_speed[j], table.rel_speed[j + 1],
                      table.ego_speed[k], table.ego_speed[k + 1]], axis=1)
    nb, lb = period_boxes(boxes, action, p)
    end = s.end[ok]
    escapes = np.zeros(len(end), bool)
    for q in range(3):
        escapes |= (end[:, q] < nb[:, 2 * q]) | (end[:, q] > nb[:, 2 * q + 1])
    assert int(escapes.sum()) == 0
    assert int((s.lmin[ok] < lb).sum()) == 0
    # the bounds are not vacuous: the samples come close to them on every side
    for q in range(3):
        assert (end[:, q] - nb[:, 2 * q]).min() < 0.01
        assert (nb[:, 2 * q + 1] - end[:, q]).min() < 0.01
    assert (s.lmin[ok] - lb).min() < 0.05


def test_lag_closed_form_matches_brute_force():
    rng = np.random.default_rng(0)
    tau, umin, umax = 0.1, -5.3, 3.5
    e0 = rng.uniform(0, 35, 400)
    v = np.concatenate([rng.uniform(0, 35, 200), e0[200:] + rng.uniform(-1, 1, 200)]).clip(0)
    e_end, dist = ego_step(e0, v, 0.05, tau, umin, umax)
    e, x = e0.copy(), np.zeros_like(e0)
    h = 1e-6
    for _ in range(50_000):
        a = np.clip((v - e) / tau, umin, umax)
        x += e * h + 0.5 * a * h * h
        e = e + a * h
    assert np.abs(e - e_end).max() < 1e-4
    assert np.abs(x - dist).max() < 1e-5
    # certify_flow's G and its integral are the same motion in (w = v - e) form
    for q in range(400):
        assert abs(e0[q] + ego_delta(0.05, v[q] - e0[q], tau, umin, umax) - e_end[q]) < 1e-9
        assert abs(e0[q] * 0.05 + ego_delta_integral(0.05, v[q] - e0[q], tau, umin, umax) - dist[q]) < 1e-9


def test_lead_step_stops_at_zero():
    L, d = np.array([1.0, 1.0, 0.0, -0.5]), np.array([-10.0, 2.0, -3.0, 20.0])
    nxt, dist = lead_step(L, d, 0.5)
    assert np.allclose(nxt, [0.0, 2.0, 0.0, 9.5])
    assert np.allclose(dist, [0.05, 0.75, 0.0, 9.5 ** 2 / 40.0])


def test_numba_fs_is_the_controller(loop):
    _, cfg, p = loop
    rng = np.random.default_rng(5)
    g, r, e = rng.uniform(-5, 200, 20000), rng.uniform(-25, 20, 20000), rng.uniform(0, 40, 20000)
    ref = follower_stopper(g, r, e, cfg.controller)[0]
    mine = np.array([fs_command(a, b, c, p) for a, b, c in zip(g, r, e)])
    assert np.array_equal(ref, mine)


def test_fs_monotone_in_gap_lead_speed_and_ego(loop):
    """The corner rule's premise, on the real controller: non-decreasing in gap and lead speed L,
    non-increasing in ego speed (coordinates gap, L = ego + rel, ego), across region switches."""
    _, cfg, _ = loop
    rng = np.random.default_rng(6)
    n = 200_000
    g, L, e = rng.uniform(0, 120, n), rng.uniform(-10, 45, n), rng.uniform(0, 35, n)
    base = follower_stopper(g, L - e, e, cfg.controller)[0]
    step = rng.exponential(0.5, n)
    up_g = follower_stopper(g + step, L - e, e, cfg.controller)[0]
    up_L = follower_stopper(g, L + step - e, e, cfg.controller)[0]
    up_e = follower_stopper(g, L - (e + step), e + step, cfg.controller)[0]
    tol = 1e-9
    assert (up_g >= base - tol).all()
    assert (up_L >= base - tol).all()
    assert (up_e <= base + tol).all()
