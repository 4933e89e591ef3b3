"""Fault injection: hil.faults transformations, and a few closed-loop HIL cases with reaction bounds."""

from __future__ import annotations

import can
import pytest

import reliability_helpers  # noqa: F401  (puts benchmarks/ on sys.path)
from benchmarks.reliability.faultcases import run_fault_cases
from fs_ecu.can.codec import FsCodec, Reject
from hil.faults import Fault, FaultError, FaultInjector


def _bus_pair(injector: FaultInjector, side: str = "sensors") -> tuple[can.BusABC, can.BusABC]:
    import uuid
    ch = f"faults-{uuid.uuid4().hex}"
    a = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    b = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    return injector.hook(side, a), b


def _drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(timeout=0)) is not None:
        out.append(m)
    return out


def _send_stream(tx: can.BusABC, codec: FsCodec, times: list[float]) -> None:
    for t in times:
        tx.send(codec.encode("RADAR_LEAD", {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}, t))


@pytest.mark.parametrize("kind, expect", [
    ("radar_dropout", {"delivered": 5}),          # 10 frames, 5 inside the window
    ("frozen_counter", {Reject.COUNTER: 4}),     # 5 frames with one counter: the first is fine
    ("crc", {Reject.CHECKSUM: 5}),
    ("repeat", {Reject.COUNTER: 5}),
    ("cut_in", {"gap": 3.0}),
])
def test_sensor_faults_change_exactly_the_window(kind: str, expect: dict) -> None:
    inj = FaultInjector([Fault(kind, 0.25, 0.5)], seed=1)
    tx, rx = _bus_pair(inj)
    sender = FsCodec(rx=(), tx=("RADAR_LEAD", "EGO_SPEED"))
    ecu = FsCodec()
    try:
        _send_stream(tx, sender, [k * 0.05 for k in range(10)])
        got = _drain(rx)
        if "delivered" in expect:
            assert len(got) == expect["delivered"] and inj.stats.dropped == 5
            return
        decoded = [ecu.receive(m) for m in got]
        if "gap" in expect:
            gaps = [d[1]["LEAD_GAP"] for d in decoded if d is not None]
            assert gaps.count(3.0) == 5 and gaps.count(30.0) == 5 and ecu.stats.rejected_total == 0
            return
        for reason, n in expect.items():
            assert ecu.stats.rejected[reason] == n, ecu.stats.rejected
    finally:
        tx.shutdown()
        rx.shutdown()


def test_burst_holds_frames_and_releases_them_in_order() -> None:
    inj = FaultInjector([Fault("burst", 0.1, 0.3, target="any")])
    tx, rx = _bus_pair(inj)
    sender = FsCodec(rx=(), tx=("RADAR_LEAD", "EGO_SPEED"))
    try:
        _send_stream(tx, sender, [0.0, 0.05, 0.1, 0.15, 0.2, 0.25])
        assert len(_drain(rx)) == 2                         # 4 frames held
        _send_stream(tx, sender, [0.3])
        burst = _drain(rx)
        ecu = FsCodec()
        assert len(burst) == 5 and all(ecu.receive(m) is not None for m in burst[1:])  # counters still consecutive
    finally:
        tx.shutdown()
        rx.shutdown()


def test_send_error_raises_can_operation_error_in_the_window() -> None:
    inj = FaultInjector([Fault("send_error", 1.0, 2.0)])
    tx, rx = _bus_pair(inj, side="ecu")
    try:
        tx.send(can.Message(timestamp=0.5, arbitration_id=0x1A0, data=bytes(8), is_extended_id=False))
        with pytest.raises(can.CanOperationError):
            tx.send(can.Message(timestamp=1.5, arbitration_id=0x1A0, data=bytes(8), is_extended_id=False))
        assert len(_drain(rx)) == 1 and inj.stats.send_errors == 1
    finally:
        tx.shutdown()
        rx.shutdown()


def test_fault_specs_are_validated() -> None:
    with pytest.raises(FaultError, match="kind"):
        Fault("gremlins", 0, 1)
    with pytest.raises(FaultError, match="t0 < t1"):
        Fault("crc", 2, 1)
    with pytest.raises(FaultError, match="rate"):
        Fault("crc", 0, 1, rate=0)


def test_closed_loop_fault_cases_quick() -> None:
    rows = {r.case: r for r in run_fault_cases(quick=True)}
    for r in rows.values():
        assert r.violations == 0, (r.case, r.examples)
        assert r.lost == 0, (r.case, r.details["frames"], r.details["injector"])
        assert r.details["collisions"] == 0, r.case
    radar = rows["HIL: radar dropout 0.1/2 s"]
    # stale after 3 radar periods (150 ms), disengaged within 2 command periods of that
    assert radar.reaction_max_s is not None and radar.reaction_max_s <= 0.15 + 0.1 + 1e-6
    assert max(radar.details["recoveries_s"]) <= 0.6       # reengage_cycles = 10 at 20 Hz, + one period
    ego = rows["HIL: ego-speed dropout 1 s"]
    assert ego.reaction_max_s is not None and ego.reaction_max_s <= 0.06 + 0.1 + 1e-6
    frozen = rows["HIL: frozen radar counter 2 s"]
    assert frozen.reaction_max_s is not None and frozen.reaction_max_s <= 0.15 + 1e-6
    cut_in = rows["HIL: lead cut-in to 3 m (1.5 s)"]
    assert cut_in.reaction_max_s is not None and cut_in.reaction_max_s <= 0.05 + 1e-6
    solid = rows["HIL: bus.send raising, 3 s solid"]
    assert solid.details["injector"]["send_errors"] >= 60   # 3 s of 20 Hz + 10 Hz frames refused
