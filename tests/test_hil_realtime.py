"""Real-time HIL: the wall-clock loop in-process, and the ECU as a separate process on a real python-can interface."""

from __future__ import annotations

import json
import random
import subprocess
import sys
import time

import can
import pytest

from hil.cli import main as hil_main
from hil.harness import ReplayOptions, resolve_ecu, run_replay
from hil.metrics import replay_metrics
from hil.synthetic import builtin_drive


def test_realtime_in_process_paces_by_the_wall_clock_and_accounts_for_every_frame():
    drive = builtin_drive("hard_brake").excerpt(20, 24)
    res = run_replay(drive, resolve_ecu("paper"), ReplayOptions(realtime=True))
    assert res.wall_s >= 0.95 * res.sim_s
    fr = res.frames
    assert fr["lost"] == 0 and fr["to_ecu"]["lost"] == 0 and fr["from_ecu"]["lost"] == 0
    m = replay_metrics(res, drive)
    assert m["engaged_share"] > 0.8 and m["collisions"] == 0
    # EcuNode.run() on its own clock: ~20 Hz CRUISE_CMD over the 4 s
    assert 70 <= fr["from_ecu"]["sent"]["CRUISE_CMD"] <= 90


def _udp_multicast_or_skip(channel: str) -> None:
    try:
        bus = can.Bus(interface="udp_multicast", channel=channel)
    except Exception as exc:  # no msgpack, no multicast route, sandbox without sockets...
        pytest.skip(f"python-can udp_multicast unavailable here: {type(exc).__name__}: {exc}")
    bus.shutdown()


def test_ecu_as_a_separate_process_on_a_real_interface(tmp_path):
    """`fs-ecu run` in one process, `fs-hil replay --interface ...` in this one (udp_multicast: no vcan needed)."""
    channel = f"239.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(1, 254)}"
    _udp_multicast_or_skip(channel)
    ecu = subprocess.Popen([sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "udp_multicast",
                            "--channel", channel, "--allow-unverified", "--duration", "30"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # wait until the ECU sends (its CRUISE_CMD at 20 Hz)
        probe = can.Bus(interface="udp_multicast", channel=channel)
        try:
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline:
                msg = probe.recv(timeout=0.5)
                if msg is not None and msg.arbitration_id == 0x1A0:
                    break
            else:
                pytest.fail("the ECU process never sent CRUISE_CMD")
        finally:
            probe.shutdown()
        out = tmp_path / "out"
        rc = hil_main(["replay", "hard_brake@22:27", "--interface", "udp_multicast", "--channel", channel,
                       "--no-plots", "--quiet", "--out", str(out)])
        assert rc == 0
    finally:
        ecu.terminate()
        try:
            ecu.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            ecu.kill()
            ecu.communicate()
    data = json.loads((out / "metrics.json").read_text())
    assert list(data["columns"]) == ["human", "modified_fs"]
    col, frames = data["columns"]["modified_fs"], data["frames"]["modified_fs"]
    assert data["setup"]["modified_fs"]["external_ecu"] is True
    assert col["engaged_share"] > 0.7 and col["collisions"] == 0     # the other process drove the car
    assert frames["lost"] is None                                     # the ECU's own counts are not visible
    assert frames["from_ecu"]["rejected_total"] == 0 and frames["from_ecu"]["counter_jumps"] == 0
    assert 80 <= frames["from_ecu"]["accepted"]["CRUISE_CMD"] <= 110  # 5 s at 20 Hz
