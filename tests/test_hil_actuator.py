"""The HIL's car through the one actuator model: --lag TAU [--dead-time S], and tau_a = theta = 0 as no actuator."""

from __future__ import annotations

import numpy as np
import pytest

from cli_failure_helpers import assert_one_line
from hil.cli import main as hil_main
from fs_ecu.model.config import load_config
from hil.harness import HarnessError, ReplayOptions, actuator_note, resolve_ecu, run_replay
from hil.synthetic import builtin_drive

DRIVE = builtin_drive("hard_brake").excerpt(0, 45)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


def test_zero_lag_and_dead_time_replay_bit_for_bit_as_no_actuator() -> None:
    setup = resolve_ecu("paper")
    plain = run_replay(DRIVE, setup, ReplayOptions())
    zero = run_replay(DRIVE, setup, ReplayOptions(lag_s=0.0, dead_time_s=0.0))
    assert plain.setup["actuator"] is None and zero.setup["actuator"] == {"lag_s": 0.0, "dead_time_s": 0.0}
    assert _same(plain.trace, zero.trace) and plain.events == zero.events
    # the power: a lag or a dead time does change the loop, and each one differently
    lag = run_replay(DRIVE, setup, ReplayOptions(lag_s=0.5))
    dead = run_replay(DRIVE, setup, ReplayOptions(lag_s=0.0, dead_time_s=0.2))
    assert not np.array_equal(lag.trace["v"], plain.trace["v"])
    assert not np.array_equal(dead.trace["v"], plain.trace["v"])
    assert not np.array_equal(dead.trace["v"], lag.trace["v"])


def test_each_vehicle_gets_its_default_actuator() -> None:
    assert ReplayOptions().plant_actuator() is None                                # fs_ecu: the velocity law at once
    assert ReplayOptions(vehicle="toyota_rav4_tss2").plant_actuator() == (0.3, 0.0)
    assert ReplayOptions(vehicle="toyota_rav4_tss2", lag_s=0.0).plant_actuator() == (0.0, 0.0)
    assert ReplayOptions(dead_time_s=0.05).plant_actuator() == (0.0, 0.05)
    assert ReplayOptions(lag_s=0.4, dead_time_s=0.1).plant_actuator() == (0.4, 0.1)


@pytest.mark.parametrize("kwargs, needle", [
    ({"lag_s": -0.1}, "lag_s (--lag) must be in [0, 5] s, got -0.1"),
    ({"lag_s": float("nan")}, "lag_s (--lag)"),
    ({"dead_time_s": -0.05}, "dead_time_s (--dead-time) must be in [0, 1] s, got -0.05"),
    ({"dead_time_s": float("inf")}, "dead_time_s (--dead-time)"),
    ({"dead_time_s": 0.015}, "not a whole number of 0.01 s steps"),
])
def test_bad_actuator_options_are_refused(kwargs, needle) -> None:
    with pytest.raises(HarnessError) as exc:
        ReplayOptions(**kwargs)
    assert needle in str(exc.value)


@pytest.mark.parametrize("argv, needle", [
    (["--lag", "-0.3"], "got -0.3"),
    (["--dead-time", "-0.1"], "got -0.1"),
    (["--dead-time", "0.015"], "--dead-time"),
    (["--lag", "nan"], "--lag"),
])
def test_the_cli_refuses_bad_actuator_options_in_one_line(tmp_path, capsys, argv, needle) -> None:
    rc = hil_main(["replay", "hard_brake", "--out", str(tmp_path / "out"), "--no-plots", "-q", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert_one_line(err, "fs-hil replay: error: ", needle)
    assert not (tmp_path / "out").exists()


def test_a_car_outside_the_profiles_actuator_interval_is_said() -> None:
    paper, lagged, rav4 = load_config("paper"), load_config("paper_lag"), load_config("toyota_rav4_tss2")
    assert actuator_note(ReplayOptions(), paper) is None                         # no actuator, no block
    assert actuator_note(ReplayOptions(lag_s=0.4, dead_time_s=0.1), lagged) is None
    note = actuator_note(ReplayOptions(vehicle="toyota_rav4_tss2"), rav4)       # the RAV4's default 0.3 s lag
    assert note is not None and "lag 0.3 s" in note and "tau_a in [0, 0] s" in note
    note = actuator_note(ReplayOptions(lag_s=0.8), lagged)
    assert note is not None and "lag 0.8 s" in note and "tau_a in [0.2, 0.6] s, dead time <= 0.1 s" in note
    assert actuator_note(ReplayOptions(), lagged) is not None                   # [0.2, 0.6] leaves out no lag


def test_the_cli_says_it_before_the_replay(tmp_path, capsys) -> None:
    rc = hil_main(["replay", "hard_brake@20:30", "--out", str(tmp_path / "out"), "--no-plots",
                   "--original", "none", "--lag", "0.7"])
    err = capsys.readouterr().err
    assert rc == 0
    note = [ln for ln in err.splitlines() if "actuator lag 0.7 s" in ln]
    assert note and err.index(note[0]) < err.index("simulated in")


def test_a_car_outside_the_interval_makes_every_status_outside_certified() -> None:
    """The ECU is told the HIL's car: outside the certified interval its guard sets the certificate aside
    (the HJ rule decides), and every ECU_STATUS on the bus carries OUTSIDE_CERTIFIED; inside, it is used."""
    setup = resolve_ecu("paper_lag")
    drive = builtin_drive("hard_brake").excerpt(0, 20)
    inside = run_replay(drive, setup, ReplayOptions(lag_s=0.4, dead_time_s=0.1))
    outside = run_replay(drive, setup, ReplayOptions(lag_s=1.0, dead_time_s=0.1))
    slow_dead = run_replay(drive, setup, ReplayOptions(lag_s=0.4, dead_time_s=0.2))
    assert inside.setup["certificate"] == "used"
    assert not np.all(inside.trace["fault"].astype(int) & 0x400)
    for res in (outside, slow_dead):
        assert res.setup["certificate"] == "set aside"
        fault = res.trace["fault"][res.trace["t"] >= 0.1]        # from the first ECU_STATUS on
        assert fault.size and np.all(fault.astype(int) & 0x400)
        assert res.trace["engaged"].any()                         # the HJ rule still drives

