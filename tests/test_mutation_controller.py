"""The FollowerStopper's parameters, law and fallback, each rule pinned so a wrong line fails a test.

Written against the survivors of ``python -m benchmarks.mutation --modules controller``: every refusal
names its key and says why in one line, the boundaries the validation draws are where the docstrings say,
the law's terms use their own alpha, and the array path is the scalar law in double precision.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fs_ecu.model.controller import (ORIGINAL_H, MODIFIED_H, FallbackParams, FollowerStopperParams,
                                     ParameterError, controller_command, controller_from_mapping,
                                     fallback_brake, fallback_law, follower_stopper, fs_law)


def _refusal(match: str, **kwargs: object) -> ParameterError:
    with pytest.raises(ParameterError, match=match) as info:
        FollowerStopperParams(**kwargs)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    return info.value


def test_a_parameter_error_is_its_reason_with_an_empty_key_by_default() -> None:
    e = ParameterError("omega is wrong")
    assert (str(e), e.reason, e.key) == ("omega is wrong", "omega is wrong", "")
    e = ParameterError("r must be > 0", key="controller.r")
    assert (str(e), e.reason, e.key) == ("r must be > 0", "r must be > 0", "controller.r")


@pytest.mark.parametrize("name", ["omega", "alpha", "h"])
def test_a_triple_that_is_not_three_finite_numbers_is_refused_by_name(name: str) -> None:
    e = _refusal(rf"^{name} must be a list of 3 numbers, got 3\.0$", **{name: 3.0})
    assert e.key == name and e.reason == str(e)
    e = _refusal(rf"^{name} must contain numbers, got \['a', 'b', 'c'\]$", **{name: ["a", "b", "c"]})
    assert e.key == name and e.reason == str(e)
    e = _refusal(rf"^{name} must have exactly 3 values, got 2$", **{name: (1.0, 2.0)})
    assert e.key == name and e.reason == str(e)
    e = _refusal(rf"^{name} must be finite, got \(1\.0, nan, 2\.0\)$", **{name: (1.0, math.nan, 2.0)})
    assert e.key == name and e.reason == str(e)


def test_the_checked_triples_and_r_are_stored_as_floats() -> None:
    p = FollowerStopperParams(omega=[4, 5, 6], alpha=[2, 1, 1], h=[0, 1, 2], r=25)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert (p.omega, p.alpha, p.h, p.r) == ((4.0, 5.0, 6.0), (2.0, 1.0, 1.0), (0.0, 1.0, 2.0), 25.0)
    assert all(type(v) is float for v in (*p.omega, *p.alpha, *p.h, p.r))
    assert type(p.omega) is tuple and type(p.alpha) is tuple and type(p.h) is tuple


@pytest.mark.parametrize("r", [True, "30"])
def test_r_of_the_wrong_type_is_refused(r: object) -> None:
    e = _refusal(rf"^r must be a number, got {r!r}$", r=r)
    assert e.key == "r"


def test_r_that_is_not_a_number_is_refused() -> None:
    e = _refusal(r"^r must be a number, got None$", r=None)
    assert e.key == "r" and e.reason == str(e)


@pytest.mark.parametrize("r", [0.0, -1.0, math.inf, math.nan])
def test_r_must_be_finite_and_positive(r: float) -> None:
    e = _refusal(rf"^r must be > 0, got {r!r}$", r=r)
    assert e.key == "r"


def test_a_small_positive_r_is_a_valid_set_speed() -> None:
    assert FollowerStopperParams(r=0.5).r == 0.5


@pytest.mark.parametrize("omega", [(4.5, 4.5, 6.0), (4.5, 6.0, 6.0), (5.0, 4.5, 6.0)])
def test_omega_must_increase_strictly(omega: tuple[float, float, float]) -> None:
    e = _refusal(r"^omega must be strictly increasing, got \(", omega=omega)
    assert e.key == "omega"


def test_omega_must_be_non_negative_but_may_start_at_zero() -> None:
    e = _refusal(r"^omega must be non-negative, got \(-1\.0, 5\.25, 6\.0\)$", omega=(-1.0, 5.25, 6.0))
    assert e.key == "omega"
    assert FollowerStopperParams(omega=(0.0, 5.25, 6.0)).omega[0] == 0.0
    assert FollowerStopperParams(omega=(0.5, 5.25, 6.0)).omega[0] == 0.5


def test_alpha_must_be_positive() -> None:
    e = _refusal(r"^alpha must be > 0, got \(1\.5, 1\.0, 0\.0\)$", alpha=(1.5, 1.0, 0.0))
    assert e.key == "alpha"


@pytest.mark.parametrize("alpha", [(1.0, 1.5, 0.5), (1.5, 0.5, 1.0), (1.0, 0.5, 1.0)])
def test_alpha_must_not_increase(alpha: tuple[float, float, float]) -> None:
    e = _refusal(r"^alpha must be non-increasing so that x_1 < x_2 < x_3, got \(", alpha=alpha)
    assert e.key == "alpha"


def test_equal_alphas_and_equal_hs_are_allowed() -> None:
    p = FollowerStopperParams(alpha=(1.0, 1.0, 1.0), h=(0.4, 0.4, 0.4))
    assert p.alpha == (1.0, 1.0, 1.0) and p.h == (0.4, 0.4, 0.4)


@pytest.mark.parametrize("h", [(1.0, 0.5, 2.0), (0.4, 1.8, 1.2)])
def test_h_must_not_decrease(h: tuple[float, float, float]) -> None:
    e = _refusal(r"^h must be non-decreasing, got \(", h=h)
    assert e.key == "h"


def test_h_must_be_non_negative_and_zero_is_the_original() -> None:
    e = _refusal(r"^h must be non-negative, got \(-0\.1, 1\.2, 1\.8\)$", h=(-0.1, 1.2, 1.8))
    assert e.key == "h"
    assert FollowerStopperParams(h=(0.0, 1.2, 1.8)).h[0] == 0.0


def test_the_two_named_controllers() -> None:
    orig, mod = FollowerStopperParams.original(), FollowerStopperParams.modified()
    assert (orig.h, orig.name) == (ORIGINAL_H, "original_followerstopper")
    assert (mod.h, mod.name) == (MODIFIED_H, "modified_followerstopper")
    assert orig.omega == mod.omega == (4.5, 5.25, 6.0) and orig.r == mod.r == 30.0


def test_the_metadata_is_every_parameter_by_name() -> None:
    assert FollowerStopperParams.modified().to_meta() == {
        "name": "modified_followerstopper", "omega": [4.5, 5.25, 6.0], "alpha": [1.5, 1.0, 0.5],
        "h": [0.4, 1.2, 1.8], "r": 30.0}
    assert FallbackParams().to_meta() == {"name": "fallback_brake", "decel": 5.3, "tau": 0.1, "r": 30.0,
                                          "hold_s": 0.05}


# --------------------------------------------------------------------------- the fallback's parameters
@pytest.mark.parametrize("key", ["decel", "tau", "r", "hold_s"])
def test_a_fallback_parameter_of_the_wrong_type_is_refused(key: str) -> None:
    for bad in (True, "1"):
        with pytest.raises(ParameterError, match=rf"^fallback\.{key} must be a number, got {bad!r}$") as info:
            FallbackParams(**{key: bad})  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
        assert info.value.key == key
    with pytest.raises(ParameterError, match=rf"^fallback\.{key} must be a number, got None$") as info:
        FallbackParams(**{key: None})  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == key and info.value.reason == str(info.value)


@pytest.mark.parametrize("key", ["decel", "tau", "r"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf])
def test_decel_tau_and_r_must_be_positive(key: str, bad: float) -> None:
    with pytest.raises(ParameterError, match=rf"^fallback\.{key} must be > 0, got {bad!r}$") as info:
        FallbackParams(**{key: bad})  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == key


@pytest.mark.parametrize("bad", [-0.01, 1.01, 1.5, math.nan])
def test_the_hold_is_between_zero_and_one_second(bad: float) -> None:
    with pytest.raises(ParameterError, match=rf"^fallback\.hold_s must be in \[0, 1\] s, got {bad!r}$") as info:
        FallbackParams(hold_s=bad)
    assert info.value.key == "hold_s"


@pytest.mark.parametrize("hold", [0.0, 1.0])
def test_a_hold_of_zero_or_one_second_is_allowed(hold: float) -> None:
    assert FallbackParams(hold_s=hold).hold_s == hold
    assert FallbackParams(hold_s=hold).offset == pytest.approx(5.3 * (0.1 + hold))


def test_the_fallback_parameters_are_stored_as_floats() -> None:
    p = FallbackParams(decel=3, tau=1, r=20, hold_s=0)  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert (p.decel, p.tau, p.r, p.hold_s) == (3.0, 1.0, 20.0, 0.0)
    assert all(type(v) is float for v in (p.decel, p.tau, p.r, p.hold_s))


# --------------------------------------------------------------------------- the law
def test_a_slightly_positive_relative_speed_adds_no_braking_term() -> None:
    p = FollowerStopperParams.original()
    # v_rel* = min(v_rel, 0) = 0 for v_rel = 0.5: x1 = omega1 = 4.5, x2 = 5.25; v = 10.5
    v, region = fs_law(5.0, 0.5, 10.0, p.law)
    assert region == 1 and v == pytest.approx(10.5 * 0.5 / 0.75, abs=1e-12)


def test_a_lead_slower_than_one_metre_per_second_still_sets_the_speed() -> None:
    p = FollowerStopperParams.original()
    # v_lead = 0.5 m/s: v = 0.5; region 1 halfway between x1 = 4.5 + 0.25/3 and x2 = 5.25 + 0.125
    x1, x2 = 4.5 + 0.25 / 3.0, 5.25 + 0.125
    v, region = fs_law((x1 + x2) / 2, -0.5, 1.0, p.law)
    assert region == 1 and v == pytest.approx(0.25, abs=1e-12)


def test_the_third_switching_gap_uses_one_over_two_alpha3() -> None:
    p = FollowerStopperParams(alpha=(2.0, 1.0, 0.25), h=ORIGINAL_H)
    # rel = -2: x2 = 5.25 + 4/2 = 7.25, x3 = 6 + 4/0.5 = 14 (alpha3 = 0.25); v = ego + rel = 8
    v, region = fs_law(10.625, -2.0, 10.0, p.law)
    assert region == 2 and v == pytest.approx(8.0 + 22.0 * (10.625 - 7.25) / (14.0 - 7.25), abs=1e-12)
    assert fs_law(13.9, -2.0, 10.0, p.law)[1] == 2 and fs_law(14.1, -2.0, 10.0, p.law)[1] == 3


def test_the_fallback_commands_small_speeds_as_they_are() -> None:
    assert fallback_law(1.0, 0.5) == 0.5
    assert fallback_law(0.4, 0.5) == 0.0
    assert fallback_law(math.nan, 0.5) == 0.0


def test_the_array_path_answers_float64_commands_and_int8_regions_of_the_scalar_law() -> None:
    p = FollowerStopperParams.modified()
    gap = np.array([8.1, 10.1, 15.1], dtype=np.float32)
    rel = np.array([-1.3, -0.7, -2.9], dtype=np.float32)
    ego = np.array([3.7, 4.1, 2.3], dtype=np.float32)
    v, region = follower_stopper(gap, rel, ego, p)
    want = [fs_law(float(g), float(r), float(e), p.law) for g, r, e in zip(gap, rel, ego)]
    assert v.dtype == np.float64 and region.dtype == np.int8
    assert [(float(a), int(b)) for a, b in zip(v, region)] == want
    assert {int(b) for b in region} == {1, 2}


def test_the_fallback_over_a_grid_takes_the_broadcast_shape_of_all_three_arguments() -> None:
    p = FallbackParams()
    gap = np.array([5.0, 10.0, 20.0])
    ego = np.array([10.0])
    for call in (fallback_brake, controller_command):
        v, region = call(gap, 0.0, ego, p)
        assert v.shape == (3,) and region.shape == (3,)
        assert v.tolist() == [10.0 - p.offset] * 3 and region.tolist() == [0, 0, 0]
        v, region = call(10.0, np.zeros((2, 1)), ego, p)
        assert v.shape == (2, 1) and region.dtype == np.int8


def test_the_fallback_on_floats_answers_with_floats() -> None:
    v, region = fallback_brake(1.0, 2.0, 10.0, FallbackParams())
    assert type(v) is float and v == 10.0 - 5.3 * 0.15 and region == 0


# --------------------------------------------------------------------------- from a config block
def test_a_block_that_is_not_a_mapping_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"^controller must be a mapping, got list$") as info:
        controller_from_mapping([1, 2])  # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert info.value.key == "controller" and info.value.reason == str(info.value)


def test_a_name_that_is_not_a_string_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"^ctl\.name must be a string, got 3$") as info:
        controller_from_mapping({"name": 3}, where="ctl")
    assert info.value.key == "ctl.name" and info.value.reason == str(info.value)


def test_a_block_without_a_name_is_the_modified_followerstopper() -> None:
    p = controller_from_mapping({})
    assert isinstance(p, FollowerStopperParams) and p.name == "modified_followerstopper"
    assert p == FollowerStopperParams.modified()


def test_the_name_of_a_followerstopper_block_is_kept() -> None:
    p = controller_from_mapping({"name": "original_followerstopper", "h": [0, 0, 0]})
    assert isinstance(p, FollowerStopperParams) and p.name == "original_followerstopper"
    assert p == FollowerStopperParams.original()


def test_every_fallback_key_is_read() -> None:
    p = controller_from_mapping({"name": "fallback_brake", "decel": 4.0, "tau": 0.2, "r": 20.0, "hold_s": 0.1})
    assert p == FallbackParams(decel=4.0, tau=0.2, r=20.0, hold_s=0.1)


def test_an_unknown_key_is_refused_naming_it() -> None:
    with pytest.raises(ParameterError, match=r"^ctl: unknown key\(s\) \['omega'\] for fallback_brake$") as info:
        controller_from_mapping({"name": "fallback_brake", "omega": [1, 2, 3]}, where="ctl")
    assert info.value.key == "ctl" and info.value.reason == str(info.value)
    with pytest.raises(ParameterError, match=r"^ctl: unknown key\(s\) \['decel'\]$") as info:
        controller_from_mapping({"decel": 3.0}, where="ctl")
    assert info.value.key == "ctl"


def test_a_bad_value_is_refused_under_the_blocks_name() -> None:
    with pytest.raises(ParameterError, match=r"^ctl\.fallback\.tau must be > 0, got -1\.0$") as info:
        controller_from_mapping({"name": "fallback_brake", "tau": -1.0}, where="ctl")
    assert info.value.key == "ctl.tau" and info.value.reason == str(info.value)
    with pytest.raises(ParameterError, match=r"^ctl\.r must be > 0, got -1\.0$") as info:
        controller_from_mapping({"r": -1.0}, where="ctl")
    assert info.value.key == "ctl.r" and info.value.reason == str(info.value)
