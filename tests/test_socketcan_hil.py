"""A short HIL replay against the ECU, each its own process, over a real vcan0, in real time.

`fs-ecu run --interface socketcan --channel vcan0` is the ECU; `fs-hil replay DRIVE@T0:T1
--interface socketcan --channel vcan0 --realtime` plays the car (plant, lead, sensors). The
frames cross process boundaries through the kernel, so the two sides' counters must agree.
Metrics are checked loosely: in the VM guest Python is ~20x slower than on the host.
"""

from __future__ import annotations

import json
import subprocess
import time
from dataclasses import dataclass

import can
import pytest

from socketcan_helpers import CHANNEL, EcuProcess, cli_argv, report

pytestmark = pytest.mark.socketcan

DRIVE = "hard_brake@22:40"      # 18 s around the lead's 6 m/s^2 stop at t = 30 s
REPLAY_TIMEOUT = 300.0


@dataclass
class HilRun:
    replay_rc: int
    replay_out: str
    metrics: dict
    ecu: EcuProcess
    wall_s: float


@pytest.fixture(scope="module")
def hil_run(tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest) -> HilRun:
    tmp = tmp_path_factory.mktemp("hil")
    observer = can.Bus(interface="socketcan", channel=CHANNEL, can_filters=[{"can_id": 0x1A0, "can_mask": 0x7FF}])
    ecu = EcuProcess(tmp)
    try:
        try:
            ecu.wait_until_sending(observer)
        finally:
            observer.shutdown()
        out = tmp / "out"
        argv = cli_argv("fs-hil", "hil.cli") + ["replay", DRIVE, "--interface", "socketcan", "--channel", CHANNEL,
                                             "--realtime", "--no-plots", "--out", str(out)]
        t0 = time.monotonic()
        res = subprocess.run(argv, capture_output=True, text=True, timeout=REPLAY_TIMEOUT, stdin=subprocess.DEVNULL)
        wall = time.monotonic() - t0
        time.sleep(0.5)      # let the ECU drain the last frames before it is stopped
    finally:
        ecu.stop()
    metrics_path = out / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    run = HilRun(res.returncode, res.stdout + res.stderr, metrics, ecu, wall)
    col = metrics.get("columns", {}).get("modified_fs", {})
    report(request.config, f"socketcan HIL replay {DRIVE}: process {wall:.1f} s wall, loop {col.get('wall_s')} s, "
          f"sim/wall {col.get('sim_per_wall')}, engaged {col.get('engaged_share')}, "
          f"min gap {col.get('min_gap_m')}; ECU late_cycles "
          f"{ecu.stats.get('late_cycles')}")
    return run


def test_replay_and_ecu_processes_finish_cleanly(hil_run):
    assert hil_run.replay_rc == 0, hil_run.replay_out
    assert hil_run.ecu.rc == 0, hil_run.ecu.stderr
    assert hil_run.metrics, f"no metrics.json:\n{hil_run.replay_out}"
    assert hil_run.metrics["setup"]["modified_fs"] and "original_fs" not in hil_run.metrics["columns"]


def test_replay_closed_the_loop_in_real_time(hil_run):
    col = hil_run.metrics["columns"]["modified_fs"]
    assert col["collisions"] == 0, col
    assert col["engaged_share"] > 0.5, col          # the external ECU really drove the car
    # paced by the wall clock: never faster than real time; loosely not far behind it
    assert 0.5 <= col["sim_per_wall"] <= 1.05, col
    assert col["wall_s"] >= 0.95 * 18.0


def test_frames_cross_the_process_boundary_intact(hil_run):
    frames = hil_run.metrics["frames"]["modified_fs"]
    ecu = hil_run.ecu.stats["codec"]
    to_ecu = frames["to_ecu"]["sent_total"]
    ecu_got = sum(ecu["accepted"].get(n, 0) for n in ("EGO_SPEED", "RADAR_LEAD")) + sum(
        v for k, v in ecu["rejected"].items() if k != "unknown_id")
    # every sensor frame the HIL sent reached the ECU's socket through the kernel filters
    # (>= 95 %: a stalled guest may overflow a socket queue; the counts say so if it does)
    assert 0.95 * to_ecu <= ecu_got <= to_ecu, (to_ecu, ecu)
    assert ecu["rejected"].get("counter", 0) <= to_ecu - ecu_got + 2
    assert frames["from_ecu"]["rejected_total"] == 0, frames["from_ecu"]
    assert frames["from_ecu"]["accepted_total"] <= hil_run.ecu.stats["cmd_sent"] + hil_run.ecu.stats["status_sent"]


def test_ecu_log_of_the_replay_reads_back(hil_run):
    frames = list(can.LogReader(str(hil_run.ecu.log_path)))
    ids = {f.arbitration_id for f in frames}
    assert {0x0C0, 0x0D0, 0x1A0, 0x1B0} <= ids
    assert sum(f.arbitration_id == 0x1A0 for f in frames) == hil_run.ecu.stats["cmd_sent"]
