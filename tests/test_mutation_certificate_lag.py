"""The certificate behind the actuator, rule by rule, so a wrong line fails a test (benchmarks/mutation).

Plain-Python calls with hand-made models, lattices and records (fs_ecu/model/lag_fallback_bound.py,
lag_certified_rule.py, lag_certificate.py): the actuator's envelope against its own derivative, the
bound's refusals, monotonicity and first step, the lattice's rounding directions, the decision's
branches and the record's decoding. tests/test_certify_lagged.py checks the same rules against the
offline solver on a 4-D table (too slow to run per mutant).
"""

from __future__ import annotations

import base64
import math
import zlib

import numpy as np
import pytest

from fs_ecu.model.certificate import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, CertificateError
from fs_ecu.model.certified_rule import motion_box
from fs_ecu.model.fallback_bound import lead_gain
from fs_ecu.model.lag_certificate import LagCertificate, decode_lag_lattice, is_lag_record
from fs_ecu.model.lag_certified_rule import (LagDecisionData, fs_request_bound, lag_candidate, lag_decide,
                                             lookahead_box)
from fs_ecu.model.lag_fallback_bound import (NO_LAG_F, LagLattice, accel_upper, lag_fallback_model, lag_lookup,
                                             lag_point_bound, lag_terms, m_from_terms, max_steps_for, speed_upper,
                                             travel_upper)

INF = math.inf
# tau, u_min, u_max, d_min, T, latency_ego_s, e_ego, fb_offset, h, tau_lo, tau_hi, theta
FM = lag_fallback_model(0.5, -3.0, 1.5, -3.5, 0.05, 0.06, 0.01, 1.0, 1.0, 0.1, 0.4, 0.1)


def _d(f: LagLattice = NO_LAG_F, **kw: float) -> LagDecisionData:
    base = dict(u_min=-3.0, u_max=1.5, d_min=-3.5, d_max=3.5, lat_r=0.15, lat_e=0.06, n_g=0.04, n_r=0.025,
                n_e=0.01, T=0.05, tau_lo=0.1, tau_hi=0.4, theta=0.1, tau=0.5)
    base.update(kw)
    return LagDecisionData(**base, f=f)


# --------------------------------------------------------------------------- the model
def test_the_model_bounds_the_fallbacks_request() -> None:
    fm = lag_fallback_model(1, -3, 2, -4, 0.05, 0.06, 0.01, 1.0, 2, 0.1, 0.4, 0.2, dt=0.02)
    # q = (3 * 0.11 + 0.01 - 1.0) / 1 = -0.66: above u_min, kept
    assert fm.q_fb == pytest.approx(-0.66) and fm.s0 == pytest.approx(0.66)
    assert (fm.tau, fm.u_min, fm.u_max, fm.d_min, fm.h, fm.tau_lo, fm.tau_hi, fm.theta, fm.dt) == \
        (1.0, -3.0, 2.0, -4.0, 2.0, 0.1, 0.4, 0.2, 0.02)
    assert all(type(v) is float for v in fm)
    assert FM.q_fb == pytest.approx(-1.32) and FM.s0 == pytest.approx(0.66) and FM.dt == 0.01
    # a large offset asks for more than full braking: the request is u_min
    big = lag_fallback_model(0.5, -3.0, 1.5, -3.5, 0.05, 0.06, 0.01, 5.0, 1.0, 0.1, 0.4, 0.1)
    assert big.q_fb == -3.0 and big.s0 == 1.5 and big.dt == 0.01


@pytest.mark.parametrize("a0,target,tau", [(1.0, -2.0, 0.4), (-2.5, 1.0, 0.1), (-1.0, -3.0, 0.4)])
def test_the_envelope_is_the_first_order_lag_with_the_worse_time_constant(a0: float, target: float,
                                                                        tau: float) -> None:
    """Above the target it decays at the slowest lag (tau_hi), below it rises at the fastest (tau_lo);
    speed_upper integrates accel_upper and travel_upper integrates speed_upper."""
    e0, eps = 7.0, 1e-5
    assert accel_upper(a0, target, 0.0, 0.1, 0.4) == a0
    assert speed_upper(e0, a0, target, 0.0, 0.1, 0.4) == e0
    assert travel_upper(e0, a0, target, 0.0, 0.1, 0.4) == 0.0
    for t in (0.05, 0.3, 1.7):
        a = accel_upper(a0, target, t, 0.1, 0.4)
        da = (accel_upper(a0, target, t + eps, 0.1, 0.4) - accel_upper(a0, target, t - eps, 0.1, 0.4)) / (2 * eps)
        assert da == pytest.approx((target - a) / tau, rel=1e-5)
        de = (speed_upper(e0, a0, target, t + eps, 0.1, 0.4) - speed_upper(e0, a0, target, t - eps, 0.1, 0.4)) / (2 * eps)
        assert de == pytest.approx(a, rel=1e-5, abs=1e-7)
        dx = (travel_upper(e0, a0, target, t + eps, 0.1, 0.4) - travel_upper(e0, a0, target, t - eps, 0.1, 0.4)) / (2 * eps)
        assert dx == pytest.approx(speed_upper(e0, a0, target, t, 0.1, 0.4), rel=1e-6)
    assert accel_upper(a0, target, 50.0, 0.1, 0.4) == pytest.approx(target)


def test_the_braking_phase_lasts_at_most_max_steps() -> None:
    # (10 + 1 * 0.4 + 1.5 * 0.1) / 1.32 + 0.1 + 0.8 + 1 = 9.8924 s: 990 steps of 0.01 s, plus 10
    assert max_steps_for(10.0, 1.0, FM) == 1000
    assert max_steps_for(10.0, -2.0, FM) == max_steps_for(10.0, 0.0, FM) == 969   # (10 + 0.15)/1.32 + 1.9 = 9.589 s
    assert max_steps_for(10.0, 1.0, FM._replace(q_fb=0.0)) == 1
    for ego, a0 in ((0.0, -3.0), (10.0, 1.5), (35.0, 1.5)):
        assert lag_terms(ego, a0, FM, max_steps_for(ego, a0, FM))[2] > 0      # the phase ends in time


# --------------------------------------------------------------------------- the bound
def test_no_bound_without_braking_or_a_state() -> None:
    for args in ((5.0, 0.0, FM._replace(q_fb=0.0)), (5.0, 0.0, FM._replace(q_fb=0.5)), (-0.1, 0.0, FM),
                 (math.nan, 0.0, FM), (5.0, math.nan, FM)):
        assert lag_terms(*args, 50)[2] == 0
    assert lag_terms(0.0, 0.0, FM, 50)[2] > 0
    # too few steps for the phase to end: negative, no proof
    ts, cs, n = lag_terms(20.0, 0.0, FM, 30)
    assert n == -30 and m_from_terms(10.0, ts, cs, n, FM.d_min) == -INF
    assert lag_terms(5.0, 0.0, FM, 0)[2] == 0


def test_the_acceleration_is_clipped_to_the_cars_range() -> None:
    for out, inside in ((4.0, FM.u_max), (-9.0, FM.u_min)):
        ts, cs, n = lag_terms(8.0, out, FM, 2000)
        ts2, cs2, n2 = lag_terms(8.0, inside, FM, 2000)
        assert n == n2 and np.array_equal(ts[:n], ts2[:n]) and np.array_equal(cs[:n], cs2[:n])


def test_the_terms_end_where_the_speed_read_is_below_s0() -> None:
    for e0, a0 in ((8.0, 1.0), (3.0, -3.0), (0.5, 1.5)):
        ts, cs, n = lag_terms(e0, a0, FM, 5000)
        assert n > 0
        assert list(ts[:n]) == [i * FM.dt for i in range(n)]
        ends = [t + FM.dt >= FM.theta and speed_upper(e0, a0, FM.q_fb, t + FM.dt - FM.theta, 0.1, 0.4) < FM.s0
                for t in ts[:n]]
        assert ends[-1] and not any(ends[:-1])


def test_the_phase_ends_at_the_dead_time_when_the_speed_read_is_below_s0() -> None:
    # the speed read one dead time back is e0 itself at t1 = theta (theta one or two steps)
    one, two = FM._replace(theta=0.01), FM._replace(theta=0.02)
    assert lag_terms(0.2, 0.0, one, 5000)[2] == 1 and lag_terms(0.2, 0.0, two, 5000)[2] == 2
    assert lag_terms(one.s0, 0.0, one, 5000)[2] > 1          # at s0 itself it has not ended


def _first_step(e0: float, a0: float, fm=FM) -> float:
    """The first step's term from module doc items 2 and 3 (t in [0, dt], before the dead time)."""
    dt, q = fm.dt, fm.q_fb
    a_top = max(a0, accel_upper(a0, q, dt, fm.tau_lo, fm.tau_hi))
    e_max = max(e0 + dt * max(a_top, 0.0), 0.0)
    s_hat = fm.s0 + fm.theta * max(fm.u_max, 0.0)       # any acceleration in the window before time 0
    e1 = min(e_max, s_hat)
    S = e1 + fm.tau_hi * max(a_top, 0.0)
    Sp = max(S, s_hat)
    D = max(Sp / fm.s0, 1.0) * fm.tau * (e1 + fm.tau_hi * (a_top - fm.u_min)) + fm.theta * Sp
    return max(dt * e_max + fm.h * e_max, dt * e_max + D + fm.h * S)


def _terms_doc(e0: float, a0: float, fm, n: int) -> list[float]:
    """The first n terms from module doc items 2 and 3, step by step: the braking envelope's ends at
    their worse side, the final stop's window [t1 - theta, t1] bounded by u_max before time 0 and by
    the envelope's acceleration after it."""
    dt, q = fm.dt, fm.q_fb
    up = lambda t: accel_upper(a0, q, t, fm.tau_lo, fm.tau_hi)             # noqa: E731
    sp = lambda t: speed_upper(e0, a0, q, t, fm.tau_lo, fm.tau_hi)         # noqa: E731
    x, out = 0.0, []
    for i in range(n):
        t0 = i * dt
        a_top = max(up(t0), up(t0 + dt)) if i else max(a0, up(dt))
        e_max = max((sp(t0) if i else e0) + dt * max(a_top, 0.0), 0.0)
        x += dt * e_max
        a_win = fm.u_max if t0 < fm.theta else max(up(t0 - fm.theta), a_top)
        s_hat = fm.s0 + fm.theta * max(a_win, 0.0)
        e1 = min(e_max, s_hat)
        S = e1 + fm.tau_hi * max(a_top, 0.0)
        Sp = max(S, s_hat)
        D = max(Sp / fm.s0, 1.0) * fm.tau * (e1 + fm.tau_hi * (a_top - fm.u_min)) + fm.theta * Sp
        out.append(max(x + fm.h * e_max, x + D + fm.h * S))
    return out


@pytest.mark.parametrize("fm", [FM, lag_fallback_model(0.5, -3.0, 1.5, -3.5, 0.05, 0.06, 0.01, 5.0, 1.0, 0.1, 0.4,
                                                       0.1),
                                FM._replace(theta=0.035)], ids=["offset1", "full-braking", "theta"])
@pytest.mark.parametrize("e0,a0", [(8.0, 1.0), (3.0, -3.0), (1.0, 1.5)])
def test_every_term_is_the_documented_one(fm, e0: float, a0: float) -> None:
    ts, cs, n = lag_terms(e0, a0, fm, 5000)
    assert n > 5
    assert list(cs[:n]) == pytest.approx(_terms_doc(e0, a0, fm, n), rel=1e-9)


@pytest.mark.parametrize("e0,a0", [(8.0, 1.0), (8.0, -2.0), (0.2, -3.0), (0.0, 1.5), (0.6, 0.5)])
def test_the_first_term_is_the_worse_of_braking_and_the_final_stop(e0: float, a0: float) -> None:
    ts, cs, n = lag_terms(e0, a0, FM, 5000)
    assert cs[0] == pytest.approx(_first_step(e0, a0), rel=1e-12)
    fm = FM._replace(h=0.0, theta=0.0)
    assert lag_terms(e0, a0, fm, 5000)[1][0] == pytest.approx(_first_step(e0, a0, fm), rel=1e-12)


def test_the_lower_bound_is_monotone_and_below_the_first_instant() -> None:
    """B = g0 + m: +1 per metre of gap, non-decreasing in the lead's speed, non-increasing in the ego's
    speed and acceleration; and never above l(0) = g0 - h e0."""
    for ego in (0.0, 3.0, 12.0):
        for a0 in (-3.0, 0.0, 1.5):
            for lead in (0.0, 5.0, 15.0):
                b = lag_point_bound(30.0, lead, ego, a0, FM)
                assert lag_point_bound(31.0, lead, ego, a0, FM) == pytest.approx(b + 1.0)
                assert lag_point_bound(30.0, lead + 2.0, ego, a0, FM) >= b
                assert lag_point_bound(30.0, lead, ego + 1.0, a0, FM) <= b
                assert lag_point_bound(30.0, lead, ego, a0 + 0.5, FM) <= b
                assert b <= 30.0 - FM.h * ego
    assert lag_point_bound(30.0, 5.0, 10.0, 0.0, FM) < lag_point_bound(30.0, 15.0, 10.0, 0.0, FM)
    assert lag_point_bound(30.0, 5.0, 10.0, 0.0, FM) > lag_point_bound(30.0, 5.0, 12.0, 0.0, FM)
    assert lag_point_bound(30.0, 5.0, 10.0, -2.0, FM) > lag_point_bound(30.0, 5.0, 10.0, 1.5, FM)


def test_the_point_bound_refuses_negative_speeds_and_reads_its_terms() -> None:
    assert lag_point_bound(30.0, 5.0, -0.01, 0.0, FM) == -INF
    assert lag_point_bound(30.0, -0.01, 5.0, 0.0, FM) == -INF
    assert lag_point_bound(30.0, 0.0, 0.0, 0.0, FM) > -INF
    ts, cs, n = lag_terms(9.0, 0.5, FM, max_steps_for(9.0, 0.5, FM))
    assert lag_point_bound(40.0, 7.0, 9.0, 0.5, FM) == 40.0 + m_from_terms(7.0, ts, cs, n, FM.d_min)


def test_m_is_the_smallest_term_over_the_first_n() -> None:
    ts = np.array([0.0, 1.0, 2.0, 3.0])
    cs = np.array([1.0, 12.0, 20.0, 100.0])
    # lead 10 m/s braking at 2 m/s^2 covers 0, 9, 16 m: terms -1, -3, -4 (the fourth is past n)
    assert m_from_terms(10.0, ts, cs, 3, -2.0) == pytest.approx(-4.0)
    assert m_from_terms(10.0, ts, cs, 2, -2.0) == pytest.approx(-3.0)
    assert m_from_terms(10.0, ts, cs, 1, -2.0) == pytest.approx(-1.0)
    assert m_from_terms(10.0, ts, cs, 0, -2.0) == -INF
    assert m_from_terms(10.0, ts, cs, -2, -2.0) == -INF
    assert m_from_terms(10.0, ts, np.array([5.0, 0.0, 0.0, 0.0]), 2, -2.0) == pytest.approx(-5.0)
    assert lead_gain(10.0, 2.0, -2.0) == 16.0


# --------------------------------------------------------------------------- the lattice
def _lat(**kw) -> LagLattice:
    """m = 100 i - 10 j - k over 4 lead x 3 ego x 2 accel: B's monotonicity, every cell its own value."""
    n_l, n_e, n_a = 4, 3, 3
    m = [100.0 * i - 10.0 * j - k for i in range(n_l) for j in range(n_e) for k in range(n_a)]
    base = dict(m=m, n_lead=n_l, n_ego=n_e, n_acc=n_a, L0=0.0, e0=0.0, a0=-3.0, step=2.0, a_step=1.5)
    base.update(kw)
    return LagLattice(**base)


@pytest.mark.parametrize("lead,ego,acc,value", [
    (3.0, 1.0, -2.0, 100 - 10 - 1),      # lead down, ego and accel up
    (4.0, 2.0, -3.0, 200 - 10),          # on the lattice: the point itself
    (0.0, 0.0, -1.5, 0 - 0 - 1),
    (-1.0, -1.0, -4.0, 0.0),             # below the lattice: lead 0 m/s, ego and accel rounded up to the first
    (99.0, 0.5, -3.0, 300 - 10),         # a lead beyond the lattice reads its last (B non-decreasing in it)
    (5.9, 4.0, -1.5, 200 - 20 - 1),      # ego on the last row
    (9.0, 0.5, -3.0, 300 - 10),          # a lead 1.5 steps beyond the last
    (3.0, -5.0, -6.0, 100),              # far below the ego and accel axes: their first row
])
def test_the_lower_lookup_rounds_towards_the_worse_state(lead: float, ego: float, acc: float, value: float) -> None:
    assert lag_lookup(7.0, lead, ego, acc, _lat(), False) == 7.0 + value
    assert lag_lookup(7.0, lead, ego, acc, _lat(m=np.array(_lat().m)), False) == 7.0 + value


def test_the_lower_lookup_refuses_what_the_lattice_does_not_reach() -> None:
    lat = _lat()
    for args in ((3.0, 4.1, -2.0), (3.0, 1.0, 0.1), (math.nan, 1.0, -2.0), (3.0, math.nan, -2.0),
                 (3.0, 1.0, math.nan)):
        assert lag_lookup(7.0, *args, lat, False) == -INF
    assert lag_lookup(math.nan, 3.0, 1.0, -2.0, lat, False) == -INF
    assert lag_lookup(7.0, 0.3, 1.0, -2.0, _lat(L0=0.5), False) == -INF     # below a lattice not from 0
    assert lag_lookup(7.0, 2.5, 1.0, -2.0, _lat(L0=0.5), False) == 7.0 + 100 - 10 - 1
    assert lag_lookup(7.0, 0.5, 1.0, -2.0, _lat(L0=0.5), False) == 7.0 - 10 - 1      # on the first lead
    assert lag_lookup(7.0, 1.0, 1.0, -2.0, _lat(L0=0.5), False) == 7.0 - 10 - 1
    assert lag_lookup(7.0, 3.0, 1.5, -2.0, _lat(e0=1.0), False) == 7.0 + 100 - 10 - 1   # ego 0.25 steps up
    assert lag_lookup(7.0, 3.0, 1.5, -2.0, _lat(e0=1.0), True) == 7.0 + 200
    for upper in (False, True):
        assert lag_lookup(7.0, 3.0, 1.0, -2.0, NO_LAG_F, upper) == -INF
        assert lag_lookup(7.0, 3.0, 1.0, -2.0, _lat(step=INF), upper) == -INF


@pytest.mark.parametrize("lead,ego,acc,value", [
    (3.0, 1.0, -2.0, 200 - 0 - 0),       # lead up, ego and accel down
    (4.0, 2.0, -3.0, 200 - 10),
    (-1.0, -1.0, -4.0, 0.0),
    (2.0, 99.0, 99.0, 100 - 20 - 2),     # beyond the last ego and accel: read there (a smaller B)
    (2.0, 7.0, 2.25, 100 - 20 - 2),      # 1.5 steps beyond
    (2.0, 7.0, -3.0, 100 - 20),
    (2.0, 1.0, 2.25, 100 - 2),
    (2.0, 1.0, -1.5, 100 - 1),           # on an accel point
    (6.0, 3.9, -0.1, 300 - 10 - 1),
    (-5.0, -5.0, -6.0, 0.0),             # far below every axis: the first
])
def test_the_upper_lookup_rounds_towards_the_better_state(lead: float, ego: float, acc: float, value: float) -> None:
    assert lag_lookup(7.0, lead, ego, acc, _lat(), True) == 7.0 + value


def test_the_upper_lookup_is_inf_where_the_lattice_has_no_estimate() -> None:
    assert lag_lookup(7.0, 6.1, 1.0, -2.0, _lat(), True) == INF
    m = list(_lat().m)
    m[(2 * 3 + 0) * 3 + 0] = -INF
    assert lag_lookup(7.0, 3.0, 1.0, -2.0, _lat(m=m), True) == INF
    assert lag_lookup(7.0, 3.0, 1.0, -2.0, _lat(m=m), False) == 7.0 + 100 - 10 - 1


# --------------------------------------------------------------------------- the decision
def test_the_candidate_is_the_motion_box_at_the_actuator() -> None:
    d = _d()
    box = lag_candidate(30.0, -2.0, 10.0, 0.5, d)
    assert box[:6] == motion_box(30.0, -2.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15 + 0.1, 0.06 + 0.1, 0.04, 0.025, 0.01)
    assert box[6] == accel_upper(0.5, 1.5, 0.16, 0.1, 0.4)
    assert 0.5 < box[6] < 1.5
    # none known (NaN) or above u_max: u_max, and it stays there
    assert lag_candidate(30.0, -2.0, 10.0, math.nan, d)[6] == 1.5
    assert lag_candidate(30.0, -2.0, 10.0, 9.0, d)[6] == 1.5
    assert lag_candidate(30.0, -2.0, 10.0, 1.5, d)[6] == 1.5


def test_the_fs_request_is_the_velocity_law_on_the_slowest_speed_read() -> None:
    d = _d()
    # the speed read: 10 - 0.01 - 3 * 0.11 = 9.66 m/s
    assert fs_request_bound(10.0, 10.0, d) == pytest.approx((10.0 - 9.66) / 0.5)
    assert fs_request_bound(9.0, 10.0, d) == pytest.approx((9.0 - 9.66) / 0.5)
    assert fs_request_bound(20.0, 10.0, d) == 1.5
    assert fs_request_bound(0.0, 10.0, d) == -3.0
    assert fs_request_bound(0.4, 0.1, d) == pytest.approx(0.8)      # the speed read is at least 0
    assert fs_request_bound(1.0, 1.0, d) == pytest.approx((1.0 - 0.66) / 0.5)
    for v in (math.nan, INF, -INF, 1e12, -1e12, 2e12, -2e12):
        assert fs_request_bound(v, 10.0, d) == 1.5
    assert fs_request_bound(-0.99e12, 10.0, d) == -3.0
    # the refusal, not the law, at 1e12 and above: the law would give less there from a speed near it
    assert fs_request_bound(1e12 - 1.0, 1e12 - 1.2, d) == pytest.approx((0.2 + 0.34) / 0.5, rel=1e-3)
    assert fs_request_bound(1e12, 1e12 - 0.1, d) == 1.5
    assert fs_request_bound(1e12 + 0.5, 1e12 + 0.3, d) == 1.5


def test_the_lookahead_is_one_period_from_the_worst_corner() -> None:
    d = _d()
    a_t = accel_upper(0.5, 1.0, 0.05, 0.1, 0.4)
    assert a_t > 0.5
    g, L, e, a = lookahead_box(30.0, 8.0, 10.0, 0.5, 1.0, d)
    assert (g, L, e, a) == pytest.approx((30.0 - 0.05 * (10.0 + 0.05 * a_t), 8.0 - 3.5 * 0.05,
                                          10.0 + 0.05 * a_t, a_t))
    # braking: the acceleration decays from a_hi, its largest is a_hi itself
    assert lookahead_box(30.0, 8.0, 10.0, 1.0, -3.0, d) == pytest.approx((30.0 - 0.05 * 10.05, 7.825, 10.05, 1.0))
    # a negative acceleration restarts from 0 (a stop and pull-away); the lead stops at 0
    assert lookahead_box(30.0, 0.1, 10.0, -2.0, -3.0, d) == (30.0 - 0.05 * 10.0, 0.0, 10.0, 0.0)
    assert lookahead_box(30.0, 0.6, 10.0, -2.0, -3.0, d)[1] == pytest.approx(0.6 - 0.175)


def _flat_lattice(m0: float, step: float = 2.0, lead_w: float = 0.05) -> LagLattice:
    """B = gap + m0 - 2 ego + lead_w lead - accel (m/s, m/s^2) on the lattice's points, over a lattice
    wide enough for the states below (accel every 0.25 m/s^2 from u_min to u_max)."""
    n_l = n_e = int(round(40.0 / step)) + 1
    n_a = 19
    m = [m0 - 2.0 * step * j - 0.25 * k + lead_w * step * i
         for i in range(n_l) for j in range(n_e) for k in range(n_a)]
    return LagLattice(m, n_l, n_e, n_a, 0.0, 0.0, -3.0, step, 0.25)


def _gap_where(pred, lo: float = -50.0, hi: float = 200.0) -> float:
    """The smallest measured gap at which pred(mg) holds (pred monotone in mg), to 1e-9 m."""
    assert pred(hi) and not pred(lo)
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if pred(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("v_fs,a_meas,mr,lat", [(12.0, 0.3, -1.0, _flat_lattice(-10.0)),
                                                (math.nan, math.nan, -1.0, _flat_lattice(-10.0)),
                                                (5.0, -1.0, -1.0, _flat_lattice(-10.0)),
                                                (5.0, -1.0, -7.9, _flat_lattice(-10.0, 0.25, 8.0)),
                                                (5.0, -1.0, -12.0, _flat_lattice(-10.0, 0.25, 8.0))])
def test_the_decision_follows_the_box_and_its_lookahead(v_fs: float, a_meas: float, mr: float, lat) -> None:
    d = _d(f=lat)
    me = 10.0

    def corners(mg: float):
        g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi = lag_candidate(mg, mr, me, a_meas, d)
        L_lo = max(r_lo + e_lo, 0.0)
        ahead = lookahead_box(g_lo, L_lo, e_hi, a_hi, fs_request_bound(v_fs, me, d), d)
        return (lag_lookup(*ahead, d.f, False), lag_lookup(g_lo, L_lo, e_hi, a_hi, d.f, False),
                lag_lookup(g_hi, r_hi + e_hi, e_lo, d.u_min, d.f, True))

    g_fs = _gap_where(lambda mg: corners(mg)[0] >= 0.0)
    g_fb = _gap_where(lambda mg: corners(mg)[1] >= 0.0)
    g_known = _gap_where(lambda mg: corners(mg)[2] >= 0.0)
    assert g_known < g_fb < g_fs
    for known in (False, True):
        assert lag_decide(g_fs + 1e-6, mr, me, a_meas, v_fs, known, d) == DECIDE_FS
        assert lag_decide(g_fs - 1e-6, mr, me, a_meas, v_fs, known, d) == DECIDE_FB
        assert lag_decide(g_fb + 1e-6, mr, me, a_meas, v_fs, known, d) == DECIDE_FB
    assert lag_decide(g_fb - 1e-6, mr, me, a_meas, v_fs, False, d) == DECIDE_OUTSIDE
    assert lag_decide(g_fb - 1e-6, mr, me, a_meas, v_fs, True, d) == DECIDE_FB
    assert lag_decide(g_known + 1e-6, mr, me, a_meas, v_fs, True, d) == DECIDE_FB
    assert lag_decide(g_known - 1e-6, mr, me, a_meas, v_fs, True, d) == DECIDE_OUTSIDE


def test_a_larger_command_or_acceleration_needs_a_larger_gap() -> None:
    d = _d(f=_flat_lattice(-10.0))
    gap = {}
    for v, a in ((5.0, -1.0), (12.0, -1.0), (5.0, 1.0)):
        gap[v, a] = _gap_where(lambda mg: lag_decide(mg, -1.0, 10.0, a, v, False, d) == DECIDE_FS)
    assert gap[5.0, -1.0] < gap[12.0, -1.0] and gap[5.0, -1.0] < gap[5.0, 1.0]
    # a lead closing faster needs more, a faster ego more
    g0 = _gap_where(lambda mg: lag_decide(mg, -1.0, 10.0, 0.0, 5.0, False, d) != DECIDE_OUTSIDE)
    assert g0 < _gap_where(lambda mg: lag_decide(mg, -3.0, 10.0, 0.0, 5.0, False, d) != DECIDE_OUTSIDE)
    assert g0 < _gap_where(lambda mg: lag_decide(mg, -1.0, 12.0, 0.0, 5.0, False, d) != DECIDE_OUTSIDE)


def _exact_zero(f, mg: float) -> float:
    """A measured gap next to mg at which f(mg) is exactly 0.0 (f: gap + a constant, rounded)."""
    for _ in range(3):
        mg = mg - f(mg)
    x = mg
    for _ in range(200):
        if f(x) == 0.0:
            return x
        x = math.nextafter(x, INF if f(x) < 0.0 else -INF)
    raise AssertionError("no measured gap reads exactly 0")


def test_a_bound_of_exactly_zero_is_enough() -> None:
    """B >= 0 proves the state in F, B = 0 included (each of the three reads)."""
    d = _d(f=_flat_lattice(-10.0))
    mr, me, a, v = -1.0, 10.0, -1.0, 5.0

    def box(mg: float):
        g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, a_hi = lag_candidate(mg, mr, me, a, d)
        L_lo = max(r_lo + e_lo, 0.0)
        return g_lo, g_hi, r_hi, e_lo, e_hi, a_hi, L_lo, lookahead_box(g_lo, L_lo, e_hi, a_hi,
                                                                      fs_request_bound(v, me, d), d)

    fs = _exact_zero(lambda mg: lag_lookup(*box(mg)[7], d.f, False), 50.0)
    assert lag_decide(fs, mr, me, a, v, False, d) == DECIDE_FS
    fb = _exact_zero(lambda mg: (lambda b: lag_lookup(b[0], b[6], b[4], b[5], d.f, False))(box(mg)), 40.0)
    assert lag_decide(fb, mr, me, a, v, False, d) == DECIDE_FB
    kn = _exact_zero(lambda mg: (lambda b: lag_lookup(b[1], b[2] + b[4], b[3], d.u_min, d.f, True))(box(mg)), 20.0)
    assert lag_decide(kn, mr, me, a, v, True, d) == DECIDE_FB
    assert lag_decide(kn, mr, me, a, v, False, d) == DECIDE_OUTSIDE


@pytest.mark.parametrize("bad", [math.nan, INF, -INF, 1e12, -1e12])
def test_a_non_finite_measurement_is_outside(bad: float) -> None:
    d = _d(f=_flat_lattice(1000.0))        # every finite state would be FS
    assert lag_decide(30.0, -1.0, 10.0, 0.0, 5.0, True, d) == DECIDE_FS
    for args in ((bad, -1.0, 10.0), (30.0, bad, 10.0), (30.0, -1.0, bad)):
        assert lag_decide(*args, 0.0, 5.0, True, d) == DECIDE_OUTSIDE
    # a lead beyond the lattice: the estimate from above is +inf, so only the refusal says OUTSIDE
    assert lag_decide(0.0, 100.0, 10.0, 0.0, 5.0, True, _d(f=_flat_lattice(-1000.0))) == DECIDE_FB
    assert lag_decide(bad, 100.0, 10.0, 0.0, 5.0, True, _d(f=_flat_lattice(-1000.0))) == DECIDE_OUTSIDE


# --------------------------------------------------------------------------- the record
def _record(m: np.ndarray, sha: str = "abc") -> tuple[dict, dict]:
    lat = dict(n_lead=2, n_ego=3, n_acc=1, L0=0.5, e0=1.0, a0=-3.0, step=2.0, a_step=1.5,
               m_zlib_b64=base64.b64encode(zlib.compress(m.astype("<f8").tobytes())).decode())
    cert = dict(meta=dict(params_sha256=sha, extra="kept",
                          params=dict(latency_radar_s=0.15, latency_ego_s=0.06, e_gap=0.04, e_rel=0.025,
                                      e_ego=0.01, T=0.05),
                          actuator=dict(tau_lo=0.1, tau_hi=0.4, dead_time_max=0.12)),
                lag_fallback_bound=lat)
    meta = dict(params_sha256="abc", vehicle=dict(u_min=-3.0, u_max=1.5, tau=0.5),
                disturbance=dict(d_min=-3.5, d_max=3.0))
    return cert, meta


def test_a_record_decodes_to_its_decision_data() -> None:
    m = np.arange(6, dtype=float) - 2.0
    cert, meta = _record(m)
    assert is_lag_record(cert) and not is_lag_record({"fallback_bound": {}})
    c = LagCertificate.from_record(cert, meta)
    assert c.data._replace(f=None) == LagDecisionData(-3.0, 1.5, -3.5, 3.0, 0.15, 0.06, 0.04, 0.025, 0.01, 0.05,
                                                       0.1, 0.4, 0.12, 0.5, None)
    assert c.data.f == LagLattice([-2.0, -1.0, 0.0, 1.0, 2.0, 3.0], 2, 3, 1, 0.5, 1.0, -3.0, 2.0, 1.5)
    assert type(c.data.f.m) is list and all(type(v) is float for v in c.data.f.m)
    assert c.meta["extra"] == "kept" and (c.actuator.tau_lo, c.actuator.tau_hi, c.actuator.dead_time_max) == \
        (0.1, 0.4, 0.12)
    assert c.has_f is True and (c.n_g, c.n_r, c.n_e) == (0.04, 0.025, 0.01)
    # big-endian bytes would be other numbers: the record is little-endian float64
    assert decode_lag_lattice(cert["lag_fallback_bound"]).m == [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0]


def test_a_lattice_of_three_axes_decodes_row_major() -> None:
    rec = dict(n_lead=1, n_ego=3, n_acc=2, L0=0.0, e0=0.0, a0=-3.0, step=1.0, a_step=1.0,
               m_zlib_b64=base64.b64encode(zlib.compress(np.arange(6.0).astype("<f8").tobytes())).decode())
    lat = decode_lag_lattice(rec)
    assert (lat.n_lead, lat.n_ego, lat.n_acc) == (1, 3, 2) and lat.m == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    assert lag_lookup(0.0, 0.0, 1.0, -2.0, lat, False) == 3.0          # (j, k) = (1, 1): 1 * 2 + 1


def test_a_record_of_another_loop_or_size_is_refused() -> None:
    cert, meta = _record(np.zeros(6), sha="other")
    with pytest.raises(CertificateError, match="^the certificate was computed for another closed loop than the table's$"):
        LagCertificate.from_record(cert, meta)
    cert, meta = _record(np.zeros(6))
    cert["meta"]["actuator"]["tau_lo"] = 0.9          # above tau_hi
    with pytest.raises(Exception, match=r"^certificate\.meta\.actuator"):
        LagCertificate.from_record(cert, meta)
    cert, meta = _record(np.zeros(5))
    with pytest.raises(CertificateError, match=r"F lattice of 40 bytes does not fill 2 x 3 x 1 float64"):
        decode_lag_lattice(cert["lag_fallback_bound"])
    cert, meta = _record(np.zeros(7))
    with pytest.raises(CertificateError, match="56 bytes"):
        LagCertificate.from_record(cert, meta)


def test_the_certificate_decides_with_its_data() -> None:
    cert, meta = _record(np.zeros(6))
    c = LagCertificate.from_record(cert, meta)
    c.data = c.data._replace(f=_flat_lattice(-10.0))
    for mg in np.arange(0.0, 80.0, 0.1):
        for known in (False, True):
            assert c.decide(mg, -1.0, 10.0, known) == lag_decide(mg, -1.0, 10.0, 1.5, math.nan, known, c.data)
            assert c.decide(mg, -1.0, 10.0, known, accel_hi=-1.0, v_fs=5.0) == \
                lag_decide(mg, -1.0, 10.0, -1.0, 5.0, known, c.data)
    assert {c.decide(mg, -1.0, 10.0, False, accel_hi=-1.0, v_fs=5.0) for mg in np.arange(0.0, 80.0, 0.1)} == \
        {DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE}
    assert c.candidate_box(30.0, -1.0, 10.0) == lag_candidate(30.0, -1.0, 10.0, 1.5, c.data)[:6]
    # in_f reads the lead's speed rel + ego, at u_max when no acceleration is given
    # (lead 9 m/s, ego 10 m/s: m = -10 - 20 + 0.4 - 0.25 k, k = (accel + 3) / 0.25)
    assert c.in_f(30.5, -1.0, 10.0, -3.0) and not c.in_f(30.5, -1.0, 10.0)
    assert c.in_f(34.2, -1.0, 10.0) and not c.in_f(34.0, -1.0, 10.0) and not c.in_f(30.5, -1.0, 10.0, 1.5)
    assert not c.in_f(29.5, -1.0, 10.0, -3.0)
    m_at = c.data.f.m[(4 * c.data.f.n_ego + 5) * c.data.f.n_acc + 0]       # lead 9, ego 10, accel -3
    assert c.in_f(-m_at, -1.0, 10.0, -3.0) and -m_at + m_at == 0.0         # B = 0 exactly is in F
    assert c.in_f(29.65, -1.0, 10.0, -3.0) and not c.in_f(29.65, -3.0, 10.0, -3.0)     # lead 9 vs 7 m/s
