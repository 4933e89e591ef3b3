"""The certified decision on I = W u F: one definition (ECU and offline), and the claims it carries.

* one definition: the ECU's decision and F's bound are fs_ecu.model's functions; offline_reach
  compiles the same function objects, and ECU and compiled code agree bit for bit on random states;
* the running guard decides on I: a stop in F below W's lowest cell stays certified; the RAV4 closing
  past the grid's near rel edge stays engaged, certified, and keeps l >= 0;
* runs from I (W and F; warm and entry-tested) are never flagged OUTSIDE_CERTIFIED while in I;
* an adversarial search finds no lead where the guarded loop collides and the FollowerStopper alone
  does not (the modelled, lagless loop).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ecu_plant import drive

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import GuardState
from fs_ecu.model import certified_rule, fallback_bound
from fs_ecu.model.certificate import DECIDE_FB, DECIDE_FS
from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable, default_table_path
from offline_reach.certify import shared
from offline_reach.certify.claims import check_runs_from_i, compare_with_fs_alone
from offline_reach.certify.core import config_of_table, read_certificate
from offline_reach.certify.fallback import model_of

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def paper():
    table = SafetyTable.load(default_table_path("paper"))
    res = read_certificate(table)
    res.config = config_of_table(table)
    return table, res


# ------------------------------------------------------------------ one definition
#: a line of each formula (candidate box, envelope, lead gain, lag closed form, lattice read, FS look-ahead)
FORMULA_LINES = ("f1 = rp_lo * ar - 0.5 * fall * ar * ar", "w = fb_w if fb_w > -e else -e",
                 "return L0 * L0 / (-2.0 * d_min)", "s1 = (w0 - umax * tau) / umax",
                 "return gap + lat.m[i * ne + j]", "L_next = L_lo + dmin * T")


def test_the_decision_and_fs_bound_are_defined_once() -> None:
    sources = [p for d in ("fs_ecu", "offline_reach", "hil", "benchmarks") for p in (ROOT / d).rglob("*.py")]
    for line in FORMULA_LINES:
        where = [p.relative_to(ROOT).as_posix() for p in sources if line in p.read_text(encoding="utf-8")]
        assert len(where) == 1 and where[0].startswith("fs_ecu/model/"), (line, where)
    # the compiled entry points compile these very function objects
    assert shared.decide_jit.py_func is certified_rule.decide
    assert shared.point_bound_jit.py_func is fallback_bound.point_bound
    assert shared.decide is certified_rule.decide and shared.envelope is fallback_bound.envelope


def test_ecu_and_compiled_rule_agree_bit_for_bit(paper) -> None:
    table, res = paper
    cert = table.certificate()
    assert cert.has_f                        # the shipped record carries F's lattice
    rng = np.random.default_rng(3)
    n = 20_000
    pts = np.column_stack([rng.uniform(-5, 250, n), rng.uniform(-40, 30, n), rng.uniform(0, 36, n)])
    seen = set()
    for g, r, e in pts:
        for known in (False, True):
            a, b = cert.decide(g, r, e, known), res.decide(g, r, e, known)
            assert a == b, (g, r, e, known, a, b)
            seen.add(a)
    assert seen == {0, 1, 2}
    # F's bound: the plain function and its compiled twin, at exact states and on the lattice
    fm = model_of(res.p)
    lat = res.fb.lattice()
    for g, r, e in pts[:300]:
        L = max(r + e, 0.0)
        assert fallback_bound.point_bound(g, L, e, fm) == shared.point_bound_jit(g, L, e, fm)
        for up in (False, True):
            assert fallback_bound.lookup(g, L, e, cert.data.f, up) == shared.lookup_jit(g, L, e, lat, up)


def test_lattice_estimate_from_above_brackets_the_bound(paper) -> None:
    _, res = paper
    fm, lat = model_of(res.p), res.fb.lattice()
    rng = np.random.default_rng(1)
    for _ in range(200):
        L, e = rng.uniform(0, 45), rng.uniform(0, 34)
        b = fallback_bound.point_bound(0.0, L, e, fm)
        lo, hi = fallback_bound.lookup(0.0, L, e, lat, False), fallback_bound.lookup(0.0, L, e, lat, True)
        assert lo <= b + 1e-9 and b <= hi + 0.05, (L, e, lo, b, hi)


# ------------------------------------------------------------------ the running guard on I
def test_a_stop_in_f_below_w_stays_certified(paper) -> None:
    """paper: W has no cell below 1.6 m; a stop behind a braking lead ends at 1.5 m, in F only."""
    table, _ = paper
    cfg = load_config("paper")
    ctl = Controls(cfg, table)
    run = drive(ctl, cfg, (3.5, -2.0, 2.0), lambda t: -3.5, 12.0)
    assert run is not None
    assert run.min_gap < 1.6                 # the stop is below W's lowest cell
    assert all(run.engaged) and not any(run.outside_certified), "flagged outside I while in F"
    assert run.min_l >= 0.0
    assert table.certificate().decide(run.gap[-1], run.rel[-1], run.ego[-1], False) in (DECIDE_FS, DECIDE_FB)


def test_rav4_past_the_near_rel_edge_stays_engaged_and_certified() -> None:
    """131 m, rel -19 m/s, ego 27 m/s (the entry test accepts it), the lead braking at 3.5 m/s^2: the true
    rel passes the grid's -20 m/s edge; the guard decides there by F and the car brakes."""
    pytest.importorskip("opendbc", reason="the RAV4 profile's layouts need opendbc (the `toyota` extra)")
    name = "toyota_rav4_tss2"
    cfg, table = load_config(name), SafetyTable.load(default_table_path(name))
    ctl = Controls(cfg, table)
    run = drive(ctl, cfg, (131.0, -19.0, 27.0), lambda t: cfg.disturbance.d_min, 15.0)
    assert run is not None                              # the entry test accepts the start
    assert min(run.rel) < table.rel_speed[0]            # beyond the grid's near edge
    assert all(run.engaged), "the ECU handed the car back (coasting)"
    assert not any(run.outside_certified)
    assert set(run.guard_state) <= {int(GuardState.NOMINAL), int(GuardState.OVERRIDE)}
    assert run.min_l >= 0.0 and run.ego[-1] < 1.0


def test_real_controls_from_i_are_never_flagged(paper) -> None:
    """The real core from states of W and of F beyond it, bang-bang leads switching inside periods."""
    table, res = paper
    cfg = load_config("paper")
    rng = np.random.default_rng(5)
    from offline_reach.certify.check import states_in_w
    from offline_reach.certify.claims import states_in_f
    starts = np.concatenate([states_in_w(res, 40, rng), states_in_f(res, 40, rng)])
    runs = 0
    d_lo, d_hi = cfg.disturbance.d_min, cfg.disturbance.d_max
    for z in starts:
        switch = np.sort(rng.uniform(0, 20, 12))
        first = rng.random() < 0.5
        def lead(t: float, switch: np.ndarray = switch, first: bool = first) -> float:
            return d_lo if (np.searchsorted(switch, t) % 2 == 0) == first else d_hi

        run = drive(Controls(cfg, table), cfg, tuple(z), lead, 20.0)
        if run is None:
            continue                         # the entry test refused the start: not a run from an entry
        in_i = [bool((res.mask_at(g, r, e) & 2) or res.in_f(g, r, e)) for g, r, e in zip(run.gap, run.rel, run.ego)]
        assert not any(o and i for o, i in zip(run.outside_certified, in_i)), z
        assert run.min_l >= 0.0
        runs += 1
    assert runs >= 8


def test_compiled_runs_from_i_are_never_flagged(paper) -> None:
    _, res = paper
    out = check_runs_from_i(res, n=300, horizon_s=20.0, seed=2)
    assert out["in_f_outside_w"] >= 100 and 0 < out["warm"] < out["runs"]
    assert out["flagged_periods"] == 0, out
    assert out["exits_from_invariant"] == 0 and out["criterion_violations"] == 0, out


def test_no_lead_makes_the_guard_collide_where_fs_alone_does_not(paper) -> None:
    _, res = paper
    out = compare_with_fs_alone(res, screen=200, refine=2, rounds=2, children=16, horizon_s=20.0, seed=1)
    assert out["leads"] >= 200 + 2 * 16
    assert out["guarded_collides_fs_alone_not"] == 0 and out["guarded_collisions"] == 0, out
    assert out["criterion_violations"] == 0 and math.isfinite(out["largest_shortfall_m"])
