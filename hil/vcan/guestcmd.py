"""The shell script the guest runs in the host root: cd, environment, vcan0 up, then the command.

Kept apart from the VM plumbing so its quoting can be checked on the host.
"""

from __future__ import annotations

import shlex
from typing import Mapping, Sequence

__all__ = ["VCAN_SETUP", "guest_script", "command_line"]

# In the guest the host's kmod/iproute2 run (the root is the host's /, shared read-only).
VCAN_SETUP = "modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 up"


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
        f"if ! {{ {VCAN_SETUP}; }}; then echo 'hil.vcan(guest): could not bring up vcan0' >&2; exit 125; fi",
        f"echo up > {shlex.quote(marker)}",
        f"exec {command_line(cmd)}",
    ]
    return "\n".join(lines) + "\n"
