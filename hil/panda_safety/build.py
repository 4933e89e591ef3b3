"""Compile the shim (``shim.c``) against the installed opendbc's safety headers, once, into a cache.

The library is keyed by everything that changes its code: the shim, every header under
``opendbc/safety``, opendbc's version, the compiler and its flags. It is built with ``$CC`` (else
``cc``) into ``$FS_ECU_PANDA_CACHE``, else ``$XDG_CACHE_HOME/fs-ecu-panda``, else
``~/.cache/fs-ecu-panda``; never into the source tree (an installed package may be read-only). A
build writes a temporary file and renames it, so concurrent first uses do not see half a library.

Each :func:`load` maps its own copy of the library: panda's safety state is C globals, so two
judges in one process (the HIL's and a test's) must not share them.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

from fs_ecu.model.errors import FsEcuError

__all__ = ["CDEF", "PandaSafetyUnavailable", "cache_dir", "library_path", "load", "opendbc_root"]

SHIM = Path(__file__).with_name("shim.c")
# as panda's firmware build: optimised C11 with GNU extensions (the headers use statement
# expressions); warnings on, so a header that changes meaning shows in the error of a failed build
CFLAGS = ("-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall", "-Wextra", "-Wno-pointer-to-int-cast")

#: the shim's entry points (hil/panda_safety/shim.c), as cffi reads them
CDEF = """
int fs_init(uint16_t mode, uint16_t param, int alt_experience);
void fs_set_timer(uint32_t t_us);
void fs_tick(void);
int fs_rx(uint8_t bus, uint32_t addr, bool extended, const uint8_t *data, uint8_t len);
int fs_tx(uint8_t bus, uint32_t addr, bool extended, const uint8_t *data, uint8_t len);
int fs_fwd(int bus, int addr);
bool fs_rx_checks_valid(void);
bool fs_controls_allowed(void);
bool fs_longitudinal_allowed(void);
bool fs_relay_malfunction(void);
bool fs_rx_checks_invalid(void);
bool fs_cruise_engaged_prev(void);
bool fs_gas_pressed_prev(void);
bool fs_brake_pressed_prev(void);
bool fs_vehicle_moving(void);
uint32_t fs_safety_mode_cnt(void);
"""


class PandaSafetyUnavailable(FsEcuError, RuntimeError):
    """panda's safety code cannot be built or loaded here (no cffi, no C compiler, no opendbc headers)."""


def cache_dir() -> Path:
    """``$FS_ECU_PANDA_CACHE``, else ``$XDG_CACHE_HOME/fs-ecu-panda``, else ``~/.cache/fs-ecu-panda``."""
    env = os.environ.get("FS_ECU_PANDA_CACHE")
    if env:
        return Path(env).expanduser().resolve()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return (Path(base) / "fs-ecu-panda").resolve()


def opendbc_root() -> Path:
    """The folder holding the ``opendbc`` package: the include root of ``"opendbc/safety/safety.h"``."""
    try:
        import opendbc
    except ImportError as exc:
        from fs_ecu.can.opendbc_dbc import OPENDBC_VERSION
        raise PandaSafetyUnavailable(f"opendbc is not installed (pip install opendbc=={OPENDBC_VERSION})",
                                     source="panda safety") from exc
    root = Path(opendbc.__file__).resolve().parent.parent
    if not (root / "opendbc" / "safety" / "safety.h").is_file():
        raise PandaSafetyUnavailable(f"opendbc at {root / 'opendbc'} ships no safety/safety.h",
                                     source="panda safety")
    return root


def _compiler() -> str:
    cc = os.environ.get("CC") or "cc"
    path = shutil.which(cc)
    if path is None:
        raise PandaSafetyUnavailable(f"no C compiler: {cc!r} is not on PATH (install one, or set $CC)",
                                     source="panda safety")
    return path


def _key(root: Path, cc: str) -> str:
    h = hashlib.sha256()
    try:
        version = metadata.version("opendbc")
    except metadata.PackageNotFoundError:
        version = "unknown"
    for part in (version, cc, " ".join(CFLAGS)):
        h.update(part.encode() + b"\0")
    h.update(SHIM.read_bytes())
    for header in sorted((root / "opendbc" / "safety").rglob("*.h")):
        h.update(str(header.relative_to(root)).encode() + b"\0" + header.read_bytes())
    return f"opendbc-{version}-{h.hexdigest()[:16]}"


def library_path() -> Path:
    """The compiled shim for the installed opendbc, built on first use."""
    root = opendbc_root()
    cc = _compiler()
    out_dir = cache_dir()
    lib = out_dir / f"libpanda_safety-{_key(root, cc)}.so"
    if lib.is_file():
        return lib
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so.tmp", dir=out_dir)
        os.close(fd)
    except OSError as exc:
        raise PandaSafetyUnavailable(f"cannot write the cache {out_dir}: {exc}", source="panda safety") from exc
    try:
        res = subprocess.run([cc, *CFLAGS, "-I", str(root), str(SHIM), "-o", tmp],
                             check=False, capture_output=True, text=True, timeout=300)
        if res.returncode != 0:
            tail = " | ".join(res.stderr.strip().splitlines()[-4:])
            raise PandaSafetyUnavailable(f"{cc} failed to build the shim (rc={res.returncode}): {tail}",
                                         source="panda safety")
        os.replace(tmp, lib)
    except subprocess.TimeoutExpired as exc:
        raise PandaSafetyUnavailable(f"{cc} timed out building the shim", source="panda safety") from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def load() -> tuple[Any, Any]:
    """(ffi, lib): a fresh copy of the shim, its panda state its own."""
    try:
        from cffi import FFI
    except ImportError as exc:
        raise PandaSafetyUnavailable("cffi is not installed (pip install 'fs-ecu[test]')",
                                     source="panda safety") from exc
    lib_path = library_path()
    ffi = FFI()
    ffi.cdef(CDEF)
    # dlopen maps one path once per process: a copy under its own name gets its own globals. The
    # copy can go as soon as it is mapped.
    copy = None
    try:
        try:
            fd, copy = tempfile.mkstemp(suffix=".so", prefix="panda-", dir=lib_path.parent)
        except OSError:     # a read-only cache (a prebuilt one): the copy goes to the temp folder
            fd, copy = tempfile.mkstemp(suffix=".so", prefix="panda-")
        os.close(fd)
        shutil.copyfile(lib_path, copy)
        lib = ffi.dlopen(copy)
    except OSError as exc:
        raise PandaSafetyUnavailable(f"cannot load {lib_path}: {exc}", source="panda safety") from exc
    finally:
        if copy is not None:
            os.unlink(copy)
    return ffi, lib
