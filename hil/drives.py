"""Recorded drives: the input of a replay.

A :class:`Drive` is what a car-following recording holds: time, the recording
(following) vehicle's speed, and the radar's gap and relative speed to its
lead (NaN where there was no target). Three sources:

* drive CSVs in the format of ``../shared/data`` (``t_s, ego_speed_mps,
  lead_gap_m, rel_speed_mps[, ego_accel_mps2]``; empty gap = no target);
* CAN logs in the fs_ecu DBC format (EGO_SPEED / RADAR_LEAD frames), read with
  python-can's readers (.asc, .blf, .csv, .log, .trc, ...) and checked with
  the fs_ecu codec (CRC, counter, ranges); raw vehicle logs that
  ``fs_ecu.logs.decode`` decodes (the Toyota RAV4 TSS-P candump) as a fallback;
* built-in synthetic drives (:mod:`hil.synthetic`), so the project runs
  without ``../shared``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Drive", "DriveError", "load_drive", "load_drive_csv", "load_drive_canlog", "CAN_LOG_SUFFIXES"]

CAN_LOG_SUFFIXES = (".asc", ".blf", ".log", ".trc", ".mf4", ".db", ".txt")
_COLUMNS = ("t_s", "ego_speed_mps", "lead_gap_m", "rel_speed_mps")


class DriveError(ValueError):
    """A drive that cannot be replayed: names the source and what is wrong."""

    def __init__(self, source: str, reason: str) -> None:
        self.source, self.reason = source, reason
        super().__init__(f"{source}: {reason}")


@dataclass(frozen=True)
class Drive:
    """A recorded (or synthetic) car-following drive, sampled at times ``t``."""

    name: str
    t: np.ndarray
    ego_speed: np.ndarray
    gap: np.ndarray            # NaN: no target
    rel_speed: np.ndarray      # lead minus ego; NaN where gap is NaN
    ego_accel: np.ndarray | None = None
    source: str = "<memory>"
    description: str = ""
    gap_resolution: float = 0.0  # quantisation step of the recorded gap (1.0 m for the real drives)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        src = self.source
        t = np.asarray(self.t, dtype=float)
        n = t.size
        if n < 2:
            raise DriveError(src, f"a drive needs at least 2 samples, got {n}")
        arrays = {"t": t}
        for key in ("ego_speed", "gap", "rel_speed"):
            a = np.asarray(getattr(self, key), dtype=float)
            if a.shape != (n,):
                raise DriveError(src, f"{key} has shape {a.shape}, expected ({n},)")
            arrays[key] = a
        if not np.all(np.isfinite(t)):
            raise DriveError(src, "t has non-finite values")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise DriveError(src, f"t must be strictly increasing (sample {bad[0] + 1}: {t[bad[0]]} -> {t[bad[0] + 1]})")
        v = arrays["ego_speed"]
        if not np.all(np.isfinite(v)) or np.any(v < -0.05):
            i = int(np.nonzero(~np.isfinite(v) | (v < -0.05))[0][0])
            raise DriveError(src, f"ego_speed must be finite and >= 0 (sample {i}: {v[i]})")
        arrays["ego_speed"] = np.maximum(v, 0.0)
        g, r = arrays["gap"], arrays["rel_speed"]
        if np.any(np.isnan(g) != np.isnan(r)):
            i = int(np.nonzero(np.isnan(g) != np.isnan(r))[0][0])
            raise DriveError(src, f"gap and rel_speed must be both present or both empty (sample {i})")
        if np.any(np.isinf(g) | np.isinf(r)) or np.any(g[~np.isnan(g)] < 0):
            raise DriveError(src, "gap must be >= 0 and finite, rel_speed finite")
        for key, a in arrays.items():
            object.__setattr__(self, key, a)
        if self.ego_accel is not None:
            a = np.asarray(self.ego_accel, dtype=float)
            if a.shape != (n,):
                raise DriveError(src, f"ego_accel has shape {a.shape}, expected ({n},)")
            object.__setattr__(self, "ego_accel", a)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def has_lead(self) -> np.ndarray:
        return ~np.isnan(self.gap)

    def excerpt(self, t0: float, t1: float) -> "Drive":
        """The samples with t0 <= t <= t1 (times kept, so plots line up with the full drive)."""
        m = (self.t >= t0) & (self.t <= t1)
        if m.sum() < 2:
            raise DriveError(self.source, f"excerpt [{t0}, {t1}] s holds fewer than 2 samples "
                                          f"(drive covers {self.t[0]:.1f}..{self.t[-1]:.1f} s)")
        acc = None if self.ego_accel is None else self.ego_accel[m]
        return replace(self, name=f"{self.name}[{t0:g}-{t1:g}]", t=self.t[m], ego_speed=self.ego_speed[m],
                       gap=self.gap[m], rel_speed=self.rel_speed[m], ego_accel=acc)


def _cell(value: str, src: str, line: int, column: str) -> float:
    value = value.strip()
    if value == "":
        return math.nan
    try:
        out = float(value)
    except ValueError:
        raise DriveError(src, f"line {line}: column {column!r} is not a number: {value!r}") from None
    if not math.isfinite(out):
        raise DriveError(src, f"line {line}: column {column!r} is not finite: {value!r}")
    return out


def load_drive_csv(path: str | Path, name: str | None = None) -> Drive:
    """Load a drive CSV in the ../shared/data format (see its README)."""
    src = str(path)
    try:
        fh = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise DriveError(src, f"cannot read: {exc.strerror or exc}") from None
    with fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        missing = [c for c in _COLUMNS if c not in header]
        if missing:
            raise DriveError(src, f"missing column(s) {missing}; found {header}")
        has_acc = "ego_accel_mps2" in header
        rows: list[tuple[float, ...]] = []
        for line, row in enumerate(reader, start=2):
            t = _cell(row["t_s"] or "", src, line, "t_s")
            v = _cell(row["ego_speed_mps"] or "", src, line, "ego_speed_mps")
            if math.isnan(t) or math.isnan(v):
                raise DriveError(src, f"line {line}: t_s and ego_speed_mps must not be empty")
            g = _cell(row["lead_gap_m"] or "", src, line, "lead_gap_m")
            r = _cell(row["rel_speed_mps"] or "", src, line, "rel_speed_mps")
            if math.isnan(g) != math.isnan(r):
                raise DriveError(src, f"line {line}: lead_gap_m and rel_speed_mps must be both present or both empty")
            a = _cell(row.get("ego_accel_mps2") or "", src, line, "ego_accel_mps2") if has_acc else math.nan
            rows.append((t, v, g, r, a))
    if len(rows) < 2:
        raise DriveError(src, f"a drive needs at least 2 data rows, got {len(rows)}")
    arr = np.array(rows, dtype=float)
    gaps = arr[:, 2][~np.isnan(arr[:, 2])]
    resolution = 1.0 if gaps.size and np.all(gaps == np.round(gaps)) else 0.0
    return Drive(name or Path(path).stem, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3],
                 arr[:, 4] if has_acc else None, source=src, description="drive CSV",
                 gap_resolution=resolution)


def load_drive_canlog(path: str | Path, name: str | None = None) -> Drive:
    """Build a drive from a CAN log of EGO_SPEED / RADAR_LEAD frames (fs_ecu DBC).

    One sample per accepted RADAR_LEAD frame; the ego speed is interpolated
    from the EGO_SPEED frames. Frames rejected by the codec (CRC, counter,
    range) are counted in ``info['rejected']`` and skipped.
    """
    import can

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
        with can.LogReader(path) as reader:
            for msg in reader:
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
    except (ValueError, OSError, NotImplementedError) as exc:
        raise DriveError(src, f"python-can cannot read this log: {exc}") from None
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


def _vehicle_log(path: str | Path, name: str | None, profile: str = "toyota_rav4_tssp",
                 rate_hz: float = 10.0) -> Drive | None:
    """A raw vehicle log (e.g. the Toyota RAV4 TSS-P candump) via fs_ecu.logs.decode, at `rate_hz`; None if not."""
    try:
        from fs_ecu.logs.decode import decode_log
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
    from .synthetic import BUILTIN, builtin_drive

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
        if path.suffix.lower() == ".csv" and _looks_like_drive_csv(path):
            drive = load_drive_csv(path)
        else:
            drive = load_drive_canlog(path)
    return drive.excerpt(*window) if window else drive


def _looks_like_drive_csv(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8") as fh:
            return "ego_speed_mps" in fh.readline()
    except (OSError, UnicodeDecodeError):
        return False
