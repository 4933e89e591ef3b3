"""The vehicle side: real frames to a real EcuNode over python-can's virtual bus, and the accounting."""

from __future__ import annotations

import can
import pytest

from fs_ecu.can.codec import Reject
from fs_ecu.ecu.node import EcuNode
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.model.config import load_config
from hil.vehicle_side import BusPair, FsVehicleSide, PeriodError, sensor_periods


def _run(side: FsVehicleSide, node: EcuNode, seconds: float = 1.0) -> list[tuple[str, dict]]:
    got = []
    for k in range(int(round(seconds / 0.01)) + 1):
        t = k * 0.01
        if k % 2 == 0:
            side.send_ego(10.0, t)
        if k % 5 == 0:
            side.send_radar(30.0, 0.0, 1, t)
        node.service(t)
        while (res := side.recv()) is not None:
            got.append(res)
    return got


def test_frames_reach_the_ecu_and_its_commands_come_back() -> None:
    with BusPair.open(prefix="vs-test") as buses:
        cfg = load_config("paper")
        node = EcuNode(buses.ecu, cfg, None, allow_unverified=True, interface=FsEcuInterface(cfg))
        side = FsVehicleSide(buses.car)
        got = _run(side, node)
        node.shutdown(1.02)
        side.drain()
        frames = side.accounting(node.codec.stats)
    cmds = [s for n, s in got if n == "CRUISE_CMD"]
    assert len(cmds) >= 19 and cmds[-1]["ENGAGED"] == 1              # 20 Hz, engaged after settling
    assert {n for n, _ in got} == {"CRUISE_CMD", "ECU_STATUS"}
    assert node.codec.stats.rejected_total == 0                      # counters and CRC as the ECU expects
    assert frames["to_ecu"]["sent"] == {"EGO_SPEED": 51, "RADAR_LEAD": 21}
    assert frames["lost"] == 0 and frames["rejected"] == 0
    assert frames["sent"] == frames["received"]


def test_corrupted_frames_are_counted_and_rejected() -> None:
    def flip_radar(msg: can.Message) -> bool:
        if msg.arbitration_id != side.codec.frame_id("RADAR_LEAD"):
            return False
        msg.data[0] ^= 0x01
        return True

    with BusPair.open(prefix="vs-test") as buses:
        cfg = load_config("paper")
        node = EcuNode(buses.ecu, cfg, None, allow_unverified=True, interface=FsEcuInterface(cfg))
        side = FsVehicleSide(buses.car, corrupt=flip_radar)
        got = _run(side, node, 0.5)
        frames = side.accounting(node.codec.stats)
    assert side.corrupted == 11 and node.codec.stats.rejected[Reject.CHECKSUM] == 11
    assert frames["to_ecu"]["lost"] == 0
    assert all(s["ENGAGED"] == 0 for n, s in got if n == "CRUISE_CMD")   # no valid radar: never engaged


class _Refusing(can.BusABC):
    def __init__(self) -> None:
        super().__init__(channel="refusing")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("bus off")

    def _recv_internal(self, timeout: float | None):
        return None, False


def test_a_refused_send_is_counted_and_reported() -> None:
    heard = []
    side = FsVehicleSide(_Refusing(), on_tx_error=lambda t, exc: heard.append((t, str(exc))))
    try:
        assert side.send_ego(5.0, 0.25) is None
    finally:
        side.bus.shutdown()
    assert side.tx_errors == 1 and side.sent["EGO_SPEED"] == 0 and heard == [(0.25, "bus off")]
    assert side.accounting()["lost"] is None          # no ECU counts: not observable


def test_hook_wraps_both_endpoints_and_sensor_periods_are_checked() -> None:
    seen = []
    with BusPair.open(prefix="vs-test", hook=lambda side, bus: seen.append(side) or bus):
        pass
    assert seen == ["sensors", "ecu"]
    cfg = load_config("paper")
    assert sensor_periods(cfg, 0.01) == (2, 5)
    with pytest.raises(PeriodError, match="ecu.ego_period_s"):
        sensor_periods(cfg, 0.03)


def test_drain_returns_by_its_deadline_while_an_external_ecu_keeps_sending() -> None:
    # An ECU in another process never falls silent: a drain waiting for a quiet bus never returned
    # (the RAV4 two-process replay hung after its drive). `until` bounds it by the wall clock.
    import threading
    import time

    with BusPair.open(prefix="vs-chatty") as buses:
        cfg = load_config("paper")
        node = EcuNode(buses.ecu, cfg, None, allow_unverified=True, interface=FsEcuInterface(cfg))
        side = FsVehicleSide(buses.car)
        stop = threading.Event()

        def chatter() -> None:
            t = 0.0
            while not stop.is_set():
                node.service(t)             # CRUISE_CMD at 20 Hz, ECU_STATUS at 10 Hz
                t += 0.005
                time.sleep(0.002)

        th = threading.Thread(target=chatter, daemon=True)
        th.start()
        try:
            time.sleep(0.1)
            t0 = time.monotonic()
            n = side.drain(timeout=0.05, until=t0 + 0.3)
            took = time.monotonic() - t0
        finally:
            stop.set()
            th.join(timeout=5)
    assert n > 0                                     # it did receive the frames in flight
    assert took < 0.3 + 0.05 + 0.5                   # and returned (one recv timeout past `until`, plus slack)
