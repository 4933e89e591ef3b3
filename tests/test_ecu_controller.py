"""FollowerStopper: hand-computed values at and around every region boundary, scalar = vector, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.model.controller import (FallbackParams, FollowerStopperParams, ParameterError, controller_command,
                                     controller_from_mapping, fallback_brake, follower_stopper)
from law_helpers import switching_gaps

MOD = FollowerStopperParams.modified()
ORIG = FollowerStopperParams.original()
EPS = 1e-6

# Hand computation, modified FS (omega 4.5/5.25/6, alpha 1.5/1/0.5, h 0.4/1.2/1.8, r 30):
# case A: rel = -3, ego = 10: v_rel*^2 = 9
#   x1 = 4.5 + 9/3 + 4 = 11.5, x2 = 5.25 + 4.5 + 12 = 21.75, x3 = 6 + 9 + 18 = 33, v = 7
# case B: rel = +2, ego = 10: v_rel* = 0: x1 = 8.5, x2 = 17.25, x3 = 24, v = 12
# case C: rel = 0, ego = 35: x1 = 18.5, x2 = 47.25, x3 = 69, v = min(35, r) = 30
# case D: rel = -5, ego = 2: v_lead = -3 -> v = 0; x1 = 4.5 + 25/3 + 0.8, x2 = 5.25 + 12.5 + 2.4 = 20.15,
#   x3 = 6 + 25 + 3.6 = 34.6
# original FS, case E: rel = -3, ego = 10: x1 = 7.5, x2 = 9.75, x3 = 15, v = 7
CASES = [
    # (params, rel, ego, x1, x2, x3, v)
    (MOD, -3.0, 10.0, 11.5, 21.75, 33.0, 7.0),
    (MOD, 2.0, 10.0, 8.5, 17.25, 24.0, 12.0),
    (MOD, 0.0, 35.0, 18.5, 47.25, 69.0, 30.0),
    (MOD, -5.0, 2.0, 4.5 + 25.0 / 3.0 + 0.8, 20.15, 34.6, 0.0),
    (ORIG, -3.0, 10.0, 7.5, 9.75, 15.0, 7.0),
]


@pytest.mark.parametrize("p, rel, ego, x1, x2, x3, v", CASES)
def test_the_oracle_gaps_are_the_hand_computed_ones(p, rel, ego, x1, x2, x3, v) -> None:
    # the tests' oracle of x_j (tests/law_helpers.py), which the boundary tests below lean on
    assert switching_gaps(rel, ego, p) == pytest.approx((x1, x2, x3), abs=1e-12)


@pytest.mark.parametrize("p, rel, ego, x1, x2, x3, v", CASES)
def test_values_at_and_around_every_boundary(p, rel, ego, x1, x2, x3, v) -> None:
    r = p.r
    fs = lambda g: follower_stopper(float(g), rel, ego, p)  # noqa: E731
    # region 0: at and below x1 -> 0
    assert fs(0.0) == (0.0, 0)
    assert fs(x1 - EPS) == (0.0, 0)
    # just above x1: region 1, continuous from 0
    val, reg = fs(x1 + EPS)
    assert reg == 1 and val == pytest.approx(v * EPS / (x2 - x1), abs=1e-9)
    # middle of region 1: v / 2
    assert fs((x1 + x2) / 2) == (pytest.approx(v / 2), 1)
    # at x2: region 1 with value v; just above: region 2, value v (continuous)
    val, reg = fs(x2 - EPS)
    assert reg == 1 and val == pytest.approx(v, abs=1e-5)
    val, reg = fs(x2 + EPS)
    assert reg == 2 and val == pytest.approx(v, abs=1e-5)
    # middle of region 2: v + (r - v) / 2
    assert fs((x2 + x3) / 2) == (pytest.approx(v + (r - v) / 2), 2)
    # around x3: region 2 -> r, then region 3 = r
    val, reg = fs(x3 - EPS)
    assert reg == 2 and val == pytest.approx(r, abs=1e-4)
    assert fs(x3 + EPS) == (r, 3)
    assert fs(1e6) == (r, 3)
    assert fs(float("inf")) == (r, 3)


def test_exact_boundaries_belong_to_the_lower_region() -> None:
    x1, x2, x3 = switching_gaps(-3.0, 10.0, MOD)
    assert follower_stopper(x1, -3.0, 10.0, MOD) == (0.0, 0)
    assert follower_stopper(x2, -3.0, 10.0, MOD) == (pytest.approx(7.0), 1)
    assert follower_stopper(x3, -3.0, 10.0, MOD) == (pytest.approx(30.0), 2)
    # vector path agrees on the boundaries
    v, reg = follower_stopper(np.array([x1, x2, x3]), -3.0, 10.0, MOD)
    assert list(reg) == [0, 1, 2] and v[1] == pytest.approx(7.0)


def test_modified_gaps_grow_with_ego_speed_original_do_not() -> None:
    assert switching_gaps(0.0, 20.0, MOD)[0] == pytest.approx(4.5 + 8.0)
    assert switching_gaps(0.0, 20.0, ORIG) == pytest.approx((4.5, 5.25, 6.0))


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 300.0, **finite), st.floats(-50.0, 50.0, **finite), st.floats(0.0, 70.0, **finite),
       st.sampled_from([MOD, ORIG]))
def test_scalar_and_vector_agree_bit_for_bit(gap, rel, ego, p) -> None:
    v_s, r_s = follower_stopper(gap, rel, ego, p)
    v_v, r_v = follower_stopper(np.array([gap]), np.array([rel]), np.array([ego]), p)
    assert type(v_s) is float and type(r_s) is int
    assert v_s == float(v_v[0]) and r_s == int(r_v[0])
    assert 0.0 <= v_s <= p.r


def test_vector_broadcasts() -> None:
    gaps = np.linspace(0, 60, 7)
    v, reg = follower_stopper(gaps[:, None], np.array([-3.0, 0.0]), 10.0, MOD)
    assert v.shape == (7, 2) and reg.dtype == np.int8
    for i, g in enumerate(gaps):
        for j, rel in enumerate((-3.0, 0.0)):
            assert (v[i, j], reg[i, j]) == follower_stopper(float(g), rel, 10.0, MOD)


def test_fallback_brake_and_dispatch() -> None:
    fb = FallbackParams(decel=3.0, tau=0.1, hold_s=0.05)
    # v_ego - decel * (tau + hold_s): brakes at >= decel on average over a held 50 ms period
    assert fallback_brake(10.0, 0.0, 10.0, fb) == (pytest.approx(9.55), 0)
    assert fallback_brake(10.0, 0.0, 0.1, fb) == (0.0, 0)
    v, reg = fallback_brake(np.zeros(3), np.zeros(3), np.array([0.0, 0.2, 5.0]), fb)
    assert list(v) == pytest.approx([0.0, 0.0, 4.55]) and list(reg) == [0, 0, 0]
    assert controller_command(10.0, 0.0, 10.0, fb) == fallback_brake(10.0, 0.0, 10.0, fb)
    assert controller_command(20.0, -1.0, 10.0, MOD) == follower_stopper(20.0, -1.0, 10.0, MOD)


@pytest.mark.parametrize("kwargs, name", [
    ({"omega": (5.0, 4.0, 6.0)}, "omega"),
    ({"omega": (4.5, 5.25)}, "omega"),
    ({"omega": (-1.0, 5.25, 6.0)}, "omega"),
    ({"omega": ("a", 1, 2)}, "omega"),
    ({"alpha": (1.5, 0.0, 0.5)}, "alpha"),
    ({"alpha": (0.5, 1.0, 1.5)}, "alpha"),
    ({"h": (0.4, 0.2, 1.8)}, "h"),
    ({"h": (-0.1, 0.2, 1.8)}, "h"),
    ({"h": (0.4, float("nan"), 1.8)}, "h"),
    ({"r": 0.0}, "r"),
    ({"r": "fast"}, "r"),
    ({"r": float("inf")}, "r"),
])
def test_parameter_errors_name_the_parameter(kwargs, name) -> None:
    with pytest.raises(ParameterError) as exc:
        FollowerStopperParams(**kwargs)
    assert str(exc.value).startswith(name + " ")


@pytest.mark.parametrize("key, val", [("decel", 0.0), ("tau", -1.0), ("r", "x")])
def test_fallback_parameter_errors_name_the_parameter(key, val) -> None:
    with pytest.raises(ParameterError, match=f"fallback.{key}"):
        FallbackParams(**{key: val})


def test_controller_from_mapping_names_keys() -> None:
    with pytest.raises(ParameterError, match=r"controller: unknown key\(s\) \['gain'\]"):
        controller_from_mapping({"gain": 1})
    with pytest.raises(ParameterError, match=r"controller\.alpha"):
        controller_from_mapping({"alpha": [1, -1, 1]})
    assert controller_from_mapping({"name": "fallback_brake", "decel": 2.0}) == FallbackParams(decel=2.0)
    assert controller_from_mapping({}).h == MOD.h
