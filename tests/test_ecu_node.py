"""EcuNode on python-can's virtual bus: real encoded frames in, decoded command frames out."""

from __future__ import annotations

import math

import can
import pytest

from can.interfaces.virtual import VirtualBus

from fs_ecu.can.codec import FsCodec, Reject
from fs_ecu.model.controller import follower_stopper
from fs_ecu.ecu.states import EcuState, Fault
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.node import EcuNode
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface

from hil.vehicle_side import FsVehicleSide

from ecu_helpers import DT, Harness, config_with, vbus

TX_IDS = {0x1A0, 0x1B0}


def _decoded_inputs(h: Harness, gap: float, rel: float, ego: float) -> tuple[float, float, float]:
    """The values the ECU sees after encoding (0.01 quantization), via an independent codec."""
    peer = FsCodec()
    r = peer.check(0x0D0, FsCodec(tx=("RADAR_LEAD",)).encode(
        "RADAR_LEAD", {"LEAD_GAP": gap, "LEAD_REL_SPEED": rel, "LEAD_VALID": 1}).data)[1]
    e = peer.check(0x0C0, FsCodec(tx=("EGO_SPEED",)).encode("EGO_SPEED", {"SPEED": ego}).data)[1]
    return float(r["LEAD_GAP"]), float(r["LEAD_REL_SPEED"]), float(e["SPEED"])


def test_end_to_end_commands_match_controller() -> None:
    cfg = config_with()
    p = cfg.controller
    with Harness(cfg) as h:
        # phase 1: controller below the ego speed -> engaged command equals the controller exactly
        h.drive(2.0, gap=15.0, rel=-1.0, ego=10.0)
        g, r, e = _decoded_inputs(h, 15.0, -1.0, 10.0)
        u, region = follower_stopper(g, r, e, p)
        assert 0 < u < e and region == 1
        engaged = [s for _, s in h.commands if s["ENGAGED"] == 1]
        assert len(engaged) > 20
        for s in engaged:
            assert s["SPEED_CMD"] == pytest.approx(u, abs=0.0051)
            assert s["REGION"] == region
            assert s["GUARD_STATE"] == GuardState.DISABLED
        # phase 2: controller commands r (region 3): the rise is bounded by max_accel and max_jerk
        n0 = len(h.commands)
        h.drive(4.0, gap=80.0, rel=0.0, ego=10.0)
        rise = [s["SPEED_CMD"] for _, s in h.commands[n0 - 1:]]
        period = 1.0 / cfg.ecu.cmd_rate_hz
        steps = [b - a for a, b in zip(rise, rise[1:])]
        assert max(steps) <= cfg.ecu.max_accel * period + 0.011
        assert all(b - a <= cfg.ecu.max_jerk * period * period + 0.021 for a, b in zip(steps, steps[1:]))
        assert rise[-1] > rise[0] + 1.0 and all(x <= p.r for x in rise)
        assert h.commands[-1][1]["REGION"] == 3
        # phase 3: back to the close lead: the fall is not limited (next cycle = controller)
        h.drive(4.3, gap=15.0, rel=-1.0, ego=10.0)
        assert h.last_cmd()["SPEED_CMD"] == pytest.approx(u, abs=0.0051)


def test_transmits_only_own_ids_at_configured_rates() -> None:
    cfg = config_with(cmd_rate_hz=50.0, status_rate_hz=10.0)
    with Harness(cfg) as h:
        h.drive(2.0)
        ids = {m.arbitration_id for m in h.raw_out}
        assert ids == TX_IDS
        assert all(not m.is_extended_id and m.dlc == 8 for m in h.raw_out)
        # t = 0 .. 2.0 inclusive: 101 command frames at 50 Hz, 21 status frames at 10 Hz
        assert len(h.commands) == 101 and len(h.statuses) == 21
        assert h.node.stats.late_cycles == 0 and h.node.stats.skipped_cycles == 0
        # counters: +1 mod 16 (the peer codec would have rejected anything else)
        assert h.car.stats.rejected_total == 0


def test_stale_radar_disengages_within_two_command_periods() -> None:
    cfg = config_with()
    period = 1.0 / cfg.ecu.cmd_rate_hz
    stale_after = cfg.ecu.stale_periods * cfg.ecu.radar_period_s
    with Harness(cfg) as h:
        h.drive(1.5, gap=30.0, rel=0.0, ego=10.0)
        assert h.last_cmd()["ENGAGED"] == 1
        t_last = 1.5  # the last radar frame (tick 150)
        n0 = len(h.commands)
        h.drive(2.5, gap=None, ego=10.0)
        after = h.commands[n0:]
        still = [s["ENGAGED"] for t, s in after if t <= t_last + stale_after - 1e-6]
        assert still and all(still), "disengaged before the radar went stale"
        off = [t for t, s in after if s["ENGAGED"] == 0]
        assert off and off[0] <= t_last + stale_after + 2 * period + 1e-9
        assert all(s["ENGAGED"] == 0 for t, s in after if t >= off[0])
        stat = h.last_status()
        assert stat["STATE"] == EcuState.FAIL_SAFE
        assert stat["FAULT"] & Fault.RADAR_STALE and not stat["FAULT"] & Fault.EGO_STALE
        # fail-safe ramp: down from the last engaged value at failsafe_decel
        ramp = [s["SPEED_CMD"] for t, s in after if t >= off[0] - period - 1e-9]
        for a, b in zip(ramp, ramp[1:]):
            assert b == pytest.approx(max(a - cfg.ecu.failsafe_decel * period, 0.0), abs=0.011)


def test_stale_ego_disengages_and_counter_resyncs_after_gap() -> None:
    cfg = config_with()
    with Harness(cfg) as h:
        h.drive(1.0)
        assert h.last_cmd()["ENGAGED"] == 1
        # ego frames lost for 0.5 s: encoded (counter advances) but never reach the bus
        for _ in range(25):
            h.car.encode("EGO_SPEED", {"SPEED": 10.0})
        h.drive(1.5, ego=None)
        assert h.last_cmd()["ENGAGED"] == 0
        assert h.last_status()["FAULT"] & Fault.EGO_STALE
        n0 = len(h.commands)
        h.drive(2.5)
        # the first frame after staleness re-synced the counter: nothing rejected, re-engaged
        assert h.node.codec.stats.rejected_total == 0
        assert h.last_cmd()["ENGAGED"] == 1
        first_fresh = n0  # inputs fresh again from the first cycle after resumption
        first_engaged = next(i for i in range(n0, len(h.commands)) if h.commands[i][1]["ENGAGED"])
        assert first_engaged - first_fresh + 1 == cfg.ecu.reengage_cycles


def test_corrupted_frame_disengages_at_next_cycle_and_reengages_after_n_cycles() -> None:
    cfg = config_with()
    with Harness(cfg) as h:
        h.drive(1.0)
        assert h.last_cmd()["ENGAGED"] == 1
        # tick 105: the radar frame arrives with a flipped checksum bit (it replaces the good one)
        h.drive(1.04)
        h.k = 105
        h.t = 1.05
        h.send_ego(10.0)
        good = h.car.encode("RADAR_LEAD", {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1})
        bad = bytearray(good.data)
        bad[7] ^= 0x01
        h.send_raw(can.Message(arbitration_id=good.arbitration_id, data=bad, is_extended_id=False))
        h.service(1.05)
        h.k = 106
        assert h.last_cmd()["ENGAGED"] == 0
        assert h.node.codec.stats.rejected[Reject.CHECKSUM] == 1
        # next radar frame: its counter jumped over the corrupted one (delta 2 <= max_delta_counter):
        # accepted as "OK, data lost", so the corrupted frame costs one cycle, not two
        h.drive(1.1)
        assert h.node.codec.stats.rejected[Reject.COUNTER] == 0
        assert h.node.codec.stats.data_lost == {"RADAR_LEAD": 1}
        h.drive(2.5)
        st = [s for _, s in h.statuses if s["FAULT"] & Fault.RADAR_INVALID]
        assert st and all(s["FAULT"] & Fault.FRAME_REJECTED for s in st)
        assert h.last_cmd()["ENGAGED"] == 1
        # re-engaged exactly reengage_cycles good cycles after the last bad one (t = 1.05)
        t_on = next(t for t, s in h.commands if t > 1.05 and s["ENGAGED"])
        assert t_on == pytest.approx(1.05 + cfg.ecu.reengage_cycles / cfg.ecu.cmd_rate_hz, abs=1e-9)
        assert h.node.stats.transitions[("FAIL_SAFE", "ACTIVE")] == 1


def test_reengage_count_restarts_when_inputs_fail_again() -> None:
    cfg = config_with(reengage_cycles=10)
    with Harness(cfg) as h:
        h.drive(0.2)            # 5 good cycles (t = 0 .. 0.20)
        h.drive(0.6, gap=None)  # still fresh until 0.35 (8 good cycles), stale from 0.40: count restarts
        h.drive(1.0)           # radar back at t = 0.65
        assert all(s["ENGAGED"] == 0 for t, s in h.commands if t <= 1.0)
        h.drive(1.2)
        t_on = next(t for t, s in h.commands if s["ENGAGED"])
        assert t_on == pytest.approx(0.65 + 9 * 0.05, abs=1e-9)


def test_no_lead_is_valid_input_and_commands_r() -> None:
    cfg = config_with()
    with Harness(cfg) as h:
        h.drive(6.0, gap=0.0, rel=0.0, ego=25.0, valid=0)
        s = h.last_cmd()
        assert s["ENGAGED"] == 1 and s["GUARD_STATE"] == GuardState.NO_LEAD and s["REGION"] == 3
        assert s["SPEED_CMD"] == pytest.approx(cfg.controller.r, abs=0.006)
        assert h.last_status()["STATE"] == EcuState.ACTIVE


def test_no_table_refuses_to_engage_without_allow_unverified() -> None:
    cfg = config_with()
    with Harness(cfg, table=None, allow_unverified=False) as h:
        h.drive(2.0)
        assert all(s["ENGAGED"] == 0 and s["SPEED_CMD"] == 0.0 for _, s in h.commands)
        assert all(s["GUARD_STATE"] == GuardState.UNVERIFIED for _, s in h.commands)
        st = h.last_status()
        assert st["STATE"] == EcuState.INIT and st["FAULT"] & Fault.NO_TABLE and st["TABLE_ID"] == 0
    with Harness(cfg, table=None, allow_unverified=True) as h:
        h.drive(2.0)
        assert h.last_cmd()["ENGAGED"] == 1 and h.last_cmd()["GUARD_STATE"] == GuardState.DISABLED
        assert h.last_status()["FAULT"] & Fault.NO_TABLE


class _FlakyBus(VirtualBus):
    """A real virtual bus whose send fails for chosen frame numbers (fault injection)."""

    def __init__(self, *a, fail: set[int], **kw) -> None:
        super().__init__(*a, **kw)
        self.fail = fail
        self.n = 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.n += 1
        if self.n in self.fail:
            raise can.CanOperationError("injected: transmit buffer full")
        super().send(msg, timeout)


def test_tx_errors_are_counted_flagged_and_never_crash() -> None:
    cfg = config_with()
    import uuid
    ch = f"ecu-flaky-{uuid.uuid4().hex}"
    bus = _FlakyBus(channel=ch, receive_own_messages=False, fail={5, 6, 7})
    h = Harness(cfg, ecu_bus=bus)
    h.car_bus.shutdown()
    h.car_bus = vbus(ch)
    h.side = FsVehicleSide(h.car_bus)   # the vehicle side on the flaky bus's channel
    with h:
        h.drive(1.0)
        st = h.node.stats
        assert st.tx_errors == 3 and len(st.tx_error_log) == 3
        assert st.cmd_sent + st.status_sent + 3 == bus.n
        flagged = [s for _, s in h.statuses if s["FAULT"] & Fault.TX_ERROR]
        assert len(flagged) == 1  # latched until one ECU_STATUS carrying it went out
    # a closed bus: every send and recv raises; the node keeps servicing
    with Harness(cfg) as h2:
        h2.drive(0.3)
        h2.node.bus.shutdown()
        for k in range(31, 60):
            h2.node.service(k * DT)
        assert h2.node.stats.tx_errors > 0 and h2.node.stats.rx_errors > 0


def test_late_and_skipped_cycles_are_counted_not_burst() -> None:
    cfg = config_with()
    with Harness(cfg) as h:
        h.service(0.0)
        h.service(0.26)  # command slots 0.05 .. 0.20 missed, 0.25 served late
        st = h.node.stats
        assert st.cmd_sent == 2 and st.late_cycles >= 1 and st.skipped_cycles >= 4
        assert h.statuses[-1][1]["FAULT"] & Fault.LATE_CYCLE
        h.service(0.30)  # back on the grid t_k = t0 + k * period
        assert st.cmd_sent == 3
        h.service(0.33)
        assert st.cmd_sent == 3


def test_lockstep_is_deterministic() -> None:
    def run() -> list:
        cfg = config_with()
        with Harness(cfg) as h:
            for i, (gap, rel, ego) in enumerate([(30.0, -2.0, 12.0), (12.0, -4.0, 12.0), (60.0, 1.0, 8.0)]):
                h.drive(1.0 * (i + 1), gap=gap, rel=rel, ego=ego)
            return [(t, dict(s)) for t, s in h.commands + h.statuses]
    assert run() == run()


def test_node_refuses_r_outside_speed_cmd_range() -> None:
    from dataclasses import replace
    from fs_ecu.model.controller import FollowerStopperParams
    cfg = config_with()
    cfg = cfg.with_controller(replace(cfg.controller, r=65.0))
    bus = vbus("ecu-r-range")
    try:
        with pytest.raises(ValueError, match="controller.r"):
            EcuNode(bus, cfg, allow_unverified=True, interface=FsEcuInterface(cfg))
    finally:
        bus.shutdown()
    assert FollowerStopperParams(r=65.0).r == 65.0


def test_shutdown_sends_final_disengaged_frames_once() -> None:
    cfg = config_with()
    h = Harness(cfg)
    h.drive(1.0)
    assert h.last_cmd()["ENGAGED"] == 1
    last = h.last_cmd()["SPEED_CMD"]
    h.node.shutdown(1.01)
    h.collect(1.01)
    assert h.last_cmd()["ENGAGED"] == 0 and h.last_status()["STATE"] == EcuState.SHUTDOWN
    assert h.last_cmd()["SPEED_CMD"] <= last
    n = len(h.raw_out)
    h.node.shutdown(1.02)
    h.node.service(1.05)
    h.collect(1.05)
    assert len(h.raw_out) == n
    h.close()


def test_run_realtime_loop_engages_and_stops(tmp_path) -> None:
    """run() on time.monotonic(): a feeder thread plays the vehicle; stop ends it with exit code 0."""
    import threading
    import time

    cfg = config_with(cmd_rate_hz=50.0)
    ch = "ecu-rt-" + tmp_path.name
    ecu_bus, car_bus = vbus(ch), vbus(ch)
    node = EcuNode(ecu_bus, cfg, allow_unverified=True, interface=FsEcuInterface(cfg))
    stop = threading.Event()
    car = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    got: list = []

    def feeder() -> None:
        k = 0
        t0 = time.monotonic()
        while not stop.is_set():
            car_bus.send(car.encode("EGO_SPEED", {"SPEED": 10.0}))
            if k % 2 == 0:
                car_bus.send(car.encode("RADAR_LEAD", {"LEAD_GAP": 15.0, "LEAD_REL_SPEED": -1.0, "LEAD_VALID": 1}))
            while (m := car_bus.recv(timeout=0)) is not None:
                got.append(car.receive(m))
            k += 1
            time.sleep(max(0.0, t0 + k * 0.02 - time.monotonic()))

    th = threading.Thread(target=feeder)
    th.start()
    timer = threading.Timer(1.5, stop.set)
    timer.start()
    try:
        rc = node.run(stop)
    finally:
        stop.set()
        th.join()
        time.sleep(0.01)
        while (m := car_bus.recv(timeout=0)) is not None:
            got.append(car.receive(m))
        ecu_bus.shutdown()
        car_bus.shutdown()
    assert rc == 0
    cmds = [s for n, s in filter(None, got) if n == "CRUISE_CMD"]
    assert any(s["ENGAGED"] == 1 for s in cmds)
    assert cmds[-1]["ENGAGED"] == 0
    stats = [s for n, s in filter(None, got) if n == "ECU_STATUS"]
    assert stats[-1]["STATE"] == EcuState.SHUTDOWN
    assert 20 <= len(cmds) <= 90  # ~75 in 1.5 s at 50 Hz; skipped slots on a loaded machine are not sent
    assert math.isfinite(node.stats.max_lateness_s)


def test_service_refuses_non_finite_time_and_survives_odd_objects() -> None:
    cfg = config_with()
    with Harness(cfg) as h:
        with pytest.raises(ValueError, match="finite"):
            h.node.service(math.nan)
        h.node.handle(object(), 0.0)  # an exotic interface handing over a non-Message
        h.service(0.0)
        assert h.node.codec.stats.rejected[Reject.DECODE] == 1 and h.commands


class _BrokenLog(can.Listener):
    """A log whose writes fail (a full disk, a writer that cannot encode a frame)."""

    def on_message_received(self, msg: can.Message) -> None:
        raise OSError("disk full")


def test_a_failing_log_is_counted_and_flagged_on_the_bus_and_the_ecu_keeps_running() -> None:
    h = Harness(config_with(), log=_BrokenLog())
    h.drive(1.0, gap=30.0, rel=0.0, ego=10.0)
    assert h.node.stats.log_errors > 0
    assert h.last_cmd()["ENGAGED"] == 1  # a log problem is not a control problem
    assert all(int(s["FAULT"]) & Fault.LOG_ERROR for _, s in h.statuses[-3:])
    h.close()


def test_no_log_error_flag_with_a_working_log(tmp_path) -> None:
    h = Harness(config_with(), log=can.Logger(str(tmp_path / "ok.log")))
    h.drive(1.0, gap=30.0, rel=0.0, ego=10.0)
    assert h.node.stats.log_errors == 0
    assert not any(int(s["FAULT"]) & Fault.LOG_ERROR for _, s in h.statuses)
    h.close()
