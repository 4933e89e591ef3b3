"""The vehicle model's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

The ego's lag with its saturation and the standstill rule of both variants, the lead's clamp, the
integration step, and the parameter blocks' bounds and one-line refusals (fs_ecu/model/vehicle.py).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fs_ecu.model.actuator import INSTANT, ActuatorParams
from fs_ecu.model.controller import ParameterError
from fs_ecu.model.vehicle import (DisturbanceParams, VehicleParams, ego_accel, integrate_speed, lead_accel,
                                  lead_speed)

CORRECTED = VehicleParams(tau=0.5, u_min=-4.0, u_max=2.0)
LITERAL = VehicleParams(model="literal", tau=0.5, u_min=-4.0, u_max=2.0)


def re_repr(v: object) -> str:
    return re.escape(repr(v))


def _vehicle_refusal(match: str, **kwargs: object) -> ParameterError:
    with pytest.raises(ParameterError, match=match) as info:
        VehicleParams(**kwargs)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.reason == str(info.value)
    return info.value


# --------------------------------------------------------------------------- VehicleParams
def test_the_defaults_are_the_studys_vehicle() -> None:
    p = VehicleParams()
    assert (p.model, p.tau, p.u_min, p.u_max, p.actuator) == ("corrected", 0.1, -5.3, 3.5, None)
    assert p.to_meta() == {"model": "corrected", "tau": 0.1, "u_min": -5.3, "u_max": 3.5}


def test_numbers_are_stored_as_floats() -> None:
    p = VehicleParams(tau=1, u_min=-3, u_max=2)
    assert (p.tau, p.u_min, p.u_max) == (1.0, -3.0, 2.0)
    assert all(type(v) is float for v in (p.tau, p.u_min, p.u_max))


def test_an_unknown_model_is_refused() -> None:
    e = _vehicle_refusal(r"^vehicle\.model must be 'corrected' or 'literal', got 'paper'$", model="paper")
    assert e.key == "vehicle.model"


@pytest.mark.parametrize("key", ["tau", "u_min", "u_max"])
@pytest.mark.parametrize("bad", [True, "0.1", None, math.inf, math.nan])
def test_a_number_that_is_not_a_finite_number_is_refused(key: str, bad: object) -> None:
    e = _vehicle_refusal(rf"^vehicle\.{key} must be a finite number, got {re_repr(bad)}$", **{key: bad})
    assert e.key == f"vehicle.{key}"


@pytest.mark.parametrize("tau", [0.0, -0.1, 10.5])
def test_tau_is_in_zero_to_ten_seconds(tau: float) -> None:
    e = _vehicle_refusal(rf"^vehicle\.tau must be > 0 and <= 10 s, got {tau}$", tau=tau)
    assert e.key == "vehicle.tau"


@pytest.mark.parametrize("u_min", [0.0, 0.5, -20.5])
def test_u_min_is_a_deceleration_of_at_most_20(u_min: float) -> None:
    e = _vehicle_refusal(rf"^vehicle\.u_min must be in \[-20, 0\) m/s\^2, got {u_min}$", u_min=u_min)
    assert e.key == "vehicle.u_min"


@pytest.mark.parametrize("u_max", [0.0, -0.5, 20.5])
def test_u_max_is_an_acceleration_of_at_most_20(u_max: float) -> None:
    e = _vehicle_refusal(rf"^vehicle\.u_max must be in \(0, 20\] m/s\^2, got {u_max}$", u_max=u_max)
    assert e.key == "vehicle.u_max"


def test_the_bounds_themselves_are_valid() -> None:
    p = VehicleParams(tau=10.0, u_min=-20.0, u_max=20.0)
    assert (p.tau, p.u_min, p.u_max) == (10.0, -20.0, 20.0)
    p = VehicleParams(tau=0.01, u_min=-0.5, u_max=0.5)
    assert (p.tau, p.u_min, p.u_max) == (0.01, -0.5, 0.5)


def test_an_actuator_mapping_becomes_actuator_params() -> None:
    p = VehicleParams(actuator={"tau_lo": 0.1, "tau_hi": 0.3, "dead_time_max": 0.05})  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert p.actuator == ActuatorParams(0.1, 0.3, 0.05) and p.actuator_interval == ActuatorParams(0.1, 0.3, 0.05)
    kept = ActuatorParams(0.2, 0.4, 0.0)
    assert VehicleParams(actuator=kept).actuator is kept
    assert VehicleParams().actuator_interval is INSTANT
    # the actuator is recorded apart: the hashed block is the velocity law only
    assert p.to_meta() == VehicleParams().to_meta()


def test_from_mapping_reads_every_key_and_refuses_the_rest() -> None:
    p = VehicleParams.from_mapping({"model": "literal", "tau": 0.2, "u_min": -3.0, "u_max": 1.5,
                                    "actuator": {"tau_lo": 0.1, "tau_hi": 0.3, "dead_time_max": 0.0}})
    assert p == VehicleParams("literal", 0.2, -3.0, 1.5, ActuatorParams(0.1, 0.3, 0.0))
    with pytest.raises(ParameterError, match=r"^car: unknown key\(s\) \['mass', 'tau_a'\]$") as info:
        VehicleParams.from_mapping({"tau": 0.2, "tau_a": 1.0, "mass": 1500}, where="car")
    assert info.value.key == "car" and info.value.reason == str(info.value)
    with pytest.raises(ParameterError, match=r"^car must be a mapping$") as info:
        VehicleParams.from_mapping([0.2], where="car")  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == "car"


def test_an_actuator_block_is_checked_under_its_own_name() -> None:
    with pytest.raises(ParameterError, match=r"^car\.actuator: missing key\(s\) \['dead_time_max'\]") as info:
        VehicleParams.from_mapping({"actuator": {"tau_lo": 0.1, "tau_hi": 0.3}}, where="car")
    assert info.value.key == "car.actuator.dead_time_max"


# --------------------------------------------------------------------------- DisturbanceParams
def test_the_disturbance_defaults_and_metadata() -> None:
    d = DisturbanceParams()
    assert (d.d_min, d.d_max) == (-3.5, 3.5) and d.to_meta() == {"d_min": -3.5, "d_max": 3.5}
    d = DisturbanceParams(-2, 1)
    assert (d.d_min, d.d_max) == (-2.0, 1.0) and type(d.d_min) is float and type(d.d_max) is float


@pytest.mark.parametrize("key", ["d_min", "d_max"])
@pytest.mark.parametrize("bad", [True, "1", None, math.inf, math.nan])
def test_a_disturbance_that_is_not_a_finite_number_is_refused(key: str, bad: object) -> None:
    with pytest.raises(ParameterError, match=rf"^disturbance\.{key} must be a finite number, got {re_repr(bad)}$") \
            as info:
        DisturbanceParams(**{key: bad})  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == f"disturbance.{key}"


@pytest.mark.parametrize("d_min, d_max", [(0.5, 3.5), (-3.5, -0.5), (-20.5, 3.5), (-3.5, 20.5), (0.0, 0.0),
                                          (1.0, 0.5)])
def test_the_disturbance_interval_contains_zero_within_20(d_min: float, d_max: float) -> None:
    with pytest.raises(ParameterError, match=r"^disturbance: need -20 <= d_min <= 0 <= d_max <= 20 m/s\^2, "
                                             rf"d_min < d_max, got \[{d_min}, {d_max}\]$") as info:
        DisturbanceParams(d_min, d_max)
    assert info.value.key == "disturbance"


@pytest.mark.parametrize("d_min, d_max", [(-20.0, 20.0), (0.0, 1.0), (-1.0, 0.0)])
def test_the_disturbance_bounds_themselves_are_valid(d_min: float, d_max: float) -> None:
    d = DisturbanceParams(d_min, d_max)
    assert (d.d_min, d.d_max) == (d_min, d_max)


def test_the_disturbance_from_a_mapping() -> None:
    assert DisturbanceParams.from_mapping({"d_min": -2.0, "d_max": 1.0}) == DisturbanceParams(-2.0, 1.0)
    with pytest.raises(ParameterError, match=r"^lead: unknown key\(s\) \['d'\]$") as info:
        DisturbanceParams.from_mapping({"d": 1.0}, where="lead")
    assert info.value.key == "lead"
    with pytest.raises(ParameterError, match=r"^lead must be a mapping$") as info:
        DisturbanceParams.from_mapping(3.0, where="lead")  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == "lead"


# --------------------------------------------------------------------------- the dynamics
# (v_cmd, v_ego, corrected, literal) with tau 0.5, u in [-4, 2]
EGO = [
    (11.0, 10.0, 2.0, 2.0),       # (11 - 10)/0.5 = 2: at u_max
    (10.5, 10.0, 1.0, 1.0),       # inside
    (12.0, 10.0, 2.0, 2.0),       # above u_max: clipped
    (9.0, 10.0, -2.0, -2.0),
    (0.0, 10.0, -4.0, -4.0),      # below u_min: clipped
    (8.0, 10.0, -4.0, -4.0),      # (8 - 10)/0.5 = -4: at u_min
    (0.5, 0.0, 1.0, 0.0),         # standstill: the corrected ego pulls away, the literal one cannot
    (0.0, 0.0, 0.0, 0.0),
    (0.0, -0.1, 0.2, 0.0),        # below 0: the corrected ego may not brake further
    (-1.0, 0.0, 0.0, 0.0),        # a negative command at standstill: held at 0
    (0.0, 0.1, -0.2, -0.2),       # just moving: braking applies
]


@pytest.mark.parametrize("v_cmd, v_ego, corrected, literal", EGO)
def test_the_ego_lag_saturates_and_holds_at_standstill(v_cmd: float, v_ego: float, corrected: float,
                                                       literal: float) -> None:
    assert ego_accel(v_cmd, v_ego, CORRECTED) == pytest.approx(corrected, abs=1e-12)
    assert ego_accel(v_cmd, v_ego, LITERAL) == pytest.approx(literal, abs=1e-12)


def test_the_ego_lag_on_arrays_is_the_scalar_one() -> None:
    v_cmd = np.array([c for c, *_ in EGO])
    v_ego = np.array([e for _, e, *_ in EGO])
    for p, col in ((CORRECTED, 2), (LITERAL, 3)):
        got = ego_accel(v_cmd, v_ego, p)
        assert isinstance(got, np.ndarray) and got.dtype == np.float64
        assert got.tolist() == pytest.approx([row[col] for row in EGO], abs=1e-12)
        assert got.tolist() == [ego_accel(float(c), float(e), p) for c, e in zip(v_cmd, v_ego)]
    # lists and ints are arrays too
    assert ego_accel([11, 0], [10, 0], CORRECTED).tolist() == pytest.approx([2.0, 0.0])


def test_the_lead_cannot_reverse_in_the_corrected_model() -> None:
    assert lead_accel(-2.0, 5.0) == -2.0 and lead_accel(1.5, 5.0) == 1.5
    assert lead_accel(-2.0, 0.0) == 0.0 and lead_accel(1.5, 0.0) == 1.5
    assert lead_accel(-2.0, -1.0) == 0.0 and lead_accel(0.5, -1.0) == 0.5
    assert lead_accel(-2.0, 0.0, "literal") == 0.0 and lead_accel(1.5, 0.0, "literal") == 0.0
    assert lead_accel(-2.0, 0.5, "literal") == -2.0


def test_the_lead_on_arrays_is_the_scalar_one() -> None:
    d = np.array([-2.0, 1.5, -2.0, 1.5, 0.5, -0.5])
    v = np.array([5.0, 5.0, 0.0, 0.0, -1.0, 0.5])
    for model in ("corrected", "literal"):
        got = lead_accel(d, v, model)
        assert got.tolist() == [lead_accel(float(a), float(b), model) for a, b in zip(d, v)]
    assert lead_accel([-2, 1], [0, 0]).tolist() == [0.0, 1.0]


def test_the_lead_speed_that_moves_the_gap() -> None:
    assert lead_speed(3.0) == 3.0 and lead_speed(-1.0) == 0.0 and lead_speed(0.0) == 0.0
    assert lead_speed(-1.0, "literal") == -1.0
    assert lead_speed(np.array([-1.0, 2.0])).tolist() == [0.0, 2.0]
    assert lead_speed(np.array([-1.0, 2.0]), "literal").tolist() == [-1.0, 2.0]


def test_one_speed_step_never_goes_below_zero() -> None:
    assert integrate_speed(10.0, -2.0, 0.5) == 9.0
    assert integrate_speed(1.0, 2.0, 0.25) == 1.5
    assert integrate_speed(0.5, -2.0, 0.5) == 0.0
    assert integrate_speed(1.0, -4.0, 0.1) == pytest.approx(0.6)


def test_floats_in_give_floats_out() -> None:
    # the real-time loop's path: plain floats, no numpy scalars or 0-d arrays
    for v_cmd, v_ego in ((11.0, 10.0), (0.5, 0.0), (0.0, 0.0)):
        assert type(ego_accel(v_cmd, v_ego, CORRECTED)) is float
        assert type(ego_accel(v_cmd, v_ego, LITERAL)) is float
    for d, v in ((-2.0, 5.0), (-2.0, 0.0), (1.5, 0.0)):
        assert type(lead_accel(d, v)) is float and type(lead_accel(d, v, "literal")) is float
    assert type(lead_speed(3.0)) is float and type(lead_speed(-1.0)) is float


def test_a_float_with_an_array_is_the_array_path() -> None:
    v_ego = np.array([0.0, 10.0])
    assert ego_accel(0.5, v_ego, CORRECTED).tolist() == pytest.approx([1.0, -4.0])
    assert ego_accel(np.array([0.5, 11.0]), 0.0, CORRECTED).tolist() == pytest.approx([1.0, 2.0])
    assert lead_accel(-2.0, np.array([0.0, 5.0])).tolist() == [0.0, -2.0]
    assert lead_accel(np.array([-2.0, 1.0]), 0.0).tolist() == [0.0, 1.0]


def test_the_lead_acceleration_of_a_float32_grid_is_double_precision() -> None:
    d = np.array([-2.1, 1.3], dtype=np.float32)
    got = lead_accel(d, np.array([5.0, 0.0]))
    assert got.dtype == np.float64 and got.tolist() == [float(d[0]), float(d[1])]
    assert lead_accel(d, np.array([5.0, 0.0]), "literal").dtype == np.float64


def test_a_lead_slower_than_one_metre_per_second_moves_the_gap() -> None:
    assert lead_speed(0.5) == 0.5 and lead_speed(np.array([0.5])).tolist() == [0.5]


def test_the_default_block_names_in_refusals() -> None:
    with pytest.raises(ParameterError, match=r"^vehicle must be a mapping$") as info:
        VehicleParams.from_mapping(None)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == "vehicle"
    with pytest.raises(ParameterError, match=r"^vehicle: unknown key\(s\) \['x'\]$"):
        VehicleParams.from_mapping({"x": 1})
    with pytest.raises(ParameterError, match=r"^disturbance must be a mapping$") as info:
        DisturbanceParams.from_mapping(None)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == "disturbance"
    with pytest.raises(ParameterError, match=r"^disturbance: unknown key\(s\) \['x'\]$"):
        DisturbanceParams.from_mapping({"x": 1})
