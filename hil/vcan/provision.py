"""First-use setup of the VM: host packages (apt-get) and Debian's generic kernel (extracted,
never installed), cached so later runs start in seconds.

Why Debian's *generic* kernel: it has ``CONFIG_CAN_VCAN=m`` plus CAN_RAW/BCM/GW and 9p; the
cloud kernel has no CAN at all. Why extract with ``dpkg -x``: installing a kernel would touch
the host's boot setup, and we only need the image and the module tree.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator
from fs_ecu.model.errors import FsEcuError

__all__ = ["Unavailable", "Kernel", "Tools", "cache_dir", "ensure_tools", "ensure_kernel", "cache_lock"]

HOST_PACKAGES = ("qemu-system-x86", "busybox-static", "kmod", "iproute2")
KERNEL_META = "linux-image-amd64"


class Unavailable(FsEcuError, RuntimeError):
    """vcan0 cannot be had on this host (the reason is for humans: the suite reports it as a skip)."""


@dataclass(frozen=True)
class Tools:
    qemu: Path
    busybox: Path     # statically linked: the initramfs has no libc


@dataclass(frozen=True)
class Kernel:
    root: Path        # the dpkg -x tree
    version: str      # uname -r of the guest, e.g. 6.1.0-37-amd64

    @property
    def image(self) -> Path:
        return self.root / "boot" / f"vmlinuz-{self.version}"

    @property
    def moddir(self) -> Path:
        return self.root / "lib" / "modules" / self.version


def log(msg: str) -> None:
    print(f"hil.vcan: {msg}", file=sys.stderr, flush=True)


def cache_dir() -> Path:
    """``$FS_ECU_VCAN_CACHE``, else ``$XDG_CACHE_HOME/fs-ecu-vcan``, else ``~/.cache/fs-ecu-vcan``."""
    env = os.environ.get("FS_ECU_VCAN_CACHE")
    if env:
        return Path(env).expanduser().resolve()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return (Path(base) / "fs-ecu-vcan").resolve()


@contextmanager
def cache_lock(cache: Path) -> Iterator[None]:
    """Serialize first-use setup between concurrent runs (engineers and CI share a host)."""
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def is_static_elf(path: Path) -> bool:
    """True for an ELF64 executable with no PT_INTERP (no dynamic loader needed)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
            if head[:4] != b"\x7fELF" or head[4] != 2:
                return False
            phoff, = struct.unpack_from("<Q", head, 32)
            phentsize, phnum = struct.unpack_from("<HH", head, 54)
            fh.seek(phoff)
            table = fh.read(phentsize * phnum)
    except OSError:
        return False
    return all(struct.unpack_from("<I", table, i * phentsize)[0] != 3 for i in range(phnum))


def _run(cmd: list[str], what: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900,
                             env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
    except FileNotFoundError as exc:
        raise Unavailable(f"{what}: {cmd[0]} not found") from exc
    except subprocess.TimeoutExpired as exc:
        raise Unavailable(f"{what}: `{' '.join(cmd)}` timed out") from exc
    if res.returncode != 0:
        tail = (res.stderr or res.stdout).strip().splitlines()[-3:]
        raise Unavailable(f"{what}: `{' '.join(cmd)}` failed (rc={res.returncode}): {' | '.join(tail)}")
    return res


def _find_tools() -> tuple[Tools | None, list[str]]:
    qemu = Path(os.environ.get("FS_ECU_VCAN_QEMU") or shutil.which("qemu-system-x86_64") or "/usr/bin/qemu-system-x86_64")
    busybox = Path(os.environ.get("FS_ECU_VCAN_BUSYBOX") or "/bin/busybox")
    missing = []
    if not os.access(qemu, os.X_OK):
        missing.append(f"qemu ({qemu})")
    if not is_static_elf(busybox):
        missing.append(f"static busybox ({busybox})")
    # the guest runs the host's modprobe (autoload) and ip (creates vcan0) from the shared root
    for tool in ("/sbin/modprobe", "/sbin/depmod"):
        if not os.access(tool, os.X_OK):
            missing.append(tool)
    if not (shutil.which("ip") or os.access("/sbin/ip", os.X_OK)):
        missing.append("ip (iproute2)")
    return (None if missing else Tools(qemu, busybox)), missing


def _installs_allowed() -> bool:
    return os.environ.get("FS_ECU_VCAN_NO_INSTALL", "") in ("", "0")


def ensure_tools() -> Tools:
    """The host programs the VM needs, installed with apt-get on first use."""
    tools, missing = _find_tools()
    if tools:
        return tools
    pkgs = " ".join(HOST_PACKAGES)
    if not _installs_allowed():
        raise Unavailable(f"missing {', '.join(missing)} and FS_ECU_VCAN_NO_INSTALL is set "
                          f"(install: apt-get install {pkgs})")
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        raise Unavailable(f"missing {', '.join(missing)}; install them as root: apt-get install {pkgs}")
    log(f"first use: installing {pkgs} with apt-get (once; about a minute) ...")
    install = ["apt-get", "install", "-y", "-q", "--no-install-recommends", *HOST_PACKAGES]
    try:
        _run(install, "apt-get install")
    except Unavailable:
        log("apt-get install failed; running apt-get update and retrying ...")
        _run(["apt-get", "update", "-q"], "apt-get update")
        _run(install, "apt-get install")
    tools, missing = _find_tools()
    if not tools:
        raise Unavailable(f"still missing after apt-get install: {', '.join(missing)}")
    return tools


def _kernel_package() -> str:
    res = _run(["apt-cache", "depends", KERNEL_META], f"finding the kernel package behind {KERNEL_META}")
    m = re.search(r"Depends:\s*(linux-image-\d\S*)", res.stdout)
    if not m:
        raise Unavailable(f"apt-cache depends {KERNEL_META} names no linux-image-<version> package")
    return m.group(1)


def _cached_kernels(cache: Path) -> list[Kernel]:
    found = []
    for root in sorted(cache.glob("kernel-*")):
        if (root / ".complete").is_file():
            version = (root / ".complete").read_text().strip()
            k = Kernel(root, version)
            if k.image.is_file() and (k.moddir / "modules.dep").is_file():
                found.append(k)
    return found


def ensure_kernel(cache: Path) -> Kernel:
    """The cached kernel tree; on first use ``apt-get download`` + ``dpkg -x`` + ``depmod``."""
    cached = _cached_kernels(cache)
    if cached:
        return cached[-1]
    if not _installs_allowed():
        raise Unavailable(f"no kernel cached in {cache} and FS_ECU_VCAN_NO_INSTALL is set")
    pkg = _kernel_package()
    log(f"first use: downloading {pkg} (about 70 MB; extracted into {cache}, not installed) ...")
    with tempfile.TemporaryDirectory(dir=cache, prefix="download-") as tmp:
        work = Path(tmp)
        _run(["apt-get", "download", "-q", pkg], f"apt-get download {pkg}", cwd=work)
        debs = list(work.glob(f"{pkg}_*.deb"))
        if not debs:
            raise Unavailable(f"apt-get download {pkg} produced no .deb")
        tree = work / "tree"
        _run(["dpkg", "-x", str(debs[0]), str(tree)], f"dpkg -x {debs[0].name}")
        versions = [p.name for p in (tree / "lib" / "modules").iterdir()]
        if len(versions) != 1:
            raise Unavailable(f"{debs[0].name}: expected one module tree, found {versions}")
        version = versions[0]
        config = tree / "boot" / f"config-{version}"
        if "CONFIG_CAN_VCAN=m" not in config.read_text():
            raise Unavailable(f"{pkg} has no CONFIG_CAN_VCAN=m (a kernel without vcan is no use)")
        _run(["/sbin/depmod", "-b", str(tree), version], "depmod on the extracted kernel")
        (tree / ".complete").write_text(version + "\n")
        final = cache / f"kernel-{version}"
        if final.exists():
            shutil.rmtree(final)
        tree.rename(final)
    log(f"kernel {version} cached in {final}")
    return Kernel(final, version)
