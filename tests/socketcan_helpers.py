"""Helpers for the socketcan tests (tests/test_socketcan_*.py): open vcan0 buses, collect frames.

Timeouts are generous: under the VM runner guest Python runs ~20x slower than on the host.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import can
import pytest

CHANNEL = os.environ.get("FS_ECU_VCAN_CHANNEL", "vcan0")
#: a second vcan for a vehicle whose radar has its own bus (the RAV4 TSS2's tracks)
RADAR_CHANNEL = os.environ.get("FS_ECU_VCAN_RADAR_CHANNEL", "vcan1")
IN_VM = os.environ.get("FS_ECU_VCAN_MODE") == "vm"
RECV_TIMEOUT = 5.0          # a frame that is on its way arrives well within this, even in the VM
QUIET = 0.3                 # how long "nothing arrives" is watched

BusFactory = Callable[..., can.BusABC]


@pytest.fixture
def vcan_bus() -> Iterator[BusFactory]:
    """Factory of socketcan buses on vcan0; all are shut down after the test."""
    buses: list[can.BusABC] = []

    def make(**kwargs: object) -> can.BusABC:
        bus = can.Bus(interface="socketcan", channel=CHANNEL, **kwargs)
        buses.append(bus)
        return bus

    yield make
    for bus in buses:
        bus.shutdown()


def collect(bus: can.BusABC, seconds: float) -> list[can.Message]:
    """Every frame received during the next `seconds`."""
    out: list[can.Message] = []
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None:
            out.append(msg)
    return out


def drain(bus: can.BusABC) -> list[can.Message]:
    """Frames already queued on the socket."""
    out = []
    while (msg := bus.recv(timeout=0)) is not None:
        out.append(msg)
    return out


ECU_START_TIMEOUT = 240.0   # cold Python + numpy/cantools imports over 9p in a busy VM: 20-90 s


def cli_argv(script: str, module: str) -> list[str]:
    """The console script beside this Python when installed, else ``python -m module``."""
    exe = Path(sys.executable).with_name(script)
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


class EcuProcess:
    """`fs-ecu run --interface socketcan --channel vcan0 --allow-unverified --log FILE` as a child."""

    def __init__(self, tmp: Path, *extra: str) -> None:
        self.log_path, self.err_path = tmp / "ecu.log", tmp / "ecu.stderr"
        self.argv = cli_argv("fs-ecu", "fs_ecu.cli") + [
            "run", "--interface", "socketcan", "--channel", CHANNEL, "--allow-unverified",
            "--log", str(self.log_path), *extra]
        self._err = open(self.err_path, "w")
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self._err, stderr=self._err)
        self.rc: int | None = None
        self.stats: dict = {}

    def wait_until_sending(self, observer: can.BusABC, timeout: float = ECU_START_TIMEOUT) -> can.Message:
        """Block until the ECU's first CRUISE_CMD (0x1A0) is on the bus; fail with its stderr if not."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.proc.poll() is None:
            msg = observer.recv(1.0)
            if msg is not None and msg.arbitration_id == 0x1A0:
                return msg
        pytest.fail(f"no CRUISE_CMD from the ECU within {timeout:.0f} s (rc={self.proc.poll()}):\n"
                    + self.err_path.read_text())

    def stop(self) -> int:
        """SIGTERM (its normal stop), reap, parse the stats line; kill if it hangs."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.rc = self.proc.wait(90)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.rc = self.proc.wait()
        self._err.close()
        m = re.search(r"stopped; stats (\{.*\})", self.stderr)
        self.stats = json.loads(m.group(1)) if m else {}
        return self.rc

    @property
    def stderr(self) -> str:
        return self.err_path.read_text()


def report(config: pytest.Config, line: str) -> None:
    """One line on the terminal, past output capture: how a run fared (timings for docs/socketcan.md)."""
    tr = config.pluginmanager.get_plugin("terminalreporter")
    capman = config.pluginmanager.get_plugin("capturemanager")
    if tr is None or capman is None:
        return
    with capman.global_and_fixture_disabled():
        tr.write_line(line)
