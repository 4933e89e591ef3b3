"""vcan0 on the host itself, where its kernel has CAN (a developer's Linux laptop, as root)."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .provision import Unavailable

__all__ = ["IFACE", "RADAR_IFACE", "vcan_present", "af_can_error", "host_vcan"]

IFACE = "vcan0"
RADAR_IFACE = "vcan1"   # the second bus of a vehicle whose radar has its own (tests/socketcan_helpers.py)
_IFF_UP = 0x1


def vcan_present(iface: str = IFACE) -> bool:
    """An interface of that name exists and is administratively up."""
    try:
        flags = int((Path("/sys/class/net") / iface / "flags").read_text(), 16)
    except (OSError, ValueError):
        return False
    return bool(flags & _IFF_UP)


def af_can_error() -> str | None:
    """Why this kernel cannot open a raw CAN socket, or None when it can."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        return f"socket(AF_CAN) failed: {exc.strerror or exc}"
    return None


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    ip = shutil.which("ip") or "/sbin/ip"
    return subprocess.run([ip, *args], capture_output=True, text=True, timeout=30)


@contextmanager
def host_vcan(iface: str = IFACE) -> Iterator[bool]:
    """Make sure ``iface`` is up on the host for the duration; yields True if we created it
    (and then delete it afterwards). Raises :class:`Unavailable` with the reason otherwise."""
    if vcan_present(iface):
        yield False
        return
    err = af_can_error()
    if err:
        raise Unavailable(f"host kernel cannot do SocketCAN ({err})")
    if os.geteuid() != 0:
        raise Unavailable(f"{iface} is missing or down on this host and we are not root to fix it "
                          f"(sudo modprobe vcan; sudo ip link add dev {iface} type vcan; sudo ip link set {iface} up)")
    created = False
    if not (Path("/sys/class/net") / iface).exists():
        if shutil.which("modprobe") or os.access("/sbin/modprobe", os.X_OK):
            subprocess.run([shutil.which("modprobe") or "/sbin/modprobe", "vcan"], capture_output=True, timeout=30)
        res = _ip("link", "add", "dev", iface, "type", "vcan")
        if res.returncode != 0:
            raise Unavailable(f"`ip link add dev {iface} type vcan` failed: {res.stderr.strip()}")
        created = True
    res = _ip("link", "set", iface, "up")
    if res.returncode != 0:
        if created:
            _ip("link", "del", iface)
        raise Unavailable(f"`ip link set {iface} up` failed: {res.stderr.strip()}")
    try:
        yield created
    finally:
        if created:
            _ip("link", "del", iface)
