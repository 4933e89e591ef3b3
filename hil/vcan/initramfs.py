"""Build the VM's initramfs: busybox-static, ``/init`` (``guest_init.sh``) and the few modules
needed before the host root is mounted (virtio, 9p, overlay).

The archive is cached under a name derived from everything that goes into it, so changing
``guest_init.sh``, the kernel or busybox rebuilds it and nothing else does.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import lzma
import os
from importlib import resources
from pathlib import Path

from fs_ecu.model.errors import FsEcuError

from .cpio import CpioWriter

__all__ = ["BOOT_MODULES", "InitramfsError", "resolve_modules", "build_initramfs", "init_script"]

# Loaded in dependency order by /init. virtio_console gives /dev/hvc0 (the command's output).
BOOT_MODULES = ("virtio_pci", "virtio_console", "9pnet_virtio", "9p", "overlay")


class InitramfsError(FsEcuError, RuntimeError):
    """The kernel tree or busybox cannot make a working initramfs."""


def init_script() -> bytes:
    return resources.files(__package__).joinpath("guest_init.sh").read_bytes()


def _module_key(path: str) -> str:
    """``kernel/fs/9p/9p.ko.xz`` -> ``9p``; dashes and underscores are the same to modprobe."""
    name = os.path.basename(path)
    for ext in (".ko.xz", ".ko.zst", ".ko.gz", ".ko"):
        if name.endswith(ext):
            name = name[: -len(ext)]
            break
    return name.replace("-", "_")


def resolve_modules(moddir: Path, wanted: tuple[str, ...] = BOOT_MODULES) -> list[str]:
    """Module files (relative to ``moddir``) to insmod, dependencies first; built-ins skipped."""
    dep_file = moddir / "modules.dep"
    if not dep_file.is_file():
        raise InitramfsError(f"{dep_file} missing (run depmod on the extracted kernel)")
    deps: dict[str, tuple[str, list[str]]] = {}
    for line in dep_file.read_text().splitlines():
        path, _, rest = line.partition(":")
        deps[_module_key(path)] = (path, rest.split())
    builtin_file = moddir / "modules.builtin"
    builtin = {_module_key(p) for p in builtin_file.read_text().split()} if builtin_file.is_file() else set()
    order: list[str] = []

    def visit(key: str, chain: tuple[str, ...]) -> None:
        key = key.replace("-", "_")
        if key in builtin:
            return
        if key not in deps:
            raise InitramfsError(f"module {key} not in {dep_file} (needed by {' <- '.join(chain) or 'init'})")
        path, needs = deps[key]
        if path in order:
            return
        for dep in needs:          # modules.dep lists direct and indirect deps; order them ourselves
            visit(_module_key(dep), chain + (key,))
        if path not in order:
            order.append(path)

    for name in wanted:
        visit(name, ())
    return order


def _module_bytes(path: Path) -> bytes:
    data = path.read_bytes()
    if path.name.endswith(".xz"):
        return lzma.decompress(data)     # busybox insmod wants plain ELF
    if path.name.endswith(".gz"):
        return gzip.decompress(data)
    if path.name.endswith(".zst"):
        raise InitramfsError(f"{path}: zstd-compressed modules are not supported")
    return data


def build_initramfs(moddir: Path, busybox: Path, cache_dir: Path) -> Path:
    """Return the cached initramfs for this kernel module tree and busybox, building it if needed."""
    modules = resolve_modules(moddir)
    script = init_script()
    bb = busybox.read_bytes()
    h = hashlib.sha256(script + bb + moddir.name.encode() + "\n".join(modules).encode())
    out = cache_dir / f"initramfs-{moddir.name}-{h.hexdigest()[:12]}.cpio.gz"
    if out.is_file():
        return out
    raw = io.BytesIO()
    w = CpioWriter(raw)
    for d in ("bin", "dev", "proc", "sys", "newroot", "mods", "ovl", "tmp"):
        w.add_dir(d)
    w.add_chardev("dev/console", 5, 1)   # so the kernel can give /init a console before devtmpfs
    w.add_file("bin/busybox", bb, 0o755)
    w.add_file("init", script, 0o755)
    names = []
    for rel in modules:
        name = _module_key(rel) + ".ko"
        w.add_file(f"mods/{name}", _module_bytes(moddir / rel))
        names.append(name)
    w.add_file("mods/order", ("\n".join(names) + "\n").encode())
    w.close()
    tmp = out.with_suffix(f".tmp{os.getpid()}")
    tmp.write_bytes(gzip.compress(raw.getvalue(), compresslevel=6, mtime=0))
    os.replace(tmp, out)
    return out
