"""Every frame fs-ecu sends the RAV4, rebuilt with opendbc's own packing functions for the same situation.

A HIL log (the demo drive: engaged at 3 s, gas at 15-17 s, a brake at 25 s) is read back; for each
ACC_CONTROL, STEERING_LKA, STEERING_LTA and LKAS_HUD frame the ECU sent, opendbc's
``toyotacan.create_*`` (with opendbc's CANPacker) builds the frame openpilot's carcontroller would
send in that situation: the car's state from the log's own frames up to that instant (PCM_CRUISE,
SPEED), the radar's view from the run's trace, and openpilot's rules (its rate limit on ACCEL_CMD,
PERMIT_BRAKING's hysteresis, MINI_CAR below 12 m/s, the standstill latch, BARRIERS while enabled,
TWO_BEEPS on a cancel). Signal by signal, every difference must be one of :data:`DELIBERATE`
(docs/toyota_rav4.md lists them with their reasons); anything else fails.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pytest

pytest.importorskip("opendbc")

from fs_ecu.can.opendbc_dbc import load_opendbc  # noqa: E402
from fs_ecu.vehicles.toyota_rav4_tss2.values import LOW_SPEED_LEAD_MPS, PT_DBC  # noqa: E402
from hil.drives import load_drive  # noqa: E402
from hil.harness import ReplayOptions, resolve_ecu, run_replay  # noqa: E402
from hil.vehicles.toyota_rav4_tss2.loop import DriverScript  # noqa: E402

#: openpilot's ACCEL_CMD rate limit, both ways (carcontroller ACCEL_WINDUP/WINDDOWN_LIMIT at 33 Hz)
OP_ACCEL_STEP = 4.0 * 0.01 * 3


@dataclass
class Situation:
    t: float
    v_ego: float             # m/s, the car's SPEED
    cruise_active: bool      # PCM_CRUISE.CRUISE_ACTIVE
    cruise_state: int
    lead_visible: bool       # the HIL's radar sees the lead (the trace)
    engaged: bool            # the car under the ECU (the trace: cruise on, feet off)
    cruise_changed_at: float = -1.0   # when CRUISE_ACTIVE last changed
    last_cancel_at: float = -1.0      # the last ACC_CONTROL with CANCEL_REQ (openpilot's rule)


Allowed = Callable[[Situation, float, float], bool]   # (situation, ours, openpilot's) -> the difference is the deliberate one
#: (message, signal) -> (why, when the difference is that one). docs/toyota_rav4.md has the same list.
DELIBERATE: dict[tuple[str, str], tuple[str, Allowed]] = {
    ("ACC_CONTROL", "ACCEL_CMD"): (
        "falls are not rate-limited: the fallback's guarantee needs immediate braking authority (the "
        "certificate models the request applied at once); rises are limited as openpilot's",
        lambda s, ours, op: ours < op),
    ("ACC_CONTROL", "MINI_CAR"): (
        "above 12 m/s the lead bit is fs-ecu's own lead selection (hysteresis over the radar's tracks), "
        "not the trace's visibility: they differ at an acquisition or loss",
        lambda s, ours, op: s.v_ego >= LOW_SPEED_LEAD_MPS),
    ("ACC_CONTROL", "RELEASE_STANDSTILL"): (
        "in standstill (CRUISE_STATE 7) ACCEL_CMD is held at 0 until the PCM releases; RELEASE_STANDSTILL "
        "follows the core's request, as openpilot's follows its own, but the frame cannot show it",
        lambda s, ours, op: s.cruise_state == 7 and ours == 1),
    ("LKAS_HUD", "BARRIERS"): (
        "the hand-over as of the last command cycle: up to one 30 ms cycle behind a change of the PCM's cruise",
        lambda s, ours, op: s.t - s.cruise_changed_at <= 0.03 + 1e-6),
    ("LKAS_HUD", "TWO_BEEPS"): (
        "the next 5 Hz LKAS_HUD after a cancel carries TWO_BEEPS (openpilot sends one at once; the "
        "node's periodic outputs keep their schedule)",
        lambda s, ours, op: ours == 1 and s.t - s.last_cancel_at <= 0.2 + 1e-6),
    ("ACC_CONTROL", "PERMIT_BRAKING"): (
        "the hysteresis runs on the ACCEL_CMD sent; after an unlimited fall it switches a frame earlier",
        lambda s, ours, op: ours == 1),
}


def _log_and_trace(tmp: Path) -> tuple[list[can.Message], dict[str, np.ndarray]]:
    path = tmp / "rav4.asc"
    opt = ReplayOptions(vehicle="toyota_rav4_tss2", log_path=str(path),
                        driver=DriverScript(gas=((15.0, 17.0),), brake=(25.0,)))
    res = run_replay(load_drive("demo@0:40"), resolve_ecu("toyota_rav4_tss2", "default"), opt)
    assert res.frames["lost"] == 0
    tr = res.trace
    tr = {k: np.asarray(v) for k, v in tr.items()}
    tr["t"] = tr["t"] - tr["t"][0]
    return list(can.LogReader(str(path))), tr


@pytest.fixture(scope="module")
def hil(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[can.Message], dict[str, np.ndarray]]:
    return _log_and_trace(tmp_path_factory.mktemp("op"))


def _rebuild(frames: list[can.Message], tr: dict[str, np.ndarray]):
    """(name, ours, openpilot's, situation) for every frame the ECU sent, in order."""
    from opendbc.can.packer import CANPacker
    from opendbc.car.structs import CarParams
    from opendbc.car.toyota import toyotacan

    db = load_opendbc(PT_DBC)
    packer = CANPacker(PT_DBC)
    names = {db.get_message_by_name(n).frame_id: n for n in ("ACC_CONTROL", "STEERING_LKA", "STEERING_LTA", "LKAS_HUD")}
    v_ego, cruise, state, changed = 0.0, False, 0, -1.0
    prev_accel, permit, standstill_req = 0.0, True, False
    cancelling = faulted = False
    last_cancel_t = -1.0
    for msg in frames:
        if msg.is_rx:                       # the car's: the situation as of now
            if msg.channel == 0 and msg.arbitration_id == 0x0B4:
                v_ego = db.decode_message(0x0B4, msg.data)["SPEED"] / 3.6
            elif msg.channel == 0 and msg.arbitration_id == 0x1D2:
                d = db.decode_message(0x1D2, msg.data, decode_choices=False)
                if bool(d["CRUISE_ACTIVE"]) != cruise:
                    changed = msg.timestamp
                cruise, state = bool(d["CRUISE_ACTIVE"]), int(d["CRUISE_STATE"])
            continue
        name = names[msg.arbitration_id]
        k = min(int(np.searchsorted(tr["t"], msg.timestamp + 1e-9)) - 1, tr["t"].size - 1)
        s = Situation(msg.timestamp, v_ego, cruise, state, bool(tr["visible"][k]), bool(tr["engaged"][k] == 1),
                      changed, last_cancel_t)
        ours = db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)
        if name == "ACC_CONTROL":
            req = float(ours["ACCEL_CMD"])
            # the situation: fs-ecu's fault (its first CANCEL_REQ); openpilot's rule: cancel on every
            # frame from then while the PCM's cruise is active
            if ours["CANCEL_REQ"] and not faulted:
                faulted, last_cancel_t = True, s.t
            if not s.cruise_active:
                faulted = False
            cancel = faulted and s.cruise_active
            cancelling = cancel
            if cancel:
                last_cancel_t = s.t
            long_active = s.cruise_active and req != 0.0
            accel = min(max(req, prev_accel - OP_ACCEL_STEP), prev_accel + OP_ACCEL_STEP) if long_active else req
            prev_accel = req
            if accel > 0:
                standstill_req = False
            if accel <= 0 and s.cruise_state == 7:
                standstill_req = True
            if accel < 0.2 or not long_active:
                permit = True
            elif accel > 0.3:
                permit = False
            lead = s.lead_visible or s.v_ego < LOW_SPEED_LEAD_MPS
            _, data, _ = toyotacan.create_accel_command(packer, accel, cancel, permit, standstill_req, lead, 1,
                                                        False, 0)
        elif name == "STEERING_LKA":
            _, data, _ = toyotacan.create_steer_command(packer, 0, False)
        elif name == "STEERING_LTA":
            _, data, _ = toyotacan.create_lta_steer_command(packer, CarParams.SteerControlType.torque, 0.0, False,
                                                            int(ours["COUNTER"]), 0)
        else:
            # openpilot is enabled while the PCM's cruise is (a gas press does not end it)
            _, data, _ = toyotacan.create_ui_command(packer, False, cancelling, False, False, False, False,
                                                     s.cruise_active, {})
        yield name, ours, db.decode_message(msg.arbitration_id, data, decode_choices=False), msg, data, s


def _compare(frames: list[can.Message], tr: dict[str, np.ndarray]) -> tuple[Counter, Counter, Counter, list]:
    """(frames seen, byte-identical, deliberate differences, unexplained ones) by message."""
    seen: Counter = Counter()
    deliberate: Counter = Counter()
    identical: Counter = Counter()
    unexplained = []
    for name, ours, op, msg, data, s in _rebuild(frames, tr):
        seen[name] += 1
        diff = {sig for sig in ours if ours[sig] != op[sig] and sig != "CHECKSUM"}
        if not diff:
            assert bytes(msg.data) == data, (name, s.t)          # same signals: the same bytes
            identical[name] += 1
            continue
        for sig in diff:
            rule = DELIBERATE.get((name, sig))
            if rule is not None and rule[1](s, float(ours[sig]), float(op[sig])):
                deliberate[(name, sig)] += 1
            else:
                unexplained.append((round(s.t, 3), name, sig, ours[sig], op[sig], s))
    return seen, identical, deliberate, unexplained


def test_every_frame_is_openpilots_or_a_listed_difference(hil) -> None:
    frames, tr = hil
    seen, identical, deliberate, unexplained = _compare(frames, tr)
    assert not unexplained, unexplained[:10]
    # every kind of frame was there at openpilot's rates over the 40 s; most frames byte-identical
    assert abs(seen["ACC_CONTROL"] - 40 / 0.03) < 5 and abs(seen["STEERING_LKA"] - 4000) < 5
    assert abs(seen["STEERING_LTA"] - 2000) < 5 and abs(seen["LKAS_HUD"] - 200) < 3
    assert identical["STEERING_LKA"] == seen["STEERING_LKA"] and identical["STEERING_LTA"] == seen["STEERING_LTA"]
    assert identical["LKAS_HUD"] + deliberate[("LKAS_HUD", "BARRIERS")] == seen["LKAS_HUD"]
    assert identical["ACC_CONTROL"] > 0.9 * seen["ACC_CONTROL"], (identical, deliberate)


def test_the_comparison_fails_on_an_unlisted_difference(hil) -> None:
    """The check can fail: one ACC_CONTROL with MINI_CAR cleared at low speed (at 22 s the car stands
    behind the stopped lead) is a frame openpilot would not send, and no listed difference covers it."""
    frames, tr = hil
    db = load_opendbc(PT_DBC)
    acc = db.get_message_by_name("ACC_CONTROL")
    changed, done = [], False
    for m in frames:
        if not done and not m.is_rx and m.arbitration_id == acc.frame_id and m.timestamp >= 22.0:
            sig = db.decode_message(acc.frame_id, m.data, decode_choices=False)
            m = can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id, is_rx=False, channel=0,
                            data=acc.encode({**sig, "MINI_CAR": 0}), is_extended_id=False)
            done = True
        changed.append(m)
    unexplained = _compare(changed, tr)[3]
    assert done and [(u[1], u[2]) for u in unexplained] == [("ACC_CONTROL", "MINI_CAR")]
