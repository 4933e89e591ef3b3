"""The guard's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

Table specs, the O(1) cell index against the bisection, the fast lookup against value_at (uniform,
non-uniform, 3-D and 4-D), the guard's initial state, its hysteresis latch through every path, the
certified decision (the shipped paper table's certificate, and a hand-made certificate behind the
actuator on a 4-D table), the unusable-input state and engagement (fs_ecu/ecu/guard.py).
"""

from __future__ import annotations

import base64
import bisect
import math
import zlib
from dataclasses import replace

import numpy as np
import pytest

from fs_ecu.ecu.accel_estimate import DEFAULT_WINDOW_S, error_bound
from fs_ecu.ecu.guard import FROM_CONFIG, Guard, GuardState, fast_lookup, load_fallback_table, load_guard_table
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.certificate import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE
from fs_ecu.model.config import load_config
from fs_ecu.model.lag_certificate import LagCertificate
from fs_ecu.model.table import SafetyTable, default_table_path, resolve_table
from fs_ecu.model.uniform_lookup import uniform_cell

from ecu_helpers import config_guard, config_with, linear_gap_table

PAPER = config_with()
M, REL = PAPER.guard.margin, PAPER.guard.margin + PAPER.guard.hysteresis
LAGGED = load_config("paper_lag")


# --------------------------------------------------------------------------- specs
@pytest.mark.parametrize("spec", [None, "none", "NONE", "Null", "null", ""])
def test_no_table_specs(spec) -> None:
    assert load_guard_table(PAPER, spec) is None
    assert load_fallback_table(PAPER, spec) is None


def test_the_fallback_tables_by_default_by_path_and_relative_to_the_config(tmp_path, monkeypatch) -> None:
    fb_cfg = PAPER.with_controller(PAPER.fallback())
    shipped = load_fallback_table(PAPER, "default")
    assert shipped is not None and shipped.params_sha256 == fb_cfg.params_sha256()
    # a fallback hold of another length is another loop: no shipped table; the lag interval has its own
    # 4-D one, and a wider interval than every shipped table's has none
    lagged = load_fallback_table(LAGGED, "default")
    assert lagged is not None and lagged.ndim == 4 and lagged.params_sha256 == fb_cfg.params_sha256()
    wider = replace(LAGGED, vehicle=replace(LAGGED.vehicle, actuator=ActuatorParams(0.2, 1.0, 0.1)))
    assert load_fallback_table(wider, "default") is None
    assert load_fallback_table(config_guard(PAPER, fallback_hold_s=0.02), "default") is None
    path = tmp_path / "fb.npz"
    linear_gap_table(fb_cfg, offset=3.0).save(path)
    assert load_fallback_table(PAPER, str(path)).value_at(20.0, 0.0, 10.0) == pytest.approx(17.0)
    assert load_fallback_table(PAPER, "fb.npz", relative_to=tmp_path).value_at(20.0, 0.0, 10.0) == pytest.approx(17.0)
    monkeypatch.chdir(tmp_path)
    assert load_fallback_table(PAPER, "fb.npz").value_at(20.0, 0.0, 10.0) == pytest.approx(17.0)
    assert load_guard_table(PAPER, str(default_table_path("paper")), relative_to=None) is not None


# --------------------------------------------------------------------------- the cell index
@pytest.mark.parametrize("n,lo,hi", [(101, 0.0, 160.0), (71, -20.0, 15.0), (3, 0.1, 0.7), (37, -5.3, 3.5)])
def test_the_cell_index_is_the_bisections(n: int, lo: float, hi: float) -> None:
    a = np.linspace(lo, hi, n)
    pts = tuple(float(x) for x in a)
    inv = (n - 1) / (hi - lo)
    last = n - 2
    raw_low = raw_high = 0
    for p in pts:
        for x in (p, math.nextafter(p, -math.inf), math.nextafter(p, math.inf), p + 0.5 * (hi - lo) / (n - 1)):
            if not lo <= x <= hi:
                continue
            want = min(bisect.bisect_right(pts, x) - 1, last)
            raw = min(int((x - lo) * inv), last)
            raw_low += raw < want
            raw_high += raw > want
            assert uniform_cell(x, lo, inv, last, pts) == want, x
    assert uniform_cell(hi, lo, inv, last, pts) == last
    assert raw_low + raw_high > 0 or n == 3     # the correction was needed (not only the multiplication)


def test_the_cell_index_corrects_both_ways() -> None:
    pts = (0.0, 1.0, 2.0, 3.0)
    assert uniform_cell(1.0, 0.0, 0.999, 2, pts) == 1      # the estimate 0 is one low
    assert uniform_cell(0.999, 0.0, 1.002, 2, pts) == 0    # the estimate 1 is one high
    assert uniform_cell(2.0, 0.0, 0.999, 2, pts) == 2
    assert uniform_cell(3.0, 0.0, 1.0, 2, pts) == 2


# --------------------------------------------------------------------------- the fast lookup
def _table(axes, four: bool = False, cfg=PAPER, linear: float | None = None, tau_lo: float = 0.2,
           **kw) -> SafetyTable:
    """A table on these axes: V = gap - linear (exact under interpolation), or a wavy V."""
    grids = np.meshgrid(*axes, indexing="ij")
    if linear is not None:
        value = (grids[0] - linear).astype(np.float32)
    else:
        value = (grids[0] - 10.0 + 0.7 * grids[1] - 0.2 * grids[2] + 0.3 * np.sin(3 * grids[0] + grids[1])
                 + (2.0 * grids[3] if four else 0.0)).astype(np.float32)
    if four:
        kw.update(ego_accel=axes[3], actuator={"tau_lo": tau_lo, "tau_hi": 0.6, "dead_time_max": 0.1})
    return SafetyTable.from_config(cfg, *axes[:3], value, horizon_s=5.0, scheme="t", solver_version="t",
                                   created="t", **kw)


def _points(axes):
    out = []
    for a in axes:
        pts = list(a) + [0.5 * (x + y) for x, y in zip(a[:-1], a[1:])] + [math.nextafter(float(a[-1]), -math.inf)]
        out.append([float(p) for p in pts])
    return out


UNI = [np.linspace(0.0, 50.0, 11), np.linspace(-10.0, 10.0, 5), np.linspace(0.0, 30.0, 4)]
# spacings all below 1 and far from equal: a uniform estimate is more than one cell off
NONUNI = [np.array([0.0, 0.1, 0.2, 0.3, 0.4, 1.2, 1.3, 1.4, 1.5, 1.6]), np.linspace(-10.0, 10.0, 5),
          np.linspace(0.0, 30.0, 4)]
# spacings 0.5 then 1.5: each within 100 % of their mean, an estimate five cells off in the middle
HALVES = [np.cumsum([0.0] + [0.5] * 10 + [1.5] * 10), np.linspace(-10.0, 10.0, 5), np.linspace(0.0, 30.0, 4)]
# two points per axis: one cell, a spacing that is the whole axis
TWO = [np.array([0.0, 50.0]), np.array([-10.0, 10.0]), np.array([0.0, 30.0])]


@pytest.mark.parametrize("axes", [UNI, NONUNI, HALVES, TWO], ids=["uniform", "nonuniform", "halves", "two"])
def test_the_3d_lookup_is_value_at_on_every_node_midpoint_and_last_cell(axes) -> None:
    t = _table(axes)
    look = fast_lookup(t)
    g, r, e = _points(axes)
    for x in g:
        for y in r:
            for z in e:
                assert look(x, y, z) == t.value_at(x, y, z), (x, y, z)
    assert math.isnan(look(float(axes[0][-1]) + 0.01, 0.0, 10.0)) and math.isnan(look(-0.01, 0.0, 10.0))
    assert math.isnan(look(10.0, 0.0, 30.01)) and math.isnan(look(10.0, 10.01, 10.0))


def test_a_4d_lookup_on_two_accel_points_is_value_at() -> None:
    axes = UNI + [np.array([-5.3, 3.5])]
    t = _table(axes, four=True, cfg=LAGGED)
    look = fast_lookup(t)
    g, r, e, a = _points(axes)
    for x in g[::2]:
        for w in a:
            assert look(x, 5.0, 10.0, w) == t.value_at(x, 5.0, 10.0, w), (x, w)


@pytest.mark.parametrize("four", [False, True])
def test_a_clamped_far_edge_is_read_at_the_edge(four: bool) -> None:
    axes = UNI + ([np.linspace(-5.3, 3.5, 5)] if four else [])
    edges = {"gap": {"clamp": True}, "rel_speed": {"clamp": True}}
    t = _table(axes, four=four, cfg=LAGGED if four else PAPER, extra={"edges": edges})
    look = fast_lookup(t)
    acc = (1.0,) if four else ()
    assert look(80.0, 0.0, 10.0, *acc) == t.value_at(50.0, 0.0, 10.0, *acc)
    assert look(20.0, 15.0, 10.0, *acc) == t.value_at(20.0, 10.0, 10.0, *acc)
    assert look(80.0, 15.0, 10.0, *acc) == t.value_at(50.0, 10.0, 10.0, *acc)
    assert math.isnan(look(20.0, -15.0, 10.0, *acc)) and math.isnan(look(-1.0, 0.0, 10.0, *acc))


@pytest.mark.parametrize("uniform", [True, False])
def test_the_4d_lookup_reads_the_acceleration(uniform: bool) -> None:
    acc = np.linspace(-5.3, 3.5, 5) if uniform else np.array([-5.3, -5.0, -1.0, 0.0, 3.5])
    axes = (UNI if uniform else NONUNI) + [acc]
    t = _table(axes, four=True, cfg=LAGGED)
    look = fast_lookup(t)
    g, r, e, a = _points(axes)
    for x in g[::3]:
        for y in r:
            for z in e:
                for w in a:
                    assert look(x, y, z, w) == t.value_at(x, y, z, w), (x, y, z, w)
    x = 0.6 * float(axes[0][-1])
    assert look(x, 0.0, 10.0, 3.0) > look(x, 0.0, 10.0, -3.0)
    assert math.isnan(look(x, 0.0, 10.0)) and math.isnan(look(x, 0.0, 10.0, math.nan))
    assert math.isnan(look(x, 0.0, 10.0, 3.6)) and math.isnan(look(x, 0.0, 10.0, -5.4))


# --------------------------------------------------------------------------- the guard's states
def test_a_fresh_guard() -> None:
    t = linear_gap_table(PAPER)
    g = Guard(PAPER, t, fallback_table=None)
    assert (g.state, g.table, g.fallback_table, g.has_table, g.known, g.outside_certified) == \
        (GuardState.UNVERIFIED, t, None, True, False, False)
    assert math.isnan(g.value) and math.isnan(g.fallback_value) and math.isnan(g.ego_accel)
    assert g.accel_error == math.inf and g.certificate is None and g.certificate_use == "none"
    assert Guard(PAPER, None, allow_unverified=True).state == GuardState.DISABLED
    assert Guard(PAPER, None).state == GuardState.UNVERIFIED
    # the fallback's table from the config only for a guarded ECU
    assert Guard(PAPER, None, fallback_table=FROM_CONFIG).fallback_table is None
    fb = Guard(PAPER, t).fallback_table
    assert fb is not None and fb.params_sha256 == PAPER.with_controller(PAPER.fallback()).params_sha256()


def test_the_first_nominal_needs_the_hysteresis() -> None:
    g = Guard(PAPER, linear_gap_table(PAPER, offset=0.0), fallback_table=None)
    between = M + 0.5 * (REL - M)
    assert g.evaluate(between, 0.0, 10.0, True) == GuardState.OVERRIDE and g.state == GuardState.OVERRIDE
    assert g.evaluate(REL + 0.1, 0.0, 10.0, True) == GuardState.NOMINAL
    assert g.evaluate(between, 0.0, 10.0, True) == GuardState.NOMINAL         # inside: the margin is enough


def test_no_lead_unlatches_and_forgets() -> None:
    g = Guard(PAPER, linear_gap_table(PAPER, offset=0.0), fallback_table=None)
    assert g.evaluate(30.0, 0.0, 10.0, False) == GuardState.NO_LEAD
    assert (g.state, g.value) == (GuardState.NO_LEAD, math.inf) and g.known is g.outside_certified is False
    assert g.may_engage()
    assert g.evaluate(M + 0.5 * (REL - M), 0.0, 10.0, True) == GuardState.NOMINAL   # no hysteresis after a lead cut in


def test_without_a_table_nothing_is_looked_up() -> None:
    for allow, state in ((True, GuardState.DISABLED), (False, GuardState.UNVERIFIED)):
        g = Guard(PAPER, None, allow_unverified=allow)
        g.value = 5.0
        assert g.evaluate(30.0, 0.0, 10.0, True) == state and g.state == state and math.isnan(g.value)
        assert g.may_engage() is allow


@pytest.mark.parametrize("allow", [False, True])
def test_unusable_inputs_latch_with_a_table(allow: bool) -> None:
    g = Guard(PAPER, linear_gap_table(PAPER, offset=0.0), allow_unverified=allow, fallback_table=None)
    g.evaluate(REL + 1.0, 0.0, 10.0, True)
    g.known = g.outside_certified = True
    assert g.unusable() == GuardState.UNVERIFIED and g.state == GuardState.UNVERIFIED
    assert math.isnan(g.value) and g.known is g.outside_certified is False and not g.may_engage()
    assert g.evaluate(M + 0.5 * (REL - M), 0.0, 10.0, True) == GuardState.OVERRIDE


def test_engaging_needs_more_than_margin_plus_hysteresis() -> None:
    g = Guard(PAPER, linear_gap_table(PAPER, offset=0.0), fallback_table=None)
    g.evaluate(REL + 1.0, 0.0, 10.0, True)
    assert g.evaluate(REL, 0.0, 10.0, True) == GuardState.NOMINAL and g.value == REL and not g.may_engage()
    assert g.evaluate(REL + 0.01, 0.0, 10.0, True) == GuardState.NOMINAL and g.may_engage()


def test_unusable_inputs_without_a_table() -> None:
    g = Guard(PAPER, None, allow_unverified=True)
    assert g.unusable() == GuardState.DISABLED and g.state == GuardState.DISABLED
    g = Guard(PAPER, None)
    assert g.unusable() == GuardState.UNVERIFIED and g.state == GuardState.UNVERIFIED


def test_off_the_grid_latches() -> None:
    g = Guard(PAPER, linear_gap_table(PAPER, offset=0.0), fallback_table=None)
    g.evaluate(REL + 1.0, 0.0, 10.0, True)
    assert g.evaluate(REL + 1.0, 0.0, 99.0, True) == GuardState.UNVERIFIED and g.state == GuardState.UNVERIFIED
    assert g.evaluate(M + 0.5 * (REL - M), 0.0, 10.0, True) == GuardState.OVERRIDE


def test_the_fallback_is_read_at_the_measured_acceleration() -> None:
    axes = UNI + [np.linspace(-5.3, 3.5, 5)]
    fs_t = _table(axes, four=True, cfg=LAGGED)
    fb_t = _table(axes, four=True, cfg=LAGGED.with_controller(LAGGED.fallback()))
    g = Guard(LAGGED, fs_t, fallback_table=fb_t)
    assert g.certificate is None
    s = g.evaluate(5.0, 0.0, 10.0, True, ego_accel=1.0)
    assert g.value == fs_t.value_at(5.0, 0.0, 10.0, 1.0) < M and g.ego_accel == 1.0
    assert g.fallback_value == fb_t.value_at(5.0, 0.0, 10.0, 1.0)
    assert s == (GuardState.OUTSIDE_FS if g.value > g.fallback_value else GuardState.OVERRIDE)


# --------------------------------------------------------------------------- the certified decision
@pytest.fixture(scope="module")
def paper() -> SafetyTable:
    return SafetyTable.load(resolve_table("paper"))


def _find(cert, table, want, known: bool, lo: float = -1e9, hi: float = 1e9):
    """A state on the grid whose certified decision is `want` and whose V lies in (lo, hi)."""
    for gap in np.arange(2.0, 120.0, 1.3):
        for rel in np.arange(-8.0, 6.0, 1.1):
            for ego in (3.0, 8.0, 14.0, 20.0):
                v = table.value_at(gap, rel, ego)
                if cert.decide(gap, rel, ego, known) == want and lo < v < hi:
                    return float(gap), float(rel), float(ego)
    raise AssertionError(f"no state decided {want}")


def test_certified_states_follow_the_decision(paper) -> None:
    g = Guard(PAPER, paper)
    cert = g.certificate
    assert cert is not None and g.certificate_use == "used" and not isinstance(g.certificate, LagCertificate)
    fs = _find(cert, paper, DECIDE_FS, False, lo=REL)
    assert g.evaluate(*fs, True) == GuardState.NOMINAL and g.state == GuardState.NOMINAL
    assert g.known is True and g.outside_certified is False and g.may_engage()
    fb = _find(cert, paper, DECIDE_FB, False)
    assert g.evaluate(*fb, True) == GuardState.OVERRIDE and g.state == GuardState.OVERRIDE
    assert g.known and not g.outside_certified
    # a state outside when not known, kept by the fallback when known: the previous cycle decides
    both = _find(cert, paper, DECIDE_OUTSIDE, False)
    assert cert.decide(*both, True) in (DECIDE_FB, DECIDE_OUTSIDE)
    g2 = Guard(PAPER, paper)
    g2.evaluate(*both, True)
    assert not g2.known and g2.outside_certified
    assert g2.known is False and g2.outside_certified is True
    assert g2.state in (GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.NOMINAL, GuardState.UNVERIFIED)


def test_a_known_state_is_kept_by_the_fallback(paper) -> None:
    cert = Guard(PAPER, paper).certificate
    for gap in np.arange(2.0, 80.0, 0.9):
        for rel in np.arange(-8.0, 4.0, 0.7):
            if cert.decide(gap, rel, 10.0, False) == DECIDE_OUTSIDE and cert.decide(gap, rel, 10.0, True) == DECIDE_FB:
                g = Guard(PAPER, paper)
                g.known = True
                assert g.evaluate(gap, rel, 10.0, True) == GuardState.OVERRIDE and g.known
                assert not g.outside_certified
                return
    raise AssertionError("no state kept by the fallback only when known")


def test_outside_the_certificate_the_hj_rule_decides_and_no_engagement(paper) -> None:
    cert = Guard(PAPER, paper).certificate
    st = _find(cert, paper, DECIDE_OUTSIDE, False, lo=REL)
    g = Guard(PAPER, paper)
    g.known = True     # ignored only if the decision with known is OUTSIDE too
    if cert.decide(*st, True) != DECIDE_OUTSIDE:
        g.known = False
    assert g.evaluate(*st, True) == GuardState.NOMINAL
    assert not g.known and g.outside_certified and not g.may_engage()
    # off the HJ grid and outside the certificate: unverified, nothing known
    far = (2.0, -19.0, 36.0)
    assert cert.decide(*far, False) == DECIDE_OUTSIDE and math.isnan(paper.value_at(*far))
    assert g.evaluate(*far, True) == GuardState.UNVERIFIED
    assert (g.state, g.known, g.outside_certified) == (GuardState.UNVERIFIED, False, False)


def test_a_certified_nominal_latches_by_its_value(paper) -> None:
    cert = Guard(PAPER, paper).certificate
    fs_low = _find(cert, paper, DECIDE_FS, False, lo=M, hi=REL)      # certified, V inside the hysteresis band
    fs_high = _find(cert, paper, DECIDE_FS, False, lo=REL + 0.5)
    out_mid = _find(cert, paper, DECIDE_OUTSIDE, False, lo=M, hi=REL)
    g = Guard(PAPER, paper)
    assert g.evaluate(*fs_low, True) == GuardState.NOMINAL and not g.may_engage()   # V <= margin + hysteresis
    g.known = False
    # still latched: the HJ rule outside the certificate needs the hysteresis
    assert g.evaluate(*out_mid, True) != GuardState.NOMINAL
    g = Guard(PAPER, paper)
    g.evaluate(*fs_high, True)
    g.known = False
    assert g.evaluate(*out_mid, True) == GuardState.NOMINAL       # unlatched by the certified NOMINAL above


def test_a_certificate_set_aside_or_not_used(paper) -> None:
    g = Guard(PAPER, paper, use_certificate=False)
    assert g.certificate is None and g.certificate_mismatches == () and g.certificate_use == "none"
    g = Guard(config_with(cmd_rate_hz=50.0), paper)
    assert g.certificate is None and g.certificate_mismatches and g.certificate_use == "set aside"
    assert [m.key for m in g.certificate_mismatches] == ["T"]


# --------------------------------------------------------------------------- behind the actuator
def _lag_table(cfg=LAGGED, linear: float | None = None, tau_lo: float = 0.2) -> SafetyTable:
    axes = [np.linspace(0.0, 160.0, 17), np.linspace(-20.0, 15.0, 15), np.linspace(0.0, 35.0, 15),
            np.linspace(-5.3, 3.5, 9)]
    t = _table(axes, four=True, cfg=cfg, linear=linear, tau_lo=tau_lo)
    n_l, n_e, n_a = 21, 21, 21    # B = gap - 10 - 4 j - 0.5 k + 0.1 i (lead, ego, accel on 2 m/s, 0.44 m/s^2)
    m = np.array([-10.0 - 4.0 * j - 0.5 * k + 0.1 * i for i in range(n_l) for j in range(n_e) for k in range(n_a)])
    ecu = LAGGED.ecu
    fb = LAGGED.fallback()
    t.meta["certificate"] = dict(
        meta=dict(params_sha256=t.meta["params_sha256"],
                  params=dict(latency_radar_s=ecu.stale_periods * ecu.radar_period_s,
                              latency_ego_s=ecu.stale_periods * ecu.ego_period_s, e_gap=ecu.gap_resolution_m,
                              e_rel=ecu.rel_speed_resolution_mps, e_ego=ecu.ego_speed_resolution_mps,
                              T=1.0 / ecu.cmd_rate_hz),
                  fallback=dict(decel=fb.decel, tau=fb.tau, hold_s=LAGGED.guard.fallback_hold_s),
                  actuator=dict(tau_lo=tau_lo, tau_hi=1.0, dead_time_max=0.1)),
        lag_fallback_bound=dict(n_lead=n_l, n_ego=n_e, n_acc=n_a, L0=0.0, e0=0.0, a0=-5.3, step=2.0, a_step=0.44,
                                m_zlib_b64=base64.b64encode(zlib.compress(m.astype("<f8").tobytes())).decode()))
    return t


def test_behind_the_actuator_the_decision_takes_the_acceleration_bound() -> None:
    t = _lag_table()
    g = Guard(LAGGED, t, fallback_table=None)
    assert g.certificate_mismatches == (), g.certificate_mismatches
    cert = g.certificate
    assert isinstance(cert, LagCertificate) and isinstance(g.certificate, LagCertificate)
    veh, act = LAGGED.vehicle, LAGGED.vehicle.actuator_interval
    assert act.tau_lo > 0.0
    want = error_bound(0.5 * LAGGED.ecu.ego_speed_resolution_mps, DEFAULT_WINDOW_S, (veh.u_max - veh.u_min) / act.tau_lo)
    assert g.accel_error == want and 0.0 < want < math.inf
    seen = set()
    for known in (False, True):
        for gap in np.arange(5.0, 90.0, 2.5):
            for acc, v_nom in ((-1.0, 8.0), (0.5, math.nan), (-2.0, 14.0)):
                g.known = known
                d = cert.decide(gap, -1.0, 10.0, known, accel_hi=acc + g.accel_error, v_fs=v_nom)
                s = g.evaluate(gap, -1.0, 10.0, True, ego_accel=acc, v_nominal=v_nom)
                seen.add(d)
                if d == DECIDE_FS:
                    assert s == GuardState.NOMINAL and g.known and not g.outside_certified
                elif d == DECIDE_FB:
                    assert s == GuardState.OVERRIDE and g.known and not g.outside_certified
                else:
                    assert not g.known and (g.outside_certified or s == GuardState.UNVERIFIED)
    assert seen == {DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE}
    # the error bound matters: a state certified FS at the bare measurement is not at the bound
    g.known = False
    for gap in np.arange(5.0, 90.0, 0.25):
        if cert.decide(gap, -1.0, 10.0, False, accel_hi=-1.0, v_fs=8.0) == DECIDE_FS != \
                cert.decide(gap, -1.0, 10.0, False, accel_hi=-1.0 + g.accel_error, v_fs=8.0):
            assert g.evaluate(gap, -1.0, 10.0, True, ego_accel=-1.0, v_nominal=8.0) != GuardState.NOMINAL
            break
    else:
        raise AssertionError("the acceleration bound changed no decision")


def test_without_a_lower_lag_bound_the_jerk_is_unbounded() -> None:
    act = replace(LAGGED.vehicle.actuator, tau_lo=0.0)
    cfg = replace(LAGGED, vehicle=replace(LAGGED.vehicle, actuator=act))
    g = Guard(cfg, _lag_table(cfg, tau_lo=0.0), fallback_table=None)
    assert isinstance(g.certificate, LagCertificate) and g.certificate_mismatches == ()
    assert g.accel_error == error_bound(0.5 * cfg.ecu.ego_speed_resolution_mps, DEFAULT_WINDOW_S, math.inf)


def _lag_states(g: Guard):
    """(an FS state whose V is v_at, an OUTSIDE state inside the hysteresis band) on the linear table."""
    cert = g.certificate
    assert isinstance(cert, LagCertificate)

    def state(want: int, ego: float, v_lo: float, v_hi: float) -> tuple[float, float, float]:
        for gap in np.arange(0.0, 160.0, 0.05):
            v = g.table.value_at(gap, 0.0, ego, 0.0)
            if v_lo <= v <= v_hi and cert.decide(gap, 0.0, ego, False, accel_hi=g.accel_error, v_fs=5.0) == want:
                return float(gap), 0.0, ego
        raise AssertionError(f"no state decided {want} with V in [{v_lo}, {v_hi}]")
    return state


def test_a_certified_nominal_latches_at_exactly_margin_plus_hysteresis() -> None:
    g = Guard(LAGGED, _lag_table(linear=30.0), fallback_table=None)
    state = _lag_states(g)
    fs_at = (30.0 + REL, 0.0, 1.0)             # V = REL exactly, certified FS (small ego, large gap)
    assert g.certificate.decide(*fs_at, False, accel_hi=g.accel_error, v_fs=5.0) == DECIDE_FS
    band = state(DECIDE_OUTSIDE, 30.0, M + 0.1 * (REL - M), REL - 0.1 * (REL - M))
    fs_high = state(DECIDE_FS, 1.0, REL + 1.0, REL + 5.0)
    fs_band = state(DECIDE_FS, 1.0, M + 0.1 * (REL - M), REL - 0.1 * (REL - M))
    # latched: V = REL does not unlatch, the band state is not NOMINAL
    assert g.evaluate(*fs_at, True, ego_accel=0.0, v_nominal=5.0) == GuardState.NOMINAL and g.value == REL
    g.known = False
    assert g.evaluate(*band, True, ego_accel=0.0, v_nominal=5.0) == GuardState.OVERRIDE
    # unlatched by V > REL; a certified band state keeps it unlatched (margin is enough), the HJ rule agrees
    g = Guard(LAGGED, _lag_table(linear=30.0), fallback_table=None)
    g.evaluate(*fs_high, True, ego_accel=0.0, v_nominal=5.0)
    assert g.evaluate(*fs_band, True, ego_accel=0.0, v_nominal=5.0) == GuardState.NOMINAL
    g.known = False
    assert g.evaluate(*band, True, ego_accel=0.0, v_nominal=5.0) == GuardState.NOMINAL
    assert g.outside_certified is True and g.known is False


def test_a_car_outside_the_certificates_interval_sets_it_aside() -> None:
    """The car's actuator where the ECU is told it (the HIL): a 1.0 s lag is outside [0.2, 0.6] s."""
    table = SafetyTable.load(default_table_path("paper_lag"))
    assert Guard(LAGGED, table).certificate_use == "used"
    slow = Guard(LAGGED, table, car_actuator=ActuatorParams(1.0, 1.0, 0.0))
    assert slow.certificate_use == "set aside" and slow.certificate is None
    assert [m.key for m in slow.certificate_mismatches] == ["actuator"]


@pytest.mark.parametrize("clamps", [(True, False), (False, True), (False, False), (True, True)])
def test_the_4d_read_clamps_each_far_edge_on_its_own(clamps) -> None:
    """A state beyond the gap (or rel) far edge is read at the edge only where that axis clamps."""
    from fs_ecu.model.uniform_lookup import as_python, lookup4_spec, lookup4_uniform
    axes = (np.linspace(0.0, 10.0, 6), np.linspace(-4.0, 4.0, 5), np.linspace(0.0, 8.0, 5), np.linspace(-3.0, 1.5, 4))
    g, r, e, a = np.meshgrid(*axes, indexing="ij")
    values = (g - 0.4 * e + 0.1 * r + 0.05 * a).astype(np.float32)
    spec = as_python(lookup4_spec(axes, clamps, values))      # as the ECU reads it
    at_edge_gap = lookup4_uniform(10.0, 1.0, 4.0, 0.0, *spec)
    at_edge_rel = lookup4_uniform(5.0, 4.0, 4.0, 0.0, *spec)
    far_gap = lookup4_uniform(25.0, 1.0, 4.0, 0.0, *spec)
    far_rel = lookup4_uniform(5.0, 9.0, 4.0, 0.0, *spec)
    assert (far_gap == at_edge_gap) if clamps[0] else math.isnan(far_gap)
    assert (far_rel == at_edge_rel) if clamps[1] else math.isnan(far_rel)
    assert math.isnan(lookup4_uniform(5.0, 1.0, 9.0, 0.0, *spec))          # ego never clamps
