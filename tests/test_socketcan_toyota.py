"""The RAV4 as two processes: `fs-ecu run --vehicle toyota_rav4_tss2` and `fs-hil replay --vehicle
toyota_rav4_tss2 --realtime`, on python-can's udp_multicast (any host) and on a real vcan0 (SocketCAN suite)."""

from __future__ import annotations

import json
import random
import subprocess
import time
from pathlib import Path

import can
import numpy as np
import pytest

from hil.panda_safety import judge_log
from panda_helpers import assert_panda_clean, panda_or_skip
from socketcan_helpers import CHANNEL, RADAR_CHANNEL, cli_argv

DRIVE = "hard_brake@20:32"      # 12 s: the driver engages at 3 s, the lead's hard stop at 30 s
ACC_ID = 0x343


def _wait_for_acc(interface: str, channel: str, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    probe = can.Bus(interface=interface, channel=channel)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            msg = probe.recv(timeout=0.5)
            if msg is not None and msg.arbitration_id == ACC_ID:
                return
        pytest.fail(f"the ECU process never sent ACC_CONTROL (rc={proc.poll()})")
    finally:
        probe.shutdown()


def _two_processes(tmp: Path, interface: str, channel: str, radar: str) -> tuple[dict, list[can.Message], str]:
    ecu_log = tmp / "ecu.log"
    ecu = subprocess.Popen(cli_argv("fs-ecu", "fs_ecu.cli") + [
        "run", "--vehicle", "toyota_rav4_tss2", "--interface", interface, "--channel", channel,
        "--radar-channel", radar, "--log", str(ecu_log)], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _wait_for_acc(interface, channel, ecu)
        out = tmp / "out"
        res = subprocess.run(cli_argv("fs-hil", "hil.cli") + [
            "replay", DRIVE, "--vehicle", "toyota_rav4_tss2", "--interface", interface, "--channel", channel,
            "--radar-channel", radar, "--realtime", "--no-plots", "--quiet", "--out", str(out)],
            capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
        assert res.returncode == 0, res.stdout + res.stderr
        time.sleep(0.3)
    finally:
        ecu.terminate()
        try:
            ecu_out = ecu.communicate(timeout=30)[0]
        except subprocess.TimeoutExpired:
            ecu.kill()
            ecu_out = ecu.communicate()[0]
    assert ecu.returncode == 0, ecu_out
    return json.loads((out / "metrics.json").read_text()), list(can.LogReader(str(ecu_log))), ecu_out


def _check(data: dict, frames: list[can.Message], radar: str, timing: bool = True) -> None:
    """The two processes' run: the protocol always; with `timing`, also the ECU's pace (engaged most of
    the drive, ACC_CONTROL at its rate). Without: the vcan0 run inside the QEMU/TCG VM, whose guest
    Python is ~20x slower (the ECU ran up to 170 ms late there) and a late ECU finds its inputs stale
    and cancels the hand-over, as it must (one run there stayed engaged for 3 % of the drive, the
    driver re-engaging 3 s after each cancel): the engaged time measures the VM, not the code. The
    host run (udp_multicast) checks the pace."""
    col, fr = data["columns"]["modified_fs"], data["frames"]["modified_fs"]
    assert data["setup"]["modified_fs"]["external_ecu"] is True
    assert col["collisions"] == 0, col
    if timing:
        assert col["engaged_share"] > 0.5, col  # the other process drove
        assert_panda_clean(fr["panda"])         # panda's own code, live in the HIL, on both buses
    else:
        # in the VM a late ECU may find its inputs stale for the whole short drive and never take over
        # (as it must), and a late car side lets panda's 1 Hz RX checks see lag: what the protocol must
        # still show is that panda blocked nothing the ECU sent and saw no relay malfunction
        p = fr["panda"]
        if p.get("available") is not False:
            assert p["blocked_total"] == 0 and not p["relay_malfunction"], p
    assert fr["from_ecu"]["rejected_total"] == 0
    # the ECU's own log (its clock): ACC_CONTROL at 33.3 Hz +-5 %, every frame panda-clean. A gap is
    # bounded at 100 ms (three periods): two processes on a loaded 2-core host miss a 30 ms slot
    # now and then (60.7 ms seen), which the car tolerates; a stalled sender would not pass.
    t = np.array([m.timestamp for m in frames if m.arbitration_id == ACC_ID])
    rate = (t.size - 1) / (t[-1] - t[0])
    if timing:
        assert abs(rate - 100 / 3) <= 0.05 * 100 / 3 and np.diff(t).max() <= 0.100, (rate, np.diff(t).max())
    else:                                   # sent continuously from start to shutdown, however late
        assert t.size > 0.5 * (t[-1] - t[0]) * 100 / 3, (t.size, t[-1] - t[0])
    # the ECU's own log: its frames (TX) and what it read (RX), the tracks on the radar's channel
    v = judge_log(frames, panda_or_skip(), bus_of=lambda m: 1 if m.channel == radar else 0)
    assert v.blocked_total == 0 and not v.relay_malfunction, v.first_blocked


def test_two_processes_on_udp_multicast(tmp_path: Path) -> None:
    channel = f"239.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(1, 254)}"
    try:
        can.Bus(interface="udp_multicast", channel=channel).shutdown()
    except Exception as exc:  # no msgpack, no multicast route, sandbox without sockets...
        pytest.skip(f"python-can udp_multicast unavailable here: {type(exc).__name__}: {exc}")
    radar = channel.rsplit(".", 1)[0] + f".{(int(channel.rsplit('.', 1)[1]) % 254) + 1}"
    data, frames, _ = _two_processes(tmp_path, "udp_multicast", channel, radar)
    _check(data, frames, radar)


@pytest.mark.socketcan
def test_two_processes_on_vcan0(tmp_path: Path) -> None:
    data, frames, _ = _two_processes(tmp_path, "socketcan", CHANNEL, RADAR_CHANNEL)
    _check(data, frames, RADAR_CHANNEL, timing=False)
