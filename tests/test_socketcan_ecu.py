"""The ECU as its own process (`fs-ecu run --interface socketcan --channel vcan0`) on a real vcan0.

One ECU run (module fixture) serves all tests, because starting Python in the VM costs
tens of seconds. The car side is the kernel's BCM: EGO_SPEED and RADAR_LEAD are sent as
16-frame cycles (alive counters 0..15, valid CRCs) by the kernel at their DBC rates, so the
inputs keep their timing however slow guest Python is. Timing itself is checked loosely only.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import pytest

from fs_ecu.can.codec import FsCodec, Reject
from fs_ecu.model.config import load_config
from fs_ecu.model.controller import follower_stopper

from socketcan_helpers import CHANNEL, EcuProcess, collect, report

pytestmark = pytest.mark.socketcan

GAP, REL, EGO = 40.0, 0.0, 15.0          # a steady, clearly safe following state
CAN_ERR_BUSOFF, CAN_ERR_BUSERROR = 0x40, 0x80
FRAME_REJECTED = 0x10                    # ECU_STATUS.FAULT bit (DBC comment)


@dataclass
class EcuRun:
    rc: int
    stderr: str
    stats: dict
    log_path: Path
    filters_proc: str                      # /proc/net/can/rcvlist_fil while the ECU ran
    before_err: list[tuple[can.Message, str, dict]] = field(default_factory=list)
    after_err: list[tuple[can.Message, str, dict]] = field(default_factory=list)
    undecodable: int = 0
    timings: dict = field(default_factory=dict)   # seconds since the ECU process was started


def _cycle(codec: FsCodec, name: str, signals: dict) -> list[can.Message]:
    """16 consecutive frames (counter 0..15): one full alive-counter cycle for the BCM to loop."""
    return [codec.encode(name, signals, timestamp=0.0) for _ in range(16)]


def _decode_all(codec: FsCodec, msgs: list[can.Message], run: EcuRun, out: list) -> None:
    for m in msgs:
        res = codec.receive(m)
        if res is None:
            if m.arbitration_id in (0x1A0, 0x1B0):
                run.undecodable += 1
            continue
        out.append((m, res[0], res[1]))


@pytest.fixture(scope="module")
def ecu_run(tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest) -> EcuRun:
    tmp = tmp_path_factory.mktemp("ecu")
    car = can.Bus(interface="socketcan", channel=CHANNEL)
    observer = can.Bus(interface="socketcan", channel=CHANNEL,
                       can_filters=[{"can_id": 0x1A0, "can_mask": 0x7FF}, {"can_id": 0x1B0, "can_mask": 0x7FF}])
    ecu_cfg = load_config("paper").ecu
    tx = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    rx = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    tasks = [
        car.send_periodic(_cycle(tx, "EGO_SPEED", {"SPEED": EGO}), ecu_cfg.ego_period_s),
        car.send_periodic(_cycle(tx, "RADAR_LEAD", {"LEAD_GAP": GAP, "LEAD_REL_SPEED": REL, "LEAD_VALID": 1}),
                          ecu_cfg.radar_period_s),
    ]
    ecu = EcuProcess(tmp)
    run = EcuRun(rc=-1, stderr="", stats={}, log_path=ecu.log_path, filters_proc="")
    try:
        ecu.wait_until_sending(observer)
        t0 = ecu.t0
        run.timings["first_cmd"] = time.monotonic() - t0
        run.filters_proc = Path("/proc/net/can/rcvlist_fil").read_text()
        # engaged within a few seconds of valid inputs (reengage_cycles at the command rate)
        engaged_by = time.monotonic() + 30.0
        while time.monotonic() < engaged_by:
            _decode_all(rx, collect(observer, 0.5), run, run.before_err)
            if any(n == "CRUISE_CMD" and s["ENGAGED"] for _, n, s in run.before_err[-5:]):
                run.timings["engaged"] = time.monotonic() - t0
                break
        _decode_all(rx, collect(observer, 1.5), run, run.before_err)
        # an error frame whose class bits (BUSOFF|BUSERROR) read 0x0C0, EGO_SPEED's ID
        car.send(can.Message(arbitration_id=CAN_ERR_BUSOFF | CAN_ERR_BUSERROR, is_error_frame=True,
                             is_extended_id=False, data=bytes(8)))
        _decode_all(rx, collect(observer, 2.0), run, run.after_err)
    finally:
        run.rc = ecu.stop()
        for t in tasks:
            t.stop()
        car.shutdown()
        observer.shutdown()
    run.stderr, run.stats = ecu.stderr, ecu.stats
    run.timings["stopped"] = time.monotonic() - t0
    st = run.stats
    # one line on the real stderr: how the ECU fared (the VM shows behaviour, not timing)
    report(request.config, f"socketcan ECU run: {', '.join(f'{k} {v:.1f} s' for k, v in run.timings.items())}; "
          f"cmd_sent {st.get('cmd_sent')} late_cycles {st.get('late_cycles')} "
          f"max_lateness_ms {st.get('max_lateness_ms')}")
    return run


def test_ecu_exits_cleanly_on_sigterm_with_stats(ecu_run):
    assert ecu_run.rc == 0, ecu_run.stderr
    assert ecu_run.stats, f"no stats line on stderr:\n{ecu_run.stderr}"
    assert ecu_run.undecodable == 0, "every ECU frame on vcan0 must pass CRC and counter checks"


def test_ecu_installs_kernel_filters_for_exactly_its_inputs(ecu_run):
    # /proc/net/can/rcvlist_fil is the kernel's own list of ID filters per device
    entries = set()
    for line in ecu_run.filters_proc.splitlines():
        parts = line.split()
        if len(parts) >= 7 and parts[0] == CHANNEL and parts[-1] == "raw":
            entries.add((int(parts[1], 16), int(parts[2], 16)))
    inputs = {0x0C0, 0x0D0}                # EGO_SPEED, RADAR_LEAD
    ours = {e for e in entries if e[0] in inputs}
    assert ours == {(fid, 0x800007FF) for fid in inputs}, ecu_run.filters_proc


def test_ecu_engages_and_commands_the_controller_region(ecu_run):
    cfg = load_config("paper")
    v_target, region = follower_stopper(GAP, REL, EGO, cfg.controller)
    cmds = [s for _, n, s in ecu_run.before_err if n == "CRUISE_CMD"]
    engaged = [s for s in cmds if s["ENGAGED"]]
    assert engaged, f"never engaged in {len(cmds)} commands; stats {ecu_run.stats}"
    for s in engaged:
        assert int(s["REGION"]) == int(region)
        # rate-limited from the ego speed towards the controller's command, never past it
        assert EGO - 1.0 <= s["SPEED_CMD"] <= v_target + 0.011, s
        assert int(s["GUARD_STATE"]) in (0, 4), s     # NOMINAL (table shipped) or DISABLED (none)
    speeds = [s["SPEED_CMD"] for s in engaged]
    assert speeds == sorted(speeds), "towards a higher target SPEED_CMD only rises"
    assert ecu_run.stats["codec"]["accepted"].get("EGO_SPEED", 0) > 20


def test_ecu_rejects_an_error_frame_by_type_and_keeps_running(ecu_run):
    rejected = ecu_run.stats["codec"]["rejected"]
    assert rejected.get(Reject.FRAME_TYPE.value) == 1, ecu_run.stats
    statuses = [s for _, n, s in ecu_run.after_err if n == "ECU_STATUS"]
    assert any(int(s["FAULT"]) & FRAME_REJECTED for s in statuses), "FRAME_REJECTED must be reported"
    assert [s for _, n, s in ecu_run.after_err if n == "CRUISE_CMD"], "the ECU kept commanding"
    assert ecu_run.stats["rx_errors"] == 0


def test_ecu_candump_log_reads_back_with_python_can(ecu_run):
    text = ecu_run.log_path.read_text()
    first = text.splitlines()[0]
    assert re.fullmatch(r"\(\d+\.\d{6}\) \S+ [0-9A-F]{3,8}#[0-9A-F]*( [RT])?", first), first
    frames = list(can.LogReader(str(ecu_run.log_path)))
    by_id: dict[int, list[can.Message]] = {}
    for f in frames:
        by_id.setdefault(f.arbitration_id, []).append(f)
    stats = ecu_run.stats
    assert len([f for f in by_id.get(0x1A0, []) if not f.is_error_frame]) == stats["cmd_sent"]
    assert len([f for f in by_id.get(0x1B0, []) if not f.is_error_frame]) == stats["status_sent"]
    assert by_id.get(0x0C0) and by_id.get(0x0D0), "received inputs are logged too"
    assert sum(f.is_error_frame for f in frames) == 1, "the error frame is logged as one"
    stamps = [f.timestamp for f in frames]
    assert stamps == sorted(stamps)
    # what went over vcan0 is what was logged
    logged_cmds = {bytes(f.data) for f in by_id[0x1A0]}
    seen = [bytes(m.data) for m, n, _ in ecu_run.before_err + ecu_run.after_err if n == "CRUISE_CMD"]
    assert seen and all(d in logged_cmds for d in seen)
    # and the logged frames decode (CRC, counters) in order
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    assert all(codec.receive(f) is not None for f in by_id[0x1A0])
