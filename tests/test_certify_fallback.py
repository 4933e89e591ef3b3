"""F (the fallback for ever) against exact simulation: the bound B never exceeds the true min of l."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.controller import fallback_brake
from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import config_of_table
from offline_reach.certify.fallback import fallback_bound
from offline_reach.certify.params import CertifyParams, pack
from offline_reach.certify.sim import ego_step, lead_step


@pytest.fixture(scope="module", params=["paper", "original_distance"])
def setup(request):
    table = SafetyTable.load(resolve_table(request.param))
    cfg = config_of_table(table)
    cp = CertifyParams.from_config(cfg)
    p = pack(cfg, cp)
    return cfg, cp, p, fallback_bound(p, 60.0, 37.0, step=cp.lattice, substeps=cp.substeps)


def _fallback_forever(cfg, cp, g, L, e, rng, lead: str, horizon_s: float = 14.0):
    """min over time of l under the fallback, the ego speed read as late as allowed, noise at +bound."""
    T, sub = cp.T, 10
    dt = T / sub
    lag = int(round(cp.latency_ego_s / dt))
    fb = cfg.fallback()
    v_tau, umin, umax = cfg.vehicle.tau, cfg.vehicle.u_min, cfg.vehicle.u_max
    dmin, dmax = cfg.disturbance.d_min, cfg.disturbance.d_max
    h = cfg.criterion.h
    n = g.size
    # before t = 0 the ego braked as hard as it can: the stale reading is the highest possible
    hist = [e - umin * (lag - q) * dt for q in range(lag + 1)]
    lmin = g - h * e
    d = np.full(n, dmin)
    rate = rng.uniform(0.2, 3.0, n)
    for step in range(int(horizon_s / dt)):
        if step % sub == 0:
            stale = hist[-(lag + 1)]
            me = np.maximum(stale + cp.e_ego, 0.0)
            v = fallback_brake(g, L - e, me, fb)[0]
        if lead == "random":
            flip = rng.random(n) < rate * dt
            d = np.where(flip, np.where(d == dmin, dmax, dmin), d)
        L, dl = lead_step(L, d, dt)
        e, de = ego_step(e, v, dt, v_tau, umin, umax)
        g = g + dl - de
        hist.append(e)
        hist.pop(0)
        np.minimum(lmin, g - h * e, out=lmin)
    return lmin


@pytest.mark.parametrize("lead", ["dmin", "random"])
def test_bound_below_true_minimum(setup, lead):
    cfg, cp, p, fbb = setup
    rng = np.random.default_rng(21 if lead == "dmin" else 22)
    n = 20_000
    e = rng.uniform(0, 35, n)
    L = np.clip(e + rng.uniform(-20, 15, n), 0, None)
    g = rng.uniform(0, 160, n)
    B = fbb.lower(g, L, e)
    lmin = _fallback_forever(cfg, cp, g, L, e, rng, lead)
    assert int((lmin < B - 1e-9).sum()) == 0
    if lead == "dmin":
        # against the worst lead (constant d_min) the bound is tight up to the lattice and the envelope
        finite = np.isfinite(B)
        assert finite.mean() > 0.99
        assert np.median(lmin[finite] - B[finite]) < 1.5


def test_f_is_monotone_and_fails_without_braking(setup):
    cfg, cp, p, fbb = setup
    g, L, e = 50.0, 10.0, 20.0
    b = fbb.lower(np.array([g, g + 1, g, g]), np.array([L, L, L + 1, L]), np.array([e, e, e, e + 1]))
    assert b[1] >= b[0] and b[2] >= b[0] and b[3] <= b[0]
    # a fallback that cannot brake through a stale ego reading proves nothing: its command sits
    # decel * (tau + hold_s) below the reading, so an ego reading older than tau + hold_s may lie
    # above the held command's reach (with the velocity loop's tau = 1.0 s: older than 1.05 s)
    weak = p.copy()
    from offline_reach.certify.flow import P_LAT_E
    weak[P_LAT_E] = cfg.vehicle.tau + cfg.guard.fallback_hold_s + 0.15
    assert np.isneginf(fallback_bound(weak, 30.0, 20.0).m).all()


def test_point_bound_is_the_lattice_bound_without_its_rounding() -> None:
    # The closed-loop check's exit test falls back on the exact-state bound where the lattice's
    # rounding (lead down, ego up) reads a state of F as outside: found in 10^5 RAV4 runs, B read
    # 0.58 -> -0.14 -> 0.64 over three fallback periods (B itself only grows under the fallback).
    from offline_reach.certify.core import certify
    from offline_reach.certify.fallback import curvature, lookup, point_bound

    res = certify("toyota_rav4_tss2")
    K = curvature(res.p)
    fb = res.fb
    for L, e in ((16.5, 21.25), (10.0, 12.0), (0.0, 5.0), (30.0, 30.0)):      # on the lattice: equal
        i, j = int(round(L / fb.step)), int(round(e / fb.step))
        assert point_bound(3.0, L, e, res.p, K) == pytest.approx(3.0 + fb.m[i, j], abs=1e-12)
    g, r, e = 41.2299, -4.5088, 21.1290                                   # the state of that run
    assert lookup(g, r + e, e, fb.m, fb.L0, fb.e0, fb.step) < 0.0 <= point_bound(g, r + e, e, res.p, K)
    # and never above the lattice bound's value at a lattice point that dominates the state
    rng = np.random.default_rng(0)
    for _ in range(200):
        L, e = rng.uniform(0, 40), rng.uniform(0, 35)
        up = point_bound(0.0, np.floor(L / fb.step) * fb.step, np.ceil(e / fb.step) * fb.step, res.p, K)
        assert point_bound(0.0, L, e, res.p, K) >= up - 1e-9        # B monotone: the rounded point is worse
