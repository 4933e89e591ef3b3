"""Boot the throwaway VM with QEMU and run one command in it.

TCG (software emulation) by default: ``/dev/kvm`` on our CI hosts is a paravirtual device that
stock kernels hang under. The guest's stdout/stderr come back live on a virtio console; the
kernel log goes to a file shown only when something fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from .guestcmd import guest_script
from .provision import Kernel, Tools, Unavailable
from fs_ecu.model.errors import FsEcuError

__all__ = ["VmResult", "VmTimeout", "run_in_vm", "overlay_dirs", "qemu_argv"]

BASE_OVERLAYS = ("/tmp", "/root", "/var", "/usr", "/etc", "/home", "/opt", "/srv")


class VmTimeout(FsEcuError, RuntimeError):
    """The command started in the guest but did not finish in time (a failure, not a skip)."""


@dataclass(frozen=True)
class VmResult:
    rc: int
    boot_s: float      # qemu start -> guest about to run the command
    total_s: float


def overlay_dirs(cwd: str, extra: Sequence[str] = ()) -> list[str]:
    """Host dirs made writable (tmpfs over the read-only share): the usual ones plus the top
    directory of the caller's cwd (e.g. /work) so tests can write beside the project."""
    dirs = list(BASE_OVERLAYS)
    for p in (cwd, *extra):
        parts = Path(p).resolve().parts
        if len(parts) > 1:
            top = "/" + parts[1]
            if top not in dirs and top not in ("/proc", "/sys", "/dev", "/run"):
                dirs.append(top)
    return dirs


def qemu_argv(tools: Tools, kernel: Kernel, initrd: Path, xfer: Path, overlays: Sequence[str]) -> list[str]:
    accel = os.environ.get("FS_ECU_VCAN_ACCEL", "tcg")
    acc = ["-accel", "kvm", "-cpu", "host"] if accel == "kvm" else [
        "-accel", "tcg,thread=multi,tb-size=256", "-cpu", "max"]
    cpus = os.environ.get("FS_ECU_VCAN_CPUS") or str(os.cpu_count() or 1)
    for path in (str(kernel.moddir), *overlays):
        if not path or any(c.isspace() for c in path):
            raise Unavailable(f"path {path!r} cannot go on the kernel command line (whitespace); "
                              "set FS_ECU_VCAN_CACHE to a path without spaces")
    append = (f"console=ttyS0 quiet loglevel=3 panic=-1 mitigations=off nokaslr tsc=reliable "
              f"no_timer_check vm.mods={kernel.moddir} vm.ovl={':'.join(overlays)}")
    return [
        str(tools.qemu), *acc, "-M", "pc", "-m", os.environ.get("FS_ECU_VCAN_MEM", "1024M"), "-smp", cpus,
        "-nodefaults", "-no-user-config", "-display", "none", "-no-reboot",
        "-fsdev", "local,id=r,path=/,security_model=none,readonly=on,multidevs=remap",
        "-device", "virtio-9p-pci,fsdev=r,mount_tag=hostroot",
        "-fsdev", f"local,id=x,path={xfer},security_model=none",
        "-device", "virtio-9p-pci,fsdev=x,mount_tag=xfer",
        "-device", "virtio-serial-pci", "-chardev", "stdio,id=out,signal=off",
        "-device", "virtconsole,chardev=out",
        "-serial", f"file:{xfer / 'console.log'}",
        "-kernel", str(kernel.image), "-initrd", str(initrd), "-append", append,
    ]


def _die_with_parent() -> None:
    """In the qemu child: SIGKILL it if the runner dies (even by SIGKILL), so no VM is orphaned."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """Kill qemu (its own process group) and reap it: no VM outlives the runner."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _console_tail(xfer: Path, n: int = 40) -> str:
    try:
        lines = (xfer / "console.log").read_text(errors="replace").splitlines()
    except OSError:
        return "(no console log)"
    return "\n".join(lines[-n:]) or "(console log empty)"


def run_in_vm(cmd: Sequence[str], cwd: str, env: Mapping[str, str], tools: Tools, kernel: Kernel,
              initrd: Path, timeout_s: float, boot_timeout_s: float) -> VmResult:
    """Boot, run ``cmd`` with vcan0 up, power off. Raises :class:`Unavailable` when the guest
    never got to run the command (the VM cannot start here) and :class:`VmTimeout` when the
    command overran ``timeout_s``."""
    with tempfile.TemporaryDirectory(prefix="fs-ecu-vcan-") as tmp:
        xfer = Path(tmp)
        (xfer / "cmd").write_text(guest_script(cmd, cwd, env, "/run/xfer/vcan"))
        argv = qemu_argv(tools, kernel, initrd, xfer, overlay_dirs(cwd))
        t0 = time.monotonic()
        boot_s: float | None = None
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=_die_with_parent)
        prev = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}

        def on_signal(signum: int, _frame: object) -> None:
            raise KeyboardInterrupt(f"signal {signum}")

        for s in prev:
            signal.signal(s, on_signal)
        try:
            while proc.poll() is None:
                now = time.monotonic() - t0
                started = (xfer / "started").exists()
                if started and boot_s is None:
                    boot_s = now
                if not started and now > boot_timeout_s:
                    _stop(proc)
                    raise Unavailable(f"the VM did not boot within {boot_timeout_s:.0f} s "
                                      f"(TCG on a busy host?); kernel log tail:\n{_console_tail(xfer)}")
                if now > timeout_s:
                    _stop(proc)
                    raise VmTimeout(f"the command ran past the {timeout_s:.0f} s limit in the VM; killed")
                time.sleep(0.2)
        finally:
            _stop(proc)
            for s, h in prev.items():
                signal.signal(s, h)
        sys.stdout.flush()
        total = time.monotonic() - t0
        if not (xfer / "started").exists():
            raise Unavailable(f"the VM stopped before running the command (qemu rc={proc.returncode}); "
                              f"kernel log tail:\n{_console_tail(xfer)}")
        rc_file = xfer / "rc"
        if not rc_file.exists():
            raise RuntimeError(f"no exit status from the guest (qemu rc={proc.returncode}); "
                               f"kernel log tail:\n{_console_tail(xfer)}")
        if not (xfer / "vcan").exists():
            raise RuntimeError("the guest could not bring up vcan0 (see the output above)")
        return VmResult(int(rc_file.read_text().strip()), total if boot_s is None else boot_s, total)
