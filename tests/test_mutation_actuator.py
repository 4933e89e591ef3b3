"""The actuator model's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

The interval's bounds and one-line refusals, containment, the exact lag step and its factors, the
standstill hold, the RAV4's rise-limited request, the dead time in whole steps and the stepping
state (fs_ecu/model/actuator.py).
"""

from __future__ import annotations

import math
import re

import pytest

from fs_ecu.model.actuator import (INSTANT, ActuatorParams, ActuatorState, DelayLine, actuator_factors,
                                   advance_actuator, delay_steps, hold_at_standstill, rise_limited_request,
                                   step_actuator)
from fs_ecu.model.controller import ParameterError


def _esc(v: object) -> str:
    return re.escape(repr(v))


def _refusal(match: str, *args: object, **kwargs: object) -> ParameterError:
    with pytest.raises(ParameterError, match=match) as info:
        ActuatorParams(*args, **kwargs)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.reason == str(info.value)
    return info.value


# --------------------------------------------------------------------------- the interval
def test_the_default_is_the_instant_actuator() -> None:
    a = ActuatorParams()
    assert (a.tau_lo, a.tau_hi, a.dead_time_max, a.where) == (0.0, 0.0, 0.0, "vehicle.actuator")
    assert a == INSTANT and a.instant


def test_values_are_stored_as_floats_and_where_is_not_compared() -> None:
    a = ActuatorParams(0, 1, 2, where="x")  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert (a.tau_lo, a.tau_hi, a.dead_time_max) == (0.0, 1.0, 2.0)
    assert all(type(v) is float for v in (a.tau_lo, a.tau_hi, a.dead_time_max))
    assert a == ActuatorParams(0.0, 1.0, 2.0) and "where" not in repr(a)


@pytest.mark.parametrize("key", ["tau_lo", "tau_hi", "dead_time_max"])
@pytest.mark.parametrize("bad", [True, "0.1", None, math.inf, math.nan])
def test_a_value_that_is_not_a_finite_number_is_refused(key: str, bad: object) -> None:
    args = {"tau_lo": 0.0, "tau_hi": 0.5, "dead_time_max": 0.1, key: bad}
    e = _refusal(rf"^car\.act\.{key} must be a finite number of seconds, got {_esc(bad)}$", where="car.act", **args)
    assert e.key == f"car.act.{key}"


@pytest.mark.parametrize("key, bad, limit", [("tau_lo", -0.1, "10"), ("tau_hi", 10.5, "10"),
                                             ("dead_time_max", 2.5, "2"), ("dead_time_max", -0.01, "2")])
def test_a_value_outside_its_range_is_refused(key: str, bad: float, limit: str) -> None:
    args = {"tau_lo": 0.0, "tau_hi": 10.0 if key == "tau_hi" else 0.5, "dead_time_max": 0.1, key: bad}
    e = _refusal(rf"^vehicle\.actuator\.{key} must be >= 0 and <= {limit} s, got {bad!r}$", **args)
    assert e.key == f"vehicle.actuator.{key}"


def test_the_range_ends_are_valid() -> None:
    a = ActuatorParams(10.0, 10.0, 2.0)
    assert (a.tau_lo, a.tau_hi, a.dead_time_max) == (10.0, 10.0, 2.0) and not a.instant
    assert ActuatorParams(0.0, 0.0, 1.5).dead_time_max == 1.5


def test_an_empty_lag_interval_is_refused() -> None:
    e = _refusal(r"^car\.act: tau_lo = 0\.6 s is above tau_hi = 0\.2 s \(the lag interval \[tau_lo, tau_hi\] "
                 r"is empty\)$", 0.6, 0.2, 0.0, where="car.act")
    assert e.key == "car.act.tau_lo"
    assert ActuatorParams(0.3, 0.3, 0.0).tau_lo == 0.3


def test_instant_means_no_lag_and_no_dead_time() -> None:
    assert ActuatorParams(0.0, 0.0, 0.0).instant
    assert not ActuatorParams(0.0, 0.1, 0.0).instant
    assert not ActuatorParams(0.0, 0.0, 0.1).instant


def test_cover_is_containment_with_its_ends() -> None:
    wide = ActuatorParams(0.2, 0.6, 0.1)
    assert wide.covers(ActuatorParams(0.2, 0.6, 0.1))
    assert wide.covers(ActuatorParams(0.2, 0.2, 0.0)) and wide.covers(ActuatorParams(0.6, 0.6, 0.1))
    assert not wide.covers(ActuatorParams(0.19, 0.6, 0.1))
    assert not wide.covers(ActuatorParams(0.2, 0.61, 0.1))
    assert not wide.covers(ActuatorParams(0.2, 0.6, 0.11))


def test_describe_and_metadata() -> None:
    a = ActuatorParams(0.25, 0.5, 0.1)
    assert a.describe() == "tau_a in [0.25, 0.5] s, dead time <= 0.1 s"
    assert a.to_meta() == {"tau_lo": 0.25, "tau_hi": 0.5, "dead_time_max": 0.1}


def test_from_mapping_reads_the_three_keys_in_their_places() -> None:
    a = ActuatorParams.from_mapping({"dead_time_max": 0.1, "tau_hi": 0.5, "tau_lo": 0.25}, where="car.act")
    assert (a.tau_lo, a.tau_hi, a.dead_time_max, a.where) == (0.25, 0.5, 0.1, "car.act")


def test_from_mapping_refuses_with_the_key_and_the_whole_reason() -> None:
    with pytest.raises(ParameterError, match=r"^car\.act must be a mapping of \['tau_lo', 'tau_hi', "
                                             r"'dead_time_max'\], got list$") as info:
        ActuatorParams.from_mapping([0.1, 0.2, 0.0], where="car.act")
    assert info.value.key == "car.act" and info.value.reason == str(info.value)
    with pytest.raises(ParameterError, match=r"^car\.act: unknown key\(s\) \['a', 'b'\]; known: \['tau_lo', "
                                             r"'tau_hi', 'dead_time_max'\]$") as info:
        ActuatorParams.from_mapping({"tau_lo": 0.1, "tau_hi": 0.2, "dead_time_max": 0.0, "b": 1, "a": 2},
                                    where="car.act")
    assert info.value.key == "car.act.a"
    with pytest.raises(ParameterError, match=r"^car\.act: missing key\(s\) \['tau_lo', 'dead_time_max'\] "
                                             r"\(an actuator block states its whole interval\)$") as info:
        ActuatorParams.from_mapping({"tau_hi": 0.2}, where="car.act")
    assert info.value.key == "car.act.tau_lo"


def test_from_mapping_checks_under_its_default_name() -> None:
    with pytest.raises(ParameterError) as info:
        ActuatorParams.from_mapping({"tau_lo": 0.1, "tau_hi": 0.2})
    assert info.value.key == "vehicle.actuator.dead_time_max"
    with pytest.raises(ParameterError) as info:
        ActuatorParams.from_mapping({"tau_lo": -0.1, "tau_hi": 0.2, "dead_time_max": 0.0})
    assert info.value.key == "vehicle.actuator.tau_lo"


# --------------------------------------------------------------------------- one step of the lag
def test_the_factors_of_a_lag_over_a_step() -> None:
    decay, gain = actuator_factors(0.5, 0.25)
    assert decay == math.exp(-0.5) and gain == pytest.approx((1.0 - math.exp(-0.5)) / 0.5, rel=1e-15)
    assert actuator_factors(0.0, 0.25) == (0.0, 0.0)
    assert actuator_factors(-0.1, 0.25) == (0.0, 0.0)


def test_advance_is_the_lags_end_and_mean() -> None:
    a_next, mean = advance_actuator(2.0, -1.0, 0.5, 0.75)
    assert a_next == -1.0 + 3.0 * 0.5 and mean == -1.0 + 3.0 * 0.75


def test_a_lag_step_from_above_and_from_below() -> None:
    a_next, mean = step_actuator(2.0, -1.0, 0.5, 0.25)
    assert a_next == pytest.approx(-1.0 + 3.0 * math.exp(-0.5), rel=1e-15)
    assert mean == pytest.approx(-1.0 + 3.0 * (1.0 - math.exp(-0.5)) / 0.5, rel=1e-15)
    assert step_actuator(2.0, -1.0, 0.5, 0.25) == advance_actuator(2.0, -1.0, *actuator_factors(0.5, 0.25))
    assert step_actuator(2.0, -1.0, 0.0, 0.25) == (-1.0, -1.0)
    assert step_actuator(2.0, -1.0, -1.0, 0.25) == (-1.0, -1.0)


def test_a_stopped_car_is_held_only_against_rolling_back() -> None:
    assert hold_at_standstill(-1.0, 0.0) == 0.0
    assert hold_at_standstill(-1.0, -0.1) == 0.0
    assert hold_at_standstill(-1.0, 0.01) == -1.0
    assert hold_at_standstill(0.0, 0.0) == 0.0 and hold_at_standstill(0.5, 0.0) == 0.5


@pytest.mark.parametrize("req, prev, want", [
    (-5.0, 0.0, -3.0),      # below u_min: clipped
    (-3.0, 0.0, -3.0),
    (-2.0, 0.0, -2.0),      # a fall passes unlimited
    (0.1, 0.0, 0.1),        # a rise inside the step
    (0.2, 0.0, 0.2),        # exactly the step
    (0.5, 0.0, 0.2),        # limited to prev + step
    (1.4, 1.3, 1.4),
    (2.0, 1.4, 1.5),        # above u_max: clipped, then the rise (1.6) does not bind
    (2.0, 0.5, 0.7),        # clipped to 1.5, then limited to 0.7
])
def test_the_rise_limited_request(req: float, prev: float, want: float) -> None:
    assert rise_limited_request(req, prev, -3.0, 1.5, 0.2) == pytest.approx(want, abs=1e-12)


# --------------------------------------------------------------------------- the dead time
def test_the_dead_time_in_whole_steps() -> None:
    assert delay_steps(0.3, 0.1) == 3 and type(delay_steps(0.3, 0.1)) is int
    assert delay_steps(0.0, 0.1) == 0
    assert delay_steps(1.0, 1.0) == 1
    assert delay_steps(2.0, 0.5) == 4
    with pytest.raises(ValueError, match=r"^dead time 0\.25 s is not a whole number of 0\.1 s steps$"):
        delay_steps(0.25, 0.1)
    with pytest.raises(ValueError, match=r"^dead time 1\.5 s is not a whole number of 1 s steps$"):
        delay_steps(1.5, 1.0)
    for bad in (-0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match=rf"^dead time must be a finite number >= 0 s, got {bad!r}$"):
            delay_steps(bad, 0.1)


def test_the_whole_step_check_is_relative_to_long_dead_times() -> None:
    # 1.9 s in 0.01 s steps: 190 steps within rounding (1e-9 relative), 1.9 + 3e-9 is not one
    assert delay_steps(1.9, 0.01) == 190
    assert delay_steps(1.9 + 1.5e-9, 0.01) == 190
    with pytest.raises(ValueError):
        delay_steps(1.9 + 3e-9, 0.01)
    with pytest.raises(ValueError):
        delay_steps(0.5 + 1.5e-9, 0.5)


def test_a_delay_line_gives_back_what_came_n_pushes_ago() -> None:
    line = DelayLine(2, fill=-1.0)
    assert line.n == 2 and [line.push(x) for x in (1.0, 2.0, 3.0)] == [-1.0, -1.0, 1.0]
    line = DelayLine(1)
    assert [line.push(x) for x in (5.0, 6.0)] == [0.0, 5.0]
    assert DelayLine(0, fill=3.0).push(4.0) == 4.0
    with pytest.raises(ValueError, match=r"^a delay line needs n >= 0 steps, got -1$"):
        DelayLine(-1)


# --------------------------------------------------------------------------- the stepping state
def test_the_state_keeps_its_settings_as_floats() -> None:
    s = ActuatorState(1, 0.2, 0.1, a=-1)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert (s.tau_a, s.dead_time, s.dt, s.a) == (1.0, 0.2, 0.1, -1.0)
    assert all(type(v) is float for v in (s.tau_a, s.dead_time, s.dt, s.a))
    assert s.line.n == 2 and list(s.line._buf) == [-1.0, -1.0]
    assert ActuatorState(0.3, 0.0, 0.1).a == 0.0


@pytest.mark.parametrize("bad", [-0.1, math.inf, math.nan])
def test_a_lag_that_is_not_finite_and_non_negative_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match=rf"^actuator lag must be a finite number >= 0 s, got {bad!r}$"):
        ActuatorState(bad, 0.0, 0.1)


def test_an_instant_state_follows_the_delayed_request() -> None:
    s = ActuatorState(0.0, 0.2, 0.1, a=0.5)
    assert [s.step(x) for x in (1.0, 2.0, 3.0)] == [0.5, 0.5, 1.0]
    assert s.a == 1.0


def test_a_lagged_state_steps_the_exact_flow() -> None:
    s = ActuatorState(0.5, 0.0, 0.25, a=2.0)
    mean = s.step(-1.0)
    want_a, want_mean = step_actuator(2.0, -1.0, 0.5, 0.25)
    assert mean == pytest.approx(want_mean, rel=1e-15) and s.a == pytest.approx(want_a, rel=1e-15)
    mean = s.step(-1.0)
    want_a, want_mean = step_actuator(want_a, -1.0, 0.5, 0.25)
    assert mean == pytest.approx(want_mean, rel=1e-15) and s.a == pytest.approx(want_a, rel=1e-15)


def test_bypass_and_settle() -> None:
    s = ActuatorState(0.5, 0.1, 0.1, a=0.0)
    s.bypass(1.5)
    assert s.a == 1.5 and list(s.line._buf) == [1.5]
    assert s.step(0.0) == pytest.approx(step_actuator(1.5, 1.5, 0.5, 0.1)[1])
    s.a = -2.0
    s.settle(0.5)
    assert s.a == -2.0
    s.settle(0.0)
    assert s.a == 0.0


def test_the_whole_step_tolerance_is_inclusive() -> None:
    # 1e-9 s in 1 s steps: 0 steps, off by exactly the tolerance 1e-9 * max(1, 1e-9) s
    assert delay_steps(1e-9, 1.0) == 0


def test_an_instant_actuator_holds_no_state() -> None:
    # tau_a = 0 is the model without an actuator: a = a_req bit for bit, whatever the state was
    s = ActuatorState(0.0, 0.0, 0.1, a=math.inf)
    assert s.step(-1.5) == -1.5 and s.a == -1.5
    s.bypass(math.nan)
    assert s.step(0.5) == 0.5 and s.a == 0.5
