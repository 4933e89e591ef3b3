"""The actuator in the one vehicle model: exact steps, the dead time, and tau_a = theta = 0 as the model without it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.states import EcuState, Inhibit
from fs_ecu.vehicles.toyota_rav4_tss2.carcontroller import AccelLimits, ToyotaAccel
from fs_ecu.model.actuator import (INSTANT, ActuatorParams, ActuatorState, DelayLine, actuator_factors,
                                   advance_actuator, delay_steps, hold_at_standstill, rise_limited_request,
                                   step_actuator)
from fs_ecu.model.config import load_config
from fs_ecu.model.controller import ParameterError
from fs_ecu.model.vehicle import VehicleParams, ego_accel, integrate_speed
from hil.plant import Plant

DT = 0.01
RNG = np.random.default_rng(20)


def test_zero_lag_is_the_request_bit_for_bit_on_floats_and_arrays() -> None:
    a = RNG.uniform(-5.3, 3.5, 1000)
    req = RNG.uniform(-5.3, 3.5, 1000)
    for ai, ri in zip(a.tolist(), req.tolist()):
        a_next, mean = step_actuator(ai, ri, 0.0, DT)
        assert a_next == ri and mean == ri
    a_next, mean = step_actuator(a, req, 0.0, DT)
    assert np.array_equal(a_next, req) and np.array_equal(mean, req)


def test_the_plant_without_lag_is_the_model_without_an_actuator_bit_for_bit() -> None:
    """One plant step with ActuatorState(0, 0) equals the 3-D model's step, integrate_speed(v, ego_accel(...))."""
    params = load_config("paper").vehicle
    for v, v_cmd in zip(RNG.uniform(0.0, 30.0, 500).tolist() + [0.0] * 20, RNG.uniform(0.0, 35.0, 520).tolist()):
        plain = Plant(params, v=v)
        lagged = Plant(params, v=v, actuator=ActuatorState(0.0, 0.0, DT))
        for p in (plain, lagged):
            p.command(v_cmd)
            p.step(DT)
        model_v = integrate_speed(v, ego_accel(v_cmd, v, params), DT)
        assert lagged.v == plain.v == model_v and lagged.x == plain.x and lagged.a == plain.a
    # the acceleration interface (the RAV4's ACCEL_CMD): the request moves the car at once
    for v, req in zip(RNG.uniform(0.0, 30.0, 200).tolist(), RNG.uniform(-3.0, 1.5, 200).tolist()):
        p = Plant(params, v=v, actuator=ActuatorState(0.0, 0.0, DT))
        p.command_accel(req)
        p.step(DT)
        assert p.v == integrate_speed(v, req, DT)


def test_one_step_is_the_exact_flow_of_the_lag() -> None:
    tau, a0, req, n = 0.3, -2.0, 1.2, 50
    # a(t) = req + (a0 - req) e^(-t/tau); the step is exact, so n small steps equal one big one
    a = a0
    v = 10.0
    for _ in range(n):
        a, mean = step_actuator(a, req, tau, DT)
        v += mean * DT
    T = n * DT
    exact_a = req + (a0 - req) * math.exp(-T / tau)
    exact_v = 10.0 + req * T + (a0 - req) * tau * (1.0 - math.exp(-T / tau))
    assert a == pytest.approx(exact_a, rel=1e-12, abs=1e-12)
    assert v == pytest.approx(exact_v, rel=1e-12)
    big_a, big_mean = step_actuator(a0, req, tau, T)
    assert big_a == pytest.approx(exact_a, abs=1e-12) and 10.0 + big_mean * T == pytest.approx(exact_v, rel=1e-12)
    # and not Euler: an explicit step of the ODE is measurably off at this step
    euler = a0 + (req - a0) / tau * T
    assert abs(euler - exact_a) > 0.1


def test_arrays_step_like_floats_and_stay_inside_the_bounds() -> None:
    a = RNG.uniform(-3.0, 1.5, 400)
    req = RNG.uniform(-3.0, 1.5, 400)
    decay, gain = actuator_factors(0.45, 0.03)
    arr_next, arr_mean = advance_actuator(a, req, decay, gain)
    for i in range(a.size):
        s_next, s_mean = step_actuator(float(a[i]), float(req[i]), 0.45, 0.03)
        assert arr_next[i] == s_next and arr_mean[i] == s_mean
    # a convex combination of the state and the request: never outside [u_min, u_max]
    assert np.all((arr_next >= -3.0) & (arr_next <= 1.5)) and np.all((arr_mean >= -3.0) & (arr_mean <= 1.5))
    assert 0.0 < decay < 1.0 and 0.0 < gain < 1.0 and gain > decay


def test_the_dead_time_delays_the_request_by_whole_steps() -> None:
    line = DelayLine(3, fill=0.5)
    assert [line.push(x) for x in (1.0, 2.0, 3.0, 4.0, 5.0)] == [0.5, 0.5, 0.5, 1.0, 2.0]
    assert DelayLine(0).push(7.0) == 7.0
    assert delay_steps(0.1, 0.01) == 10 and delay_steps(0.0, 0.01) == 0 and delay_steps(0.15, 0.01) == 15
    for bad in (0.015, -0.01, math.nan):
        with pytest.raises(ValueError):
            delay_steps(bad, 0.01)
    # a step request: nothing for theta, then the lag's rise: 63 % after one tau
    act = ActuatorState(0.2, 0.1, DT)
    seen = []
    for _ in range(40):
        act.step(-3.0)
        seen.append(act.a)
    assert seen[:10] == [0.0] * 10
    assert seen[10] < 0.0 and seen[29] == pytest.approx(-3.0 * (1 - math.exp(-1.0)), rel=1e-12)


def test_a_stopped_car_is_held_and_the_driver_bypasses_the_actuator() -> None:
    assert hold_at_standstill(-2.0, 0.0) == 0.0 and hold_at_standstill(-2.0, 0.1) == -2.0
    assert hold_at_standstill(1.0, 0.0) == 1.0
    params = load_config("toyota_rav4_tss2").vehicle
    p = Plant(params, v=0.05, actuator=ActuatorState(0.3, 0.0, DT))
    p.command_accel(-3.0)
    for _ in range(50):
        p.step(DT)
    assert p.v == 0.0 and p.actuator is not None and p.actuator.a == 0.0   # held, not rolling back
    # the driver's pedals: the state follows what the car does, the delay line records it
    p = Plant(params, v=10.0, driver=VehicleParams(tau=0.1), actuator=ActuatorState(0.3, 0.05, DT))
    p.command(12.0, by_driver=True)
    p.step(DT)
    assert p.actuator.a == p.a > 0.0 and list(p.actuator.line._buf)[-1] == p.a


def test_the_rav4_request_is_toyota_accels_own_arithmetic() -> None:
    lim = AccelLimits()
    accel = ToyotaAccel(lim)
    accel.observe(cruise_active=True, brake_pressed=False, moving=True)
    prev = 0.0
    for i, req in enumerate(RNG.uniform(-4.0, 3.0, 300).tolist()):
        cc = CarControl(0.0, req, True, 2, GuardState.NOMINAL, EcuState.ACTIVE, 0, Inhibit.NONE)
        sent, *_ = accel.command(cc, i * 0.03, 0.03, cruise_state=8, gas_released=True, brake_pressed=False,
                                 acc_faulted=False, inputs_ok=True, fault_reason=None)
        model = round(rise_limited_request(req, prev, lim.u_min, lim.u_max, lim.rise_jerk * 0.03), 3)
        assert sent == model
        prev = sent
    # the rule itself: clipped, rises limited, falls not
    assert rise_limited_request(5.0, 0.0, -3.0, 1.5, 0.12) == pytest.approx(0.12)
    assert rise_limited_request(-9.0, 1.0, -3.0, 1.5, 0.12) == -3.0


@pytest.mark.parametrize("block, key, needle", [
    ({"tau_lo": 0.6, "tau_hi": 0.2, "dead_time_max": 0.1}, "vehicle.actuator.tau_lo", "tau_lo = 0.6 s is above tau_hi = 0.2 s"),
    ({"tau_lo": -0.1, "tau_hi": 0.2, "dead_time_max": 0.1}, "vehicle.actuator.tau_lo", "got -0.1"),
    ({"tau_lo": 0.1, "tau_hi": 0.2, "dead_time_max": -0.05}, "vehicle.actuator.dead_time_max", "got -0.05"),
    ({"tau_lo": 0.1, "tau_hi": math.inf, "dead_time_max": 0.0}, "vehicle.actuator.tau_hi", "finite"),
    ({"tau_lo": math.nan, "tau_hi": 0.2, "dead_time_max": 0.0}, "vehicle.actuator.tau_lo", "finite"),
    ({"tau_lo": 0.1, "tau_hi": 0.2, "dead_time_max": True}, "vehicle.actuator.dead_time_max", "finite"),
    ({"tau_lo": 0.1, "tau_hi": 0.2, "dead_time_max": 0.0, "tau": 1}, "vehicle.actuator.tau", "unknown key"),
    ({"tau_lo": 0.1, "tau_hi": 0.2}, "vehicle.actuator.dead_time_max", "missing"),
    ([0.1, 0.2, 0.0], "vehicle.actuator", "mapping"),
])
def test_bad_actuator_blocks_name_the_key(block, key, needle) -> None:
    with pytest.raises(ParameterError) as exc:
        ActuatorParams.from_mapping(block)
    assert exc.value.key == key and needle in str(exc.value)


def test_cover_is_interval_containment() -> None:
    wide = ActuatorParams(0.2, 0.6, 0.1)
    assert wide.covers(ActuatorParams(0.3, 0.5, 0.05)) and wide.covers(wide)
    assert not wide.covers(ActuatorParams(0.1, 0.5, 0.0))       # a faster lag than the claim
    assert not wide.covers(ActuatorParams(0.3, 0.7, 0.0))
    assert not wide.covers(ActuatorParams(0.3, 0.5, 0.2))
    assert not wide.covers(INSTANT) and INSTANT.covers(INSTANT) and INSTANT.instant
    assert not INSTANT.covers(wide)


def test_the_step_functions_compile_with_numba_as_they_are() -> None:
    """The solver and the certificate will run these in compiled kernels: no Python objects in them."""
    numba = pytest.importorskip("numba")
    cases = [(step_actuator, (0.5, -1.0, 0.3, 0.01)), (step_actuator, (0.5, -1.0, 0.0, 0.01)),
             (actuator_factors, (0.3, 0.03)), (advance_actuator, (0.5, -1.0, 0.9, 0.95)),
             (hold_at_standstill, (-1.0, 0.0)), (rise_limited_request, (1.0, 0.0, -3.0, 1.5, 0.12))]
    for fn, args in cases:
        assert numba.njit(fn)(*args) == fn(*args), fn.__name__
