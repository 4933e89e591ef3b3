"""The command limiter's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

Rise bounded by jerk then acceleration, fall unlimited, the driver's cap only lowers, the fail-safe
ramp goes down at failsafe_decel to 0 (fs_ecu/ecu/limiter.py explains why).
"""

from __future__ import annotations

import math

import pytest

from fs_ecu.ecu.limiter import CommandLimiter


def _lim() -> CommandLimiter:
    return CommandLimiter(r=30.0, max_accel=2.0, max_jerk=10.0, failsafe_decel=4.0)


@pytest.mark.parametrize("key", ["r", "max_accel", "max_jerk", "failsafe_decel"])
@pytest.mark.parametrize("bad", [0, -1.0, math.inf, math.nan, "3"])
def test_every_setting_must_be_a_finite_positive_number(key: str, bad: object) -> None:
    args = {"r": 30.0, "max_accel": 2.0, "max_jerk": 10.0, "failsafe_decel": 4.0, key: bad}
    with pytest.raises(ValueError, match=rf"^limiter {key} must be a finite number > 0, got {bad!r}$"):
        CommandLimiter(**args)


def test_settings_are_kept_and_the_limiter_starts_at_rest() -> None:
    lim = CommandLimiter(r=30, max_accel=2, max_jerk=10, failsafe_decel=4)
    assert (lim.r, lim.max_accel, lim.max_jerk, lim.failsafe_decel) == (30.0, 2.0, 10.0, 4.0)
    assert all(isinstance(v, float) for v in (lim.r, lim.max_accel, lim.max_jerk, lim.failsafe_decel))
    assert (lim.value, lim.rate) == (0.0, 0.0)


@pytest.mark.parametrize("start, want", [(-1.0, 0.0), (math.nan, 0.0), (0.0, 0.0), (3.0, 3.0), (30.0, 30.0),
                                         (35.0, 30.0)])
def test_reset_clamps_to_zero_and_r_with_no_rise_rate(start: float, want: float) -> None:
    lim = _lim()
    lim.engaged(20.0, 0.1)
    lim.reset(start)
    assert lim.value == want and lim.rate == 0.0


def test_the_rise_grows_by_jerk_up_to_max_accel() -> None:
    lim = _lim()
    outs = [lim.engaged(20.0, 0.1) for _ in range(4)]
    assert outs == pytest.approx([0.1, 0.3, 0.5, 0.7])        # rate 1.0, then 2.0 (capped) m/s^2
    assert lim.rate == 2.0


def test_the_last_step_lands_on_the_target_with_the_rate_it_took() -> None:
    lim = _lim()
    lim.reset(0.45)
    lim.rate = 2.0
    assert lim.engaged(0.5, 0.1) == 0.5
    assert lim.rate == pytest.approx(0.5)                     # (0.5 - 0.45) / 0.1
    assert lim.engaged(0.5, 0.1) == 0.5 and lim.rate == 0.0   # at the target: no rise


def test_a_fall_is_unlimited_and_a_zero_step_holds() -> None:
    lim = _lim()
    lim.reset(10.0)
    assert lim.engaged(2.0, 0.1) == 2.0 and lim.rate == 0.0
    assert lim.engaged(5.0, 0.0) == 2.0 and lim.rate == 0.0   # dt 0: hold, never a step up
    assert lim.engaged(5.0, -0.1) == 2.0


def test_the_target_is_clamped_to_r() -> None:
    lim = _lim()
    lim.reset(29.95)
    lim.rate = 2.0
    assert lim.engaged(100.0, 0.1) == 30.0
    assert lim.engaged(math.nan, 0.1) == 0.0                  # a NaN target falls to 0


def test_the_cap_only_lowers() -> None:
    lim = _lim()
    lim.reset(10.0)
    assert lim.engaged(20.0, 0.1, cap=8.0) == 8.0             # below the current command: an unlimited fall
    lim.reset(10.0)
    assert lim.engaged(9.0, 0.1, cap=15.0) == 9.0             # a cap above the target changes nothing
    lim.reset(10.0)
    assert lim.engaged(9.0, 0.1, cap=math.nan) == 9.0         # NaN: no cap
    lim.reset(10.0)
    assert lim.engaged(9.0, 0.1, cap=-3.0) == 0.0             # a negative cap is a stop, not a negative command
    lim.reset(10.0)
    assert lim.engaged(9.0, 0.1, cap=9.0) == 9.0


def test_the_fail_safe_ramp_goes_down_at_failsafe_decel_to_zero() -> None:
    lim = _lim()
    lim.reset(10.0)
    lim.rate = 2.0
    assert lim.disengaged(0.5) == 8.0 and lim.rate == 0.0
    assert lim.disengaged(-1.0) == 8.0                        # no time: no change
    assert lim.disengaged(1.0) == 4.0
    assert lim.disengaged(5.0) == 0.0 and lim.value == 0.0


def test_settings_below_one_are_valid() -> None:
    lim = CommandLimiter(r=0.5, max_accel=0.5, max_jerk=0.5, failsafe_decel=0.5)
    assert (lim.r, lim.max_accel, lim.max_jerk, lim.failsafe_decel) == (0.5, 0.5, 0.5, 0.5)


def test_small_commands_are_kept_not_rounded_to_zero() -> None:
    lim = _lim()
    lim.reset(10.0)
    assert lim.engaged(9.0, 0.1, cap=0.5) == 0.5             # a cap below 1 m/s is still that cap
    lim.reset(2.5)
    assert lim.disengaged(0.5) == 0.5                         # the ramp passes through 0.5 m/s
    assert lim.disengaged(0.1) == pytest.approx(0.1)


def test_a_zero_step_while_rising_restarts_the_rise_from_zero_rate() -> None:
    lim = _lim()
    lim.engaged(20.0, 0.1)
    lim.engaged(20.0, 0.1)
    assert lim.rate == 2.0
    assert lim.engaged(20.0, 0.0) == pytest.approx(0.3) and lim.rate == 0.0
    assert lim.engaged(20.0, 0.1) == pytest.approx(0.4)      # rate 0 + jerk * dt = 1 m/s^2 again
