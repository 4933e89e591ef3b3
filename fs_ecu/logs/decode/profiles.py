"""Decoding profiles: which DBC, which integrity checks, which signals feed the time series.

A profile turns a :class:`FrameChunk` into accepted, decoded samples per
message (vectorized per message ID) and counts every rejected frame of its IDs
by reason, in the order :class:`fs_ecu.can.codec.FsCodec` checks them: frame type,
DLC, checksum, counter, range. Frames of other IDs are only counted.

* ``fs_ecu``: ``dbc/fs_ecu.dbc``; CRC-8/SAE-J1850 over the ID and bytes 0..6,
  and the 4-bit alive counter (a repeat or a jump rejects the frame; the
  counter re-syncs on it, exactly like the ECU's codec).
* every :class:`fs_ecu.vehicles.LogProfile` a vehicle folder declares (its ``logprofiles.py``):
  opendbc layouts (:mod:`fs_ecu.can.opendbc_dbc`, never a DBC of our own), the vehicle's
  vectorized checksum on every message that has a CHECKSUM signal (no counter, no range check).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fs_ecu.can.codec import Reject
from fs_ecu.can.dbc import dbc_path, load_dbc
from fs_ecu.can.crc import CRC_TABLE
from fs_ecu.logs.decode.frames import FrameChunk
from fs_ecu.logs.decode.layout import MessageLayout
from fs_ecu.vehicles import LogProfile, log_profiles

__all__ = ["Decoded", "Profile", "FsEcuProfile", "OpendbcProfile", "get_profile", "PROFILES", "fs_crc_vectorized"]

_CRC = np.asarray(CRC_TABLE, np.uint8)
E2E = ("COUNTER", "CHECKSUM")


def fs_crc_vectorized(frame_id: int, data: np.ndarray) -> np.ndarray:
    """fs_ecu frame CRC (see fs_ecu.can.crc.frame_crc) of every row: one table lookup per byte column."""
    n = data.shape[0]
    crc = np.full(n, _CRC[0xFF ^ (frame_id & 0xFF)], np.uint8)
    crc = _CRC[crc ^ np.uint8((frame_id >> 8) & 0x07)]
    for k in range(7):
        crc = _CRC[crc ^ data[:, k]]
    return crc ^ np.uint8(0xFF)


@dataclass
class Decoded:
    """Accepted samples of one chunk: per message name, times and physical signals."""

    messages: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    rejected_times: list[np.ndarray] = field(default_factory=list)   # times of rejected frames


@dataclass
class _Group:
    """The frames of one ID in a chunk: only the columns the checks and the decode read."""

    t: np.ndarray
    dlc: np.ndarray
    data: np.ndarray


class Profile:
    """Base: per-ID vectorized checks + decode from the DBC layout."""

    name = "base"
    dbc_file = ""
    messages: tuple[str, ...] = ()
    #: check every signal against its DBC [min|max] (our DBC's ranges are limits; opendbc's are not)
    range_checked = True

    def __init__(self) -> None:
        self.dbc, self.db = self.load_database()
        self.layouts: dict[int, MessageLayout] = {}
        for name in self.messages:
            msg = self.db.get_message_by_name(name)
            self.layouts[int(msg.frame_id)] = MessageLayout.from_cantools(msg)
        self.ids = np.array(sorted(self.layouts), np.uint32)
        self.accepted: Counter = Counter()                       # by message name
        self.rejected: Counter = Counter()                       # by Reject value
        self.rejected_by_message: dict[str, Counter] = {}
        self.other_frames = 0

    def load_database(self) -> tuple[Path, Any]:
        """(a path naming the layout source, the cantools database)."""
        path = dbc_path(self.dbc_file)
        return path, load_dbc(path)

    # ----------------------------------------------------------- checks
    def checksum_ok(self, layout: MessageLayout, data: np.ndarray) -> np.ndarray | None:
        return None

    def counter_ok(self, layout: MessageLayout, data: np.ndarray) -> np.ndarray | None:
        return None

    def _reject(self, name: str, reason: Reject, n: int) -> None:
        if n:
            self.rejected[reason.value] += n
            self.rejected_by_message.setdefault(name, Counter())[reason.value] += n

    def decode_chunk(self, chunk: FrameChunk) -> Decoded:
        out = Decoded()
        ours = np.isin(chunk.frame_id, self.ids)
        self.other_frames += int(chunk.frames_read - ours.sum())
        if not ours.any():
            return out
        idx = np.flatnonzero(ours)
        fids = chunk.frame_id[idx]
        # stable sort by ID (11-bit IDs sort as uint16: numpy's radix sort); per ID the frames stay in log order
        order = np.argsort(fids.astype(np.uint16) if self.ids.max() < 1 << 16 else fids, kind="stable")
        idx, fids = idx[order], fids[order]
        bounds = np.flatnonzero(np.diff(fids)) + 1
        wrong_type = chunk.is_extended | chunk.is_remote | chunk.is_error | chunk.is_fd
        for group in np.split(idx, bounds):
            layout = self.layouts[int(chunk.frame_id[group[0]])]
            sub = _Group(chunk.t[group], chunk.dlc[group], chunk.data[group])
            ok = np.ones(group.size, bool)
            bad = wrong_type[group]
            self._reject(layout.name, Reject.FRAME_TYPE, int(bad.sum()))
            ok &= ~bad
            bad = ok & (sub.dlc != layout.length)
            self._reject(layout.name, Reject.DLC, int(bad.sum()))
            ok &= ~bad
            cs = self.checksum_ok(layout, sub.data)
            if cs is not None:
                bad = ok & ~cs
                self._reject(layout.name, Reject.CHECKSUM, int(bad.sum()))
                ok &= ~bad
            if ok.any():
                pos = np.flatnonzero(ok)
                cnt = self.counter_ok(layout, sub.data[pos])
                if cnt is not None:
                    self._reject(layout.name, Reject.COUNTER, int((~cnt).sum()))
                    ok[pos[~cnt]] = False
            values = layout.decode(sub.data[ok]) if ok.any() else {k: np.zeros(0) for k in layout.signals}
            in_range = np.ones(int(ok.sum()), bool)
            if self.range_checked:
                for sname, sl in layout.signals.items():
                    if sname not in E2E:
                        in_range &= sl.in_range(values[sname])
            self._reject(layout.name, Reject.RANGE, int((~in_range).sum()))
            pos = np.flatnonzero(ok)
            ok[pos[~in_range]] = False
            rejected_t = sub.t[~ok]
            if rejected_t.size:
                out.rejected_times.append(rejected_t)
            msg = {k: v[in_range] for k, v in values.items()}
            msg["t"] = sub.t[ok]
            self.accepted[layout.name] += int(ok.sum())
            out.messages[layout.name] = msg
        return out

    def stats(self) -> dict[str, Any]:
        return {
            "accepted": dict(self.accepted),
            "rejected": dict(self.rejected),
            "rejected_by_message": {k: dict(v) for k, v in self.rejected_by_message.items()},
            "rejected_total": int(sum(self.rejected.values())),
            "other_id_frames": int(self.other_frames),
        }


class FsEcuProfile(Profile):
    """Our own bus: EGO_SPEED + RADAR_LEAD with CRC and alive counter."""

    name = "fs_ecu"
    dbc_file = "fs_ecu.dbc"
    messages = ("EGO_SPEED", "RADAR_LEAD")
    lead_messages = ("RADAR_LEAD",)

    def __init__(self) -> None:
        super().__init__()
        self._last_counter: dict[int, int] = {}
        self._counter_pos: dict[int, tuple[int, int]] = {}
        for fid, layout in self.layouts.items():
            c = layout.signals["COUNTER"]
            # COUNTER is Intel, 4 bits inside one byte (checked by FsCodec's _MessageSpec)
            self._counter_pos[fid] = (c.shift // 8, c.shift % 8)

    def checksum_ok(self, layout: MessageLayout, data: np.ndarray) -> np.ndarray:
        return fs_crc_vectorized(layout.frame_id, data) == data[:, layout.length - 1]

    def counter_ok(self, layout: MessageLayout, data: np.ndarray) -> np.ndarray:
        """Each counter must be the previous checked frame's +1 (mod 16); stateful across chunks."""
        byte, shift = self._counter_pos[layout.frame_id]
        c = ((data[:, byte] >> shift) & 0x0F).astype(np.int16)
        prev = np.empty_like(c)
        prev[1:] = c[:-1]
        last = self._last_counter.get(layout.frame_id)
        ok = np.empty(c.shape, bool)
        ok[1:] = c[1:] == ((prev[1:] + 1) & 0x0F)
        ok[0] = True if last is None else bool(c[0] == ((last + 1) & 0x0F))
        self._last_counter[layout.frame_id] = int(c[-1])
        return ok


class OpendbcProfile(Profile):
    """A vehicle folder's profile (:class:`fs_ecu.vehicles.LogProfile`) over opendbc layouts."""

    # opendbc's [min|max] are display hints, not limits: the checksum is the frames' integrity check
    range_checked = False

    def __init__(self, spec: LogProfile) -> None:
        self.spec = spec
        self.name = spec.name
        self.messages = spec.messages
        self.lead_messages = self.tracks = spec.tracks
        super().__init__()

    def load_database(self) -> tuple[Path, Any]:
        from fs_ecu.can.opendbc_dbc import merged_database
        return Path("opendbc-" + "+".join(self.spec.opendbc)), merged_database(*self.spec.opendbc)

    def checksum_ok(self, layout: MessageLayout, data: np.ndarray) -> np.ndarray | None:
        if "CHECKSUM" not in layout.signals:
            return None
        return self.spec.checksum(layout.frame_id, data, layout.length) == data[:, layout.length - 1]


def _opendbc(spec: LogProfile) -> Callable[[], Profile]:
    return lambda: OpendbcProfile(spec)


# Order matters on a tie of fs_ecu.logs.decode.detect (the first wins): ours, then the vehicles' in
# their folders' order (each folder says which of its own comes first).
PROFILES: dict[str, Callable[[], Profile]] = {
    FsEcuProfile.name: FsEcuProfile,
    **{spec.name: _opendbc(spec) for spec in log_profiles()},
}


def get_profile(name: str) -> Profile:
    try:
        return PROFILES[name]()
    except KeyError:
        raise ValueError(f"unknown profile {name!r}; choose one of {sorted(PROFILES)}") from None
