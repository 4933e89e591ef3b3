"""hil's re-implementation of panda's Toyota rules against panda's own code, frame for frame.

The re-implementation stays only if it agrees with the real code on every frame: the same TX
verdict, the same RX verdict (a frame the model counts an RX fault on is one the real code calls
invalid) and the same controls_allowed after the frame. Each case below is either a log on which
they agree (a plain test) or one on which they do not (a strict xfail whose reason says why): a
fix to the model turns its xfail into a failure, to be moved to the agreeing cases. The whole
file skips once the re-implementation is gone.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterable
from typing import Any

import can
import pytest

from hil.panda_safety import judge_log, tx_ids, verdicts
from panda_helpers import ECU_IDS, car_log, one_bus, panda_or_skip, record_hil_log, two_bus


def _model_class() -> Any:
    for name in ("hil.vehicles.toyota_rav4_tss2.panda", "hil.panda_toyota"):
        try:
            return importlib.import_module(name).PandaToyota
        except ImportError:
            continue
    return None


MODEL = _model_class()
pytestmark = pytest.mark.skipif(MODEL is None, reason="the re-implementation of panda's Toyota rules is gone")


def disagreements(frames: Iterable[can.Message], **kw: Any) -> list[tuple[float, str, str, tuple, tuple]]:
    """(t, ID, direction, (real ok, real controls), (model ok, model controls)) of every frame they differ on."""
    model = MODEL()
    out = []
    for msg, v in verdicts(frames, panda_or_skip(), **kw):
        if v.tx:
            ok = model.tx(msg)
        else:
            faults = sum(model.rx_faults.values())
            model.rx(msg)
            ok = sum(model.rx_faults.values()) == faults
        if (ok, model.controls_allowed) != (v.ok, v.controls_allowed):
            out.append((round(v.t, 4), f"0x{v.addr:03X}", "tx" if v.tx else "rx",
                        (v.ok, v.controls_allowed), (ok, model.controls_allowed)))
    return out


def _frame(name: str, values: dict[str, float], t: float, *, ecu: bool = False) -> can.Message:
    from opendbc.can.packer import CANPacker
    addr, data, _ = CANPacker("toyota_nodsu_pt_generated").make_can_msg(name, 0, values)
    return can.Message(timestamp=t, arbitration_id=addr, data=data, is_extended_id=False, channel=0, is_rx=not ecu)


def _accel_right_after_gas() -> list[can.Message]:
    """Engaged; the driver's first gas frame (PCM_CRUISE.GAS_RELEASED 0), then ACC_CONTROL asks 0.5 m/s^2."""
    return car_log(duration=3.5) + [
        _frame("PCM_CRUISE", {"CRUISE_ACTIVE": 1, "GAS_RELEASED": 0, "CRUISE_STATE": 8}, 3.51),
        _frame("ACC_CONTROL", {"ACCEL_CMD": 0.5, "PERMIT_BRAKING": 1}, 3.511, ecu=True)]


def _extended_acc() -> list[can.Message]:
    msg = _frame("ACC_CONTROL", {"ACCEL_CMD": 0.0, "PERMIT_BRAKING": 1}, 3.511, ecu=True)
    msg.is_extended_id = True
    return car_log(duration=3.5) + [msg]


def _differ(reason: str) -> Any:
    return pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)


Scene = Callable[[], list[can.Message]]
CASES = [
    pytest.param(lambda: car_log(), id="engaged"),
    pytest.param(lambda: car_log(gas=((4.0, 5.0),), accel=lambda t: 0.5 if t >= 3 else 0.0), id="gas"),
    pytest.param(lambda: car_log(cruise=((3.0, 4.0), (5.0, math.inf)), brake=((4.0, 4.5),)), id="brake"),
    pytest.param(lambda: car_log(accel=lambda t: 2.5), id="accel_above_range"),
    pytest.param(lambda: car_log(accel=lambda t: -4.0), id="accel_below_range"),
    pytest.param(lambda: car_log(bad_checksum={"PCM_CRUISE": ((4.0, 4.5),)}), id="bad_checksum_pcm"),
    pytest.param(lambda: car_log(bad_checksum={"STEER_TORQUE_SENSOR": ((4.0, 4.5),)}), id="bad_checksum_eps"),
    pytest.param(lambda: car_log(tracks_bus=0), id="tracks_on_bus_0", marks=_differ(
        "relay malfunction: the model has no buses, so 0x191 on bus 0 blocks nothing")),
    pytest.param(lambda: car_log(camera_lta=True), id="camera_lta_on_bus_0", marks=_differ(
        "relay malfunction: the model never sees the stock camera's STEERING_LTA as one")),
    pytest.param(lambda: car_log(silent={"BRAKE_MODULE": ((3.5, 5.0),)}), id="silent_brake_module", marks=_differ(
        "lag: the model tests every frame (max(10 periods, 1 s) after the last), panda at its 1 Hz tick only")),
    pytest.param(_accel_right_after_gas, id="accel_on_the_first_gas_frame", marks=_differ(
        "gas: panda's gas_pressed_prev is the gas of the last frame; the model's lags one checked frame, so "
        "it passes the first accel after the driver presses the gas")),
    pytest.param(lambda: car_log(steer=lambda t: 10.0 if t >= 3.0 else 0.0), id="steer_torque_10", marks=_differ(
        "steering: panda allows LKA torque within its rate/torque limits while engaged; the model blocks any "
        "steer request (stricter: fs-ecu never steers)")),
    pytest.param(_extended_acc, id="extended_id_acc_control", marks=_differ(
        "IDs: panda's whitelist compares address, bus and length; the model also refuses an extended ID")),
]


@pytest.mark.parametrize("scene", CASES)
def test_the_model_agrees_with_panda_frame_for_frame(scene: Scene) -> None:
    frames = scene()
    assert judge_log(frames, panda_or_skip()).rx_frames > 0
    diff = disagreements(frames)
    assert not diff, (len(diff), diff[:5])


@pytest.fixture(scope="module")
def hil_log(tmp_path_factory: pytest.TempPathFactory) -> list[can.Message]:
    panda_or_skip()
    return record_hil_log(str(tmp_path_factory.mktemp("hil") / "rav4.asc"))


@pytest.mark.parametrize("bus_of", [
    pytest.param(two_bus, id="hil_two_buses"),
    pytest.param(one_bus, id="hil_one_bus", marks=_differ(
        "relay malfunction: the HIL's tracks on panda's bus 0 (TRACK_B_1 = 0x191) block every ECU frame from "
        "2 s on; the model passes them")),
])
def test_the_model_agrees_on_the_hils_log(hil_log: list[can.Message], bus_of: Callable[[can.Message], int]) -> None:
    diff = disagreements(hil_log, bus_of=bus_of, is_tx=tx_ids(ECU_IDS))
    assert not diff, (len(diff), diff[:5])
