"""The shell script the guest runs in the host root: cd, environment, vcan0 up, then the command.

Kept apart from the VM plumbing so its quoting can be checked on the host.
"""

from __future__ import annotations

import shlex
from typing import Mapping, Sequence

__all__ = ["VCAN_IFACES", "VCAN_SETUP", "guest_script", "command_line"]

# In the guest the host's kmod/iproute2 run (the root is the host's /, shared read-only). Two
# interfaces: a vehicle whose radar has a bus of its own (the RAV4 TSS2) needs a second one.
VCAN_IFACES = ("vcan0", "vcan1")
VCAN_SETUP = "modprobe vcan && " + " && ".join(
    f"ip link add dev {i} type vcan && ip link set {i} up" for i in VCAN_IFACES)


def command_line(cmd: Sequence[str]) -> str:
    """One shell word per argument, exactly as given (no globbing, no expansion)."""
    if not cmd:
        raise ValueError("no command given")
    return " ".join(shlex.quote(a) for a in cmd)


def guest_script(cmd: Sequence[str], cwd: str, env: Mapping[str, str], marker: str) -> str:
    """Script for ``/bin/sh``; writes ``marker`` once vcan0 is up so setup failures are told apart."""
    lines = [
        f"cd {shlex.quote(cwd)} || {{ echo 'hil.vcan(guest): cannot cd to {cwd}' >&2; exit 125; }}",
        *(f"export {k}={shlex.quote(v)}" for k, v in sorted(env.items())),
        f"if ! {{ {VCAN_SETUP}; }}; then echo 'hil.vcan(guest): could not bring up {' and '.join(VCAN_IFACES)}' >&2; exit 125; fi",
        f"echo up > {shlex.quote(marker)}",
        f"exec {command_line(cmd)}",
    ]
    return "\n".join(lines) + "\n"
