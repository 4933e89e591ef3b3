"""Run a command with vcan0 up: on the host where it can have vcan, else in the VM."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Literal, Sequence

from . import hostvcan, initramfs, provision, qemu
from .provision import Unavailable, log

__all__ = ["Mode", "EXIT_SKIPPED", "EXIT_TIMEOUT", "EXIT_RUNNER", "guest_env", "run", "prepare_vm"]

Mode = Literal["auto", "host", "vm"]
EXIT_SKIPPED = 77      # the automake/meson "skipped" code: vcan0 could not be had here
EXIT_TIMEOUT = 124     # like timeout(1)
EXIT_RUNNER = 125      # the runner itself failed (not the command)

# Tells tests they run under the runner: a missing vcan0 is then a failure, not a skip.
REQUIRED_VAR = "FS_ECU_VCAN_REQUIRED"
# Passed into the guest besides FS_ECU_*, PYTEST_* and PY* variables.
_FORWARD = ("PATH", "HOME", "LANG", "LC_ALL", "VIRTUAL_ENV", "TZ", "USER", "LOGNAME", "TMPDIR")


def _activated_env(base: dict[str, str]) -> dict[str, str]:
    """When the runner runs from a virtualenv, run the command as if it were activated, so
    ``python -m hil.vcan -- python ...`` means this venv's python in both modes."""
    env = dict(base)
    if sys.prefix != sys.base_prefix:
        bindir = str(Path(sys.executable).parent)
        env["VIRTUAL_ENV"] = sys.prefix
        if env.get("PATH", "").split(":")[0] != bindir:
            env["PATH"] = bindir + ":" + env.get("PATH", "/usr/bin:/bin")
    env[REQUIRED_VAR] = "1"
    return env


def guest_env(mode: str) -> dict[str, str]:
    env = _activated_env(dict(os.environ))
    keep = {k: v for k, v in env.items()
            if k in _FORWARD or k.startswith(("FS_ECU_", "PYTEST_", "PY"))}
    keep.setdefault("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin")
    keep.setdefault("HOME", "/root")
    keep.setdefault("LANG", "C.UTF-8")
    keep["TERM"] = "dumb"
    keep["FS_ECU_VCAN_MODE"] = mode
    return keep


def prepare_vm() -> tuple[provision.Tools, provision.Kernel, Path]:
    """Install/download/build whatever is missing (once) and return what a VM run needs."""
    tools = provision.ensure_tools()
    cache = provision.cache_dir()
    with provision.cache_lock(cache):
        kernel = provision.ensure_kernel(cache)
        try:
            initrd = initramfs.build_initramfs(kernel.moddir, tools.busybox, cache)
        except initramfs.InitramfsError as exc:
            raise Unavailable(f"cannot build the initramfs: {exc}") from exc
    return tools, kernel, initrd


def _run_host(cmd: Sequence[str], timeout_s: float) -> int:
    # vcan0 and vcan1 (a vehicle whose radar has a bus of its own needs the second)
    with hostvcan.host_vcan() as created, hostvcan.host_vcan(hostvcan.RADAR_IFACE) as created_radar:
        made = " (created for this run)" if created or created_radar else ""
        log(f"{hostvcan.IFACE} and {hostvcan.RADAR_IFACE} on the host{made}; running {' '.join(cmd)}")
        env = _activated_env(dict(os.environ))
        env["FS_ECU_VCAN_MODE"] = "host"
        try:
            return subprocess.run(list(cmd), env=env, timeout=timeout_s).returncode
        except subprocess.TimeoutExpired:
            log(f"the command ran past the {timeout_s:.0f} s limit; killed")
            return EXIT_TIMEOUT
        except FileNotFoundError:
            log(f"command not found: {cmd[0]}")
            return 127


def _run_vm(cmd: Sequence[str], timeout_s: float, boot_timeout_s: float) -> int:
    tools, kernel, initrd = prepare_vm()
    log(f"no vcan on this host: running in a QEMU/TCG VM (kernel {kernel.version}); "
        f"boot ~15 s, guest Python is ~20x slower")
    try:
        res = qemu.run_in_vm(cmd, os.getcwd(), guest_env("vm"), tools, kernel, initrd,
                             timeout_s, boot_timeout_s)
    except qemu.VmTimeout as exc:
        log(str(exc))
        return EXIT_TIMEOUT
    except RuntimeError as exc:
        if isinstance(exc, Unavailable):
            raise
        log(f"failed: {exc}")
        return EXIT_RUNNER
    log(f"VM done: rc={res.rc}, boot {res.boot_s:.1f} s, total {res.total_s:.1f} s")
    return res.rc


def run(cmd: Sequence[str], mode: Mode = "auto", timeout_s: float = 900.0,
        boot_timeout_s: float = 240.0) -> int:
    """Exit status of ``cmd`` run with vcan0 up. Raises :class:`Unavailable` when vcan0 cannot
    be had (host mode without vcan, or the VM cannot be set up or boot)."""
    if not cmd:
        raise ValueError("no command given")
    if mode == "host":
        return _run_host(cmd, timeout_s)
    if mode == "auto":
        try:
            return _run_host(cmd, timeout_s)
        except Unavailable as exc:
            log(f"host: {exc}")
    return _run_vm(cmd, timeout_s, boot_timeout_s)
