"""The vcan runner itself (hil/vcan), on the host: no vcan and no VM boot needed.

What boots a VM is exercised by the socketcan suite run through the runner (.ci/socketcan.sh).
"""

from __future__ import annotations

import gzip
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hil.vcan import EXIT_SKIPPED, initramfs, provision, qemu
from hil.vcan.cpio import CpioWriter
from hil.vcan.guestcmd import VCAN_SETUP, command_line, guest_script
from hil.vcan.runner import guest_env

BUSYBOX = Path("/bin/busybox")
needs_busybox = pytest.mark.skipif(not provision.is_static_elf(BUSYBOX),
                                   reason="no static /bin/busybox (apt-get install busybox-static) to read cpio")


def _runner(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.vcan", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=timeout)


@needs_busybox
def test_cpio_archive_is_read_back_by_busybox_cpio(tmp_path):
    buf = io.BytesIO()
    w = CpioWriter(buf)
    w.add_dir("bin")
    w.add_file("bin/hello", b"odd-sized payload\n", 0o755)   # 18 bytes: exercises the padding
    w.add_file("init", b"#!/bin/sh\n", 0o755)
    w.add_chardev("console", 5, 1)
    w.close()
    assert len(buf.getvalue()) % 4 == 0
    listing = subprocess.run([str(BUSYBOX), "cpio", "-t"], input=buf.getvalue(), capture_output=True, check=True)
    assert listing.stdout.decode().split() == ["bin", "bin/hello", "init", "console"]
    out = tmp_path / "x"
    out.mkdir()
    subprocess.run([str(BUSYBOX), "cpio", "-i", "-d"], input=buf.getvalue(), cwd=out, capture_output=True, check=True)
    assert (out / "bin" / "hello").read_bytes() == b"odd-sized payload\n"
    assert os.access(out / "bin" / "hello", os.X_OK)


def test_cpio_rejects_duplicate_names():
    w = CpioWriter(io.BytesIO())
    w.add_dir("bin")
    with pytest.raises(ValueError, match="duplicate"):
        w.add_dir("/bin/")


def _fake_moddir(tmp_path: Path) -> Path:
    moddir = tmp_path / "lib" / "modules" / "6.1.0-test"
    (moddir / "kernel").mkdir(parents=True)
    dep = {  # as depmod writes it: every (transitive) dependency, nearest first
        "kernel/fs/9p/9p.ko": ["kernel/net/9p/9pnet.ko", "kernel/fs/netfs/netfs.ko"],
        "kernel/net/9p/9pnet.ko": [],
        "kernel/net/9p/9pnet_virtio.ko": ["kernel/drivers/virtio/virtio_ring.ko", "kernel/net/9p/9pnet.ko"],
        "kernel/fs/netfs/netfs.ko": [],
        "kernel/drivers/virtio/virtio_ring.ko": [],
        "kernel/drivers/virtio/virtio_pci.ko": ["kernel/drivers/virtio/virtio_ring.ko"],
        "kernel/drivers/char/virtio_console.ko": ["kernel/drivers/virtio/virtio_ring.ko"],
        "kernel/fs/overlayfs/overlay.ko": [],
    }
    (moddir / "modules.dep").write_text("".join(f"{k}: {' '.join(v)}\n".replace(": \n", ":\n") for k, v in dep.items()))
    (moddir / "modules.builtin").write_text("kernel/drivers/virtio/virtio.ko\n")
    return moddir


def test_boot_modules_come_dependencies_first(tmp_path):
    order = initramfs.resolve_modules(_fake_moddir(tmp_path))
    assert len(order) == len(set(order)) == 8
    pos = {m: i for i, m in enumerate(order)}
    assert pos["kernel/net/9p/9pnet.ko"] < pos["kernel/net/9p/9pnet_virtio.ko"] < pos["kernel/fs/9p/9p.ko"]
    assert pos["kernel/drivers/virtio/virtio_ring.ko"] < pos["kernel/drivers/virtio/virtio_pci.ko"]
    assert pos["kernel/fs/netfs/netfs.ko"] < pos["kernel/fs/9p/9p.ko"]
    # a built-in module is not looked for; an absent one is an error naming it
    assert initramfs.resolve_modules(_fake_moddir(tmp_path / "b"), ("virtio",)) == []
    with pytest.raises(initramfs.InitramfsError, match="can_raw"):
        initramfs.resolve_modules(_fake_moddir(tmp_path / "c"), ("can-raw",))


@needs_busybox
def test_initramfs_from_the_cached_kernel(tmp_path):
    kernels = provision._cached_kernels(provision.cache_dir())
    if not kernels:
        pytest.skip(f"no kernel cached in {provision.cache_dir()} (python -m hil.vcan --prepare)")
    k = kernels[-1]
    path = initramfs.build_initramfs(k.moddir, BUSYBOX, tmp_path)
    assert initramfs.build_initramfs(k.moddir, BUSYBOX, tmp_path) == path, "cached, not rebuilt"
    raw = gzip.decompress(path.read_bytes())
    names = subprocess.run([str(BUSYBOX), "cpio", "-t"], input=raw, capture_output=True, check=True).stdout.decode().split()
    assert {"init", "bin/busybox", "dev/console", "mods/order"} <= set(names)
    assert "CONFIG_CAN_VCAN=m" in (k.root / "boot" / f"config-{k.version}").read_text()
    subprocess.run([str(BUSYBOX), "cpio", "-i", "-d", "mods/order"], input=raw, cwd=tmp_path, check=True,
                   capture_output=True)
    order = (tmp_path / "mods" / "order").read_text().split()
    assert order[-1] == "overlay.ko" and "9p.ko" in order and "virtio_console.ko" in order


def test_command_line_passes_arguments_verbatim():
    args = ["a b", "c'd", "$HOME", "*", "", 'e"f', "-n"]
    line = command_line([sys.executable, "-c", "import sys, json; print(json.dumps(sys.argv[1:]))", *args])
    out = subprocess.run(["sh", "-c", line], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == args
    with pytest.raises(ValueError):
        command_line([])


def test_guest_script_sets_cwd_env_and_vcan_before_the_command(tmp_path):
    script = guest_script(["pytest", "-q"], "/work/my dir", {"FS_ECU_X": "1 2", "PATH": "/usr/bin"}, "/run/m")
    lines = script.splitlines()
    assert lines[0].startswith("cd '/work/my dir' ||")
    assert VCAN_SETUP in script and script.index(VCAN_SETUP) < script.index("exec pytest -q")
    assert lines[-1] == "exec pytest -q"
    exports = "\n".join(ln for ln in lines if ln.startswith("export "))
    out = subprocess.run(["sh", "-c", exports + '\nprintf %s "$FS_ECU_X"'], capture_output=True, text=True).stdout
    assert out == "1 2"


def test_guest_env_marks_the_run_and_forwards_only_known_variables(monkeypatch):
    monkeypatch.setenv("FS_ECU_SOMETHING", "x")
    monkeypatch.setenv("UNRELATED_SECRET", "y")
    env = guest_env("vm")
    assert env["FS_ECU_VCAN_REQUIRED"] == "1" and env["FS_ECU_VCAN_MODE"] == "vm"
    assert env["FS_ECU_SOMETHING"] == "x" and "UNRELATED_SECRET" not in env
    assert env["TERM"] == "dumb"
    assert env["PATH"].split(":")[0] == str(Path(sys.executable).parent) or sys.prefix == sys.base_prefix


def test_overlays_cover_the_callers_top_directory():
    dirs = qemu.overlay_dirs("/work/main/tests")
    assert "/work" in dirs and "/tmp" in dirs and "/root" in dirs
    assert "/" not in dirs and "/proc" not in qemu.overlay_dirs("/proc/self")


@pytest.mark.skipif(not shutil.which("ldd"), reason="no ldd to cross-check against")
def test_static_elf_detection_agrees_with_ldd():
    candidates = [Path(sys.executable).resolve(), BUSYBOX, Path("/bin/sh").resolve()]
    for path in (p for p in candidates if p.exists()):
        dynamic = subprocess.run(["ldd", str(path)], capture_output=True, text=True).returncode == 0
        assert provision.is_static_elf(path) == (not dynamic), path
    assert not provision.is_static_elf(Path(__file__)), "not an ELF at all"


def test_vm_mode_without_tools_skips_with_the_reason(tmp_path):
    reason = tmp_path / "reason"
    env = {"FS_ECU_VCAN_QEMU": "/nonexistent/qemu-system-x86_64", "FS_ECU_VCAN_NO_INSTALL": "1"}
    res = _runner("--mode", "vm", "--skip-reason-file", str(reason), "--", "true", env=env)
    assert res.returncode == EXIT_SKIPPED, res.stderr
    assert "hil.vcan: skipped: missing qemu (/nonexistent/qemu-system-x86_64)" in res.stderr
    assert "FS_ECU_VCAN_NO_INSTALL" in reason.read_text()
    strict = _runner("--mode", "vm", "--strict", "--", "true", env=env)
    assert strict.returncode == 1 and "FAILED (--strict)" in strict.stderr


def test_host_mode_runs_with_vcan0_or_says_why_not():
    probe = "import os, sys; sys.exit(0 if os.path.exists('/sys/class/net/vcan0') else 3)"
    res = _runner("--mode", "host", "--", sys.executable, "-c", probe)
    if res.returncode == EXIT_SKIPPED:
        assert "hil.vcan: skipped:" in res.stderr and ("vcan0" in res.stderr or "SocketCAN" in res.stderr)
    else:
        assert res.returncode == 0, res.stderr


def test_no_command_is_a_usage_error():
    res = _runner()
    assert res.returncode == 2 and "no command given" in res.stderr
