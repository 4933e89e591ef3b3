"""Recorded drives: the input of a replay, from a built-in name, a drive CSV or a CAN log.

A :class:`~fs_ecu.logs.drive.Drive` is what a car-following recording holds: time, the recording
(following) vehicle's speed, and the radar's gap and relative speed to its
lead (NaN where there was no target). Three sources:

* drive CSVs in the format of ``../shared/data``, read by the shared reader
  :func:`fs_ecu.logs.drive.read_drive_csv`;
* CAN logs in the fs_ecu DBC format (EGO_SPEED / RADAR_LEAD frames), read with
  python-can's readers (.asc, .blf, .csv, .log, .trc, ...) and checked with
  the fs_ecu codec (CRC, counter, ranges); raw vehicle logs that
  ``fs_ecu.logs.decode`` decodes (the Toyota RAV4 TSS-P candump) as a fallback;
* built-in synthetic drives (:mod:`hil.synthetic`), so the project runs
  without ``../shared``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fs_ecu.logs.drive import Drive, DriveError, read_drive_csv
from fs_ecu.logs.formats import LogFormatError, can_log_messages, csv_kind, is_csv, is_drive_csv

from .synthetic import BUILTIN, builtin_drive

__all__ = ["Drive", "DriveError", "load_drive", "load_drive_canlog"]


def load_drive_canlog(path: str | Path, name: str | None = None) -> Drive:
    """Build a drive from a CAN log of EGO_SPEED / RADAR_LEAD frames (fs_ecu DBC).

    One sample per accepted RADAR_LEAD frame; the ego speed is interpolated
    from the EGO_SPEED frames. Frames rejected by the codec (CRC, counter,
    range) are counted in ``info['rejected']`` and skipped.
    """
    from fs_ecu.can.codec import FsCodec

    src = str(path)
    if not Path(path).is_file():
        raise DriveError(src, "no such CAN log")
    codec = FsCodec(rx=("EGO_SPEED", "RADAR_LEAD"), tx=())
    ego_t: list[float] = []
    ego_v: list[float] = []
    radar: list[tuple[float, float, float]] = []
    frames = 0
    try:
        for msg in can_log_messages(path):
            frames += 1
            got = codec.receive(msg)
            if got is None:
                continue
            msg_name, sig = got
            if msg_name == "EGO_SPEED":
                ego_t.append(msg.timestamp)
                ego_v.append(sig["SPEED"])
            elif sig["LEAD_VALID"] >= 0.5:
                radar.append((msg.timestamp, sig["LEAD_GAP"], sig["LEAD_REL_SPEED"]))
            else:
                radar.append((msg.timestamp, math.nan, math.nan))
    except LogFormatError as exc:
        raise DriveError(src, exc.reason) from None
    if len(ego_t) < 2 or len(radar) < 2:
        vehicle = _vehicle_log(path, name)   # not the fs_ecu DBC: a vehicle log fs_ecu.logs.decode knows?
        if vehicle is not None:
            return vehicle
        raise DriveError(src, f"needs >= 2 valid EGO_SPEED and RADAR_LEAD frames (fs_ecu DBC); found "
                              f"{len(ego_t)} and {len(radar)} among {frames} frames "
                              f"(rejected: {codec.stats.as_dict()['rejected']})")
    rt = np.array([r[0] for r in radar])
    keep = np.concatenate([[True], np.diff(rt) > 0])
    rt = rt[keep]
    gap = np.array([r[1] for r in radar])[keep]
    rel = np.array([r[2] for r in radar])[keep]
    et, ev = np.array(ego_t), np.array(ego_v)
    order = np.argsort(et, kind="stable")
    v = np.interp(rt, et[order], ev[order])
    info = {"frames": frames, "rejected": codec.stats.as_dict()["rejected"]}
    return Drive(name or Path(path).stem, rt - rt[0], v, gap, rel, None, source=src,
                 description="CAN log (fs_ecu DBC)", gap_resolution=0.01, info=info)


def _vehicle_log(path: str | Path, name: str | None, profile: str | None = None,
                 rate_hz: float = 10.0) -> Drive | None:
    """A raw vehicle log (the RAV4 TSS-P candump, a libpanda CSV of a TSS2 RAV4) via fs_ecu.logs.decode, at
    `rate_hz`, with `profile` (None: the detected one); None if not."""
    try:
        from fs_ecu.logs.decode import decode_log
        from fs_ecu.logs.decode.detect import detect_profile
        profile = profile or detect_profile(path)
        res = decode_log(path, profile=profile, rate_hz=rate_hz)
    except Exception:  # not that kind of log either: the caller reports the fs_ecu DBC finding
        return None
    s = res.series or {}
    if not res.meta.get("accepted") or "ego_speed" not in s:
        return None
    ok = np.isfinite(s["ego_speed"]) & (s["ego_valid"] > 0)
    if ok.sum() < 2:
        return None
    lead = (s["lead_valid"] > 0) & np.isfinite(s["gap"]) & np.isfinite(s["rel_speed"])
    t = s["t"][ok]
    return Drive(name or Path(path).stem, t - t[0], s["ego_speed"][ok], np.where(lead, s["gap"], np.nan)[ok],
                 np.where(lead, s["rel_speed"], np.nan)[ok], None, source=str(path),
                 description=f"vehicle CAN log decoded by fs_ecu.logs.decode ({profile}, {rate_hz:g} Hz)",
                 gap_resolution=0.01, info={"frames": res.meta.get("frames"), "rejected": res.meta.get("rejected")})


def load_drive(spec: str | Path) -> Drive:
    """A built-in drive name (see ``hil.synthetic.BUILTIN``), a drive CSV or a CAN log.

    A built-in may carry an excerpt, ``NAME@T0:T1``; so may a file path.
    """
    text = str(spec)
    window = None
    if "@" in text:
        text, _, rng = text.rpartition("@")
        try:
            a, b = rng.split(":")
            window = (float(a), float(b))
        except ValueError:
            raise DriveError(str(spec), "an excerpt is written DRIVE@T0:T1 (seconds)") from None
    if text in BUILTIN:
        drive = builtin_drive(text)
    else:
        path = Path(text)
        if not path.exists():
            raise DriveError(text, f"no such file, and not a built-in drive ({sorted(BUILTIN)})")
        if is_drive_csv(path):
            drive = read_drive_csv(path)
        elif is_csv(path) and csv_kind(path)[0] == "libpanda":   # the study's logger: a TSS2 RAV4's bus
            logged = _vehicle_log(path, None)
            if logged is None:
                raise DriveError(text, "a libpanda CSV without >= 2 valid SPEED frames")
            drive = logged
        else:
            drive = load_drive_canlog(path)
    return drive.excerpt(*window) if window else drive
