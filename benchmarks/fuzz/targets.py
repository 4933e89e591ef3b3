"""Fuzz targets: one function per input path, each taking the fuzzer's bytes and checking invariants.

A target raises :class:`InvariantViolation` when an invariant breaks; any exception other than the
project's documented ones (:class:`fs_ecu.model.errors.FsEcuError` and its tree) escapes and is a
crash. The targets need no atheris: the tests run the committed seeds and regression inputs
through them directly; :mod:`benchmarks.fuzz.run` drives them with atheris for coverage.

Frame targets read the input as a sequence of frame records (:func:`frames`), so a mutated byte
changes one field of one frame. File targets write the input to a file and open it with the
project's reader, as the CLIs do.
"""

from __future__ import annotations

import copy
import io
import math
import os
import tempfile
import zipfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import can
import numpy as np

from fs_ecu.model.errors import FsEcuError

__all__ = ["TARGETS", "InvariantViolation", "Target", "frame_record", "frames"]

# time steps a frame record can choose (s): back-to-back, periods, a dropout
DT_CHOICES = (0.0, 0.001, 0.01, 0.02, 0.03, 0.1, 0.5, 3.0)
MAX_FRAMES = 64
FLAG_EXT, FLAG_REMOTE, FLAG_ERROR, FLAG_FD, FLAG_RAW_ID = 1, 2, 4, 8, 16


class InvariantViolation(AssertionError):
    """An input broke an invariant the input path promises (a wrong value, an uncounted frame)."""


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise InvariantViolation(what)


# ----------------------------------------------------------------------------------------- frames
def frame_record(frame_id_or_index: int, data: bytes, *, raw_id: bool = False, ext: bool = False,
                 remote: bool = False, error: bool = False, fd: bool = False, dt_choice: int = 2) -> bytes:
    """One frame as :func:`frames` reads it (for seeds and regression inputs)."""
    flags = (FLAG_EXT * ext | FLAG_REMOTE * remote | FLAG_ERROR * error | FLAG_FD * fd | FLAG_RAW_ID * raw_id
             | (dt_choice & 7) << 5)
    ident = frame_id_or_index.to_bytes(4, "little") if raw_id else bytes([frame_id_or_index & 0xFF])
    return bytes([flags]) + ident + bytes([len(data)]) + bytes(data)


def frames(data: bytes, ids: Sequence[int]) -> Iterator[tuple[can.Message, float]]:
    """(frame, time step) records: flags byte, an index into `ids` (or a raw 4-byte ID), length, data.

    The frame keeps whatever the record says (a DLC that disagrees with the ID, an extended or FD
    frame on one of our IDs, more than 8 bytes): the receivers must reject it, not the harness.
    """
    pos, n = 0, 0
    while pos < len(data) and n < MAX_FRAMES:
        flags = data[pos]
        pos += 1
        if flags & FLAG_RAW_ID:
            fid = int.from_bytes(data[pos:pos + 4].ljust(4, b"\0"), "little") & 0x1FFFFFFF
            pos += 4
        else:
            fid = ids[data[pos] % len(ids)] if pos < len(data) else ids[0]
            pos += 1
        length = data[pos] % 65 if pos < len(data) else 0
        pos += 1
        payload = data[pos:pos + length]
        pos += length
        ext, fd = bool(flags & FLAG_EXT), bool(flags & FLAG_FD)
        if not ext:
            fid &= 0x7FF if not flags & FLAG_RAW_ID else 0x1FFFFFFF
        msg = can.Message(arbitration_id=fid, data=payload, is_extended_id=ext or fid > 0x7FF,
                          is_remote_frame=bool(flags & FLAG_REMOTE), is_error_frame=bool(flags & FLAG_ERROR),
                          is_fd=fd, dlc=len(payload), check=False)
        n += 1
        yield msg, DT_CHOICES[flags >> 5]


def _copy(value: Any) -> Any:
    """A fresh copy of a container; any other value as it is (project objects are restored in place)."""
    return copy.copy(value) if isinstance(value, (list, dict, set, bytearray, np.ndarray)) else value


class _Resettable:
    """A receiver built once, put back into its just-built state before each input.

    Building a vehicle interface takes milliseconds (DBC layouts); the fuzzer runs thousands of
    inputs a second. Every project object reachable from the root (not the static layouts) has its
    attributes saved and restored, containers copied, so no state leaks from one input to the next.
    """

    STATIC = ("cantools", "fs_ecu.can.motorola", "fs_ecu.vehicles.toyota_rav4_tss2.txchannel", "fs_ecu.can.tx_channel",
              "fs_ecu.can.packer")

    def __init__(self, root: Any) -> None:
        self.root = root
        self.saved: list[tuple[Any, dict[str, Any]]] = []
        seen: set[int] = set()
        stack = [root]
        while stack:
            obj = stack.pop()
            if id(obj) in seen or isinstance(obj, (str, bytes, int, float, bool, type(None), np.ndarray)):
                continue
            seen.add(id(obj))
            if isinstance(obj, dict):
                stack += list(obj.values())
                continue
            if isinstance(obj, (list, tuple, set, frozenset)):
                stack += list(obj)
                continue
            module = type(obj).__module__ or ""
            if not module.startswith("fs_ecu") or module.startswith(self.STATIC):
                continue
            attrs = dict(vars(obj)) if hasattr(obj, "__dict__") else {}
            for cls in type(obj).__mro__:
                for name in getattr(cls, "__slots__", ()):
                    if hasattr(obj, name):
                        attrs[name] = getattr(obj, name)
            self.saved.append((obj, {k: _copy(v) for k, v in attrs.items()}))
            stack += [v.__self__ if hasattr(v, "__self__") else v for v in attrs.values()]

    def reset(self) -> Any:
        for obj, attrs in self.saved:
            for name, value in attrs.items():
                object.__setattr__(obj, name, _copy(value))
        return self.root


@cache
def _interface(vehicle: str, profile: str) -> _Resettable:
    from fs_ecu.vehicles import make_interface
    from fs_ecu.model.config import load_config

    return _Resettable(make_interface(vehicle, load_config(profile)))


def _check_car_state(cs: Any, ranges: dict[str, tuple[float, float]], rejected_before: int) -> None:
    for name in ("ego_speed", "lead_gap", "lead_rel_speed"):
        v = getattr(cs, name)
        _check(isinstance(v, float) and not math.isnan(v), f"CarState.{name} = {v!r}")
        lo, hi = ranges[name]
        _check(lo <= v <= hi or (name == "lead_gap" and v == math.inf and not cs.lead_valid),
               f"CarState.{name} = {v!r} outside [{lo}, {hi}]")
    _check(cs.lead_valid or (cs.lead_gap == math.inf and cs.lead_rel_speed == 0.0),
           f"no lead but gap {cs.lead_gap!r}, rel {cs.lead_rel_speed!r}")
    if cs.set_speed is not None:
        _check(math.isfinite(cs.set_speed) and cs.set_speed > 0.0, f"CarState.set_speed = {cs.set_speed!r}")
    _check(cs.frames_rejected >= rejected_before, "frames_rejected went down")


def _receive(iface: Any, data: bytes, ranges: dict[str, tuple[float, float]]) -> None:
    """Feed the records to `iface`; every frame is accepted or counted as rejected by reason."""
    ids = tuple(iface.rx_ids)
    stats = iface.stats
    now, n, rejected = 0.0, 0, 0
    for msg, dt in frames(data, ids):
        now += dt
        before = sum(stats.accepted.values()) + sum(stats.rejected.values())
        got = iface.receive(msg, now)
        n += 1
        after = sum(stats.accepted.values()) + sum(stats.rejected.values())
        _check(after == before + 1, f"frame {msg} counted {after - before} times")
        _check(got is (None if msg.arbitration_id not in ids else True) or got is False and msg.arbitration_id in ids,
               f"receive returned {got!r} for {msg}")   # None: not our ID; True/False: accepted/rejected
        cs = iface.car_state(now)
        _check_car_state(cs, ranges, rejected)
        rejected = cs.frames_rejected
    _check(sum(stats.accepted.values()) + sum(stats.rejected.values()) == n, "a frame went uncounted")


@cache
def _fs_ranges() -> dict[str, tuple[float, float]]:
    from fs_ecu.can.dbc import load_dbc

    radar, ego = load_dbc().get_message_by_name("RADAR_LEAD"), load_dbc().get_message_by_name("EGO_SPEED")

    def rng(msg: Any, sig: str) -> tuple[float, float]:
        s = msg.get_signal_by_name(sig)
        return float(s.minimum), float(s.maximum)

    return {"ego_speed": rng(ego, "SPEED"), "lead_gap": rng(radar, "LEAD_GAP"),
            "lead_rel_speed": rng(radar, "LEAD_REL_SPEED")}


def fs_receive(data: bytes) -> None:
    """fs_ecu DBC frames -> FsCodec (CRC, counter, DLC, ranges) -> RxState -> CarState."""
    _receive(_interface("fs_ecu", "paper").reset(), data, _fs_ranges())


def toyota_receive(data: bytes) -> None:
    """RAV4 TSS2 frames of both buses (powertrain and radar) -> ToyotaReceiver -> CarState."""
    from fs_ecu.vehicles.toyota_rav4_tss2.carstate import MAX_TRACK_REL_MPS, NO_TARGET_M

    ranges = {"ego_speed": (0.0, 655.35 / 3.6), "lead_gap": (0.0, NO_TARGET_M),
              "lead_rel_speed": (-MAX_TRACK_REL_MPS, MAX_TRACK_REL_MPS)}
    _receive(_interface("toyota_rav4_tss2", "toyota_rav4_tss2").reset(), data, ranges)


# ------------------------------------------------------------------------------------------ files
@cache
def _scratch() -> Path:
    base = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None
    return Path(tempfile.mkdtemp(prefix="fs-fuzz-", dir=base))


def _file(name: str, data: bytes) -> Path:
    path = _scratch() / name
    path.write_bytes(data)
    return path


def _check_chunks(reader: Any) -> int:
    n = 0
    for chunk in reader:
        k = len(chunk)
        _check(chunk.data.shape == (k, 8) and chunk.frame_id.shape == (k,), "chunk arrays disagree in length")
        _check(bool(np.all(np.isfinite(chunk.t))), "a frame time is not finite")
        _check(bool(np.all(chunk.frame_id < (1 << 29))), "a frame ID beyond 29 bits")
        _check(bool(np.all((chunk.dlc >= 0) & (chunk.dlc <= 64))), "a DLC outside 0..64")
        _check(bool(np.all(chunk.channel >= 0)) and bool(np.all(chunk.channel < max(1, len(reader.channel_names)))),
               "a channel code without a name")
        n += k
    _check(reader.frames_read >= n, "more frames out than read")
    return n


def _read_log(suffix: str, data: bytes) -> None:
    from fs_ecu.logs.decode.readers import FrameReader

    try:
        reader = FrameReader(_file(f"input{suffix}", data), block_bytes=256, chunk_frames=64)
        _check_chunks(reader)
    except FsEcuError:
        pass


def candump_log(data: bytes) -> None:
    """A candump -L log (the block parser and its line-by-line fallback)."""
    _read_log(".log", data)


@cache
def _python_can_plugins_scanned_once() -> None:
    """python-can rescans its reader plugins (package entry points, ~60 ms) on every LogReader; the set
    cannot change within a fuzz run, so scan once and keep it (the readers themselves are untouched)."""
    from can.io import player

    update = getattr(player, "_update_reader_plugins", None)
    if update is not None:
        update()
        player._update_reader_plugins = lambda: None


def asc_log(data: bytes) -> None:
    """A Vector ASC log, read with python-can's reader as decode reads it."""
    _python_can_plugins_scanned_once()
    _read_log(".asc", data)


def libpanda_csv(data: bytes) -> None:
    """A libpanda CSV (Time,Bus,MessageID,Message,MessageLength)."""
    _read_log(".csv", data)


def drive_csv(data: bytes) -> None:
    """A drive CSV (t_s, ego_speed_mps, lead_gap_m, rel_speed_mps[, ego_accel_mps2])."""
    from fs_ecu.logs.drive import read_drive_csv

    try:
        drive = read_drive_csv(_file("drive.csv", data))
    except FsEcuError:
        return
    _check(bool(np.all(np.isfinite(drive.t))) and bool(np.all(np.isfinite(drive.ego_speed))),
           "a non-finite time or speed in a drive")
    _check(bool(np.array_equal(np.isnan(drive.gap), np.isnan(drive.rel_speed))), "gap and rel_speed disagree")


def config_yaml(data: bytes) -> None:
    """An ECU configuration YAML (load_config on a file)."""
    from fs_ecu.model.config import load_config

    try:
        config = load_config(_file("config.yaml", data))
    except FsEcuError:
        return
    _check(len(config.params_sha256()) == 64, "a loaded config without a parameter hash")


NPZ_MEMBERS = ("gap", "rel_speed", "ego_speed", "value", "meta")
NPZ_SEP = b"\n--npz--\n"


def npz_from_parts(parts: Sequence[bytes]) -> bytes:
    """A zip whose members are `parts` as the .npy files of a table (so CRCs hold and numpy reads them)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name, part in zip(NPZ_MEMBERS, parts):
            zf.writestr(f"{name}.npy", part)
    return buf.getvalue()


def table_npz(data: bytes) -> None:
    """SafetyTable.load: the raw bytes (first byte even) or a zip of the .npy parts (odd)."""
    from fs_ecu.model.table import SafetyTable

    if not data:
        return
    body = data[1:] if data[0] % 2 == 0 else npz_from_parts(data[1:].split(NPZ_SEP))
    try:
        table = SafetyTable.load(_file("table.npz", body))
    except FsEcuError:
        return
    for axis in (table.gap, table.rel_speed, table.ego_speed):
        _check(axis.ndim == 1 and axis.size >= 2 and bool(np.all(np.diff(axis) > 0)), "an axis not increasing")
    v = table.value_at(float(table.gap[0]), float(table.rel_speed[0]), float(table.ego_speed[0]))
    _check(isinstance(v, float), f"value_at returned {v!r}")


@dataclass(frozen=True)
class Target:
    name: str
    run: Callable[[bytes], None]
    max_len: int          # libFuzzer's -max_len for this target


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("fs_receive", fs_receive, 1024),
    Target("toyota_receive", toyota_receive, 1024),
    Target("candump_log", candump_log, 4096),
    Target("asc_log", asc_log, 4096),
    Target("libpanda_csv", libpanda_csv, 4096),
    Target("drive_csv", drive_csv, 4096),
    Target("config_yaml", config_yaml, 4096),
    Target("table_npz", table_npz, 8192),
)}
