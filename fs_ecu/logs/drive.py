"""A recorded car-following drive and the one reader of drive CSVs (the ``../shared/data`` format).

Why here: the HIL replays drives, the decoder and the overlay read them as series, and
``fs-reach data-fractions`` counts their states; all of them read the CSV with this reader and
get the same checks (line and column named) and the same :class:`Drive`. fs_ecu.logs is the
lowest layer every one of them may import.

Format: ``t_s, ego_speed_mps, lead_gap_m, rel_speed_mps[, ego_accel_mps2]``, an empty gap (and
relative speed) = no target; ``.csv.gz`` is read as well.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fs_ecu.logs.formats import DRIVE_CSV_COLUMNS, LogFormatError, open_text

__all__ = ["Drive", "DriveError", "read_drive_csv", "DRIVE_CSV_COLUMNS"]


class DriveError(LogFormatError):
    """A drive that cannot be used: names the source and what is wrong (the line and column where known)."""

    def __init__(self, source: str, reason: str) -> None:
        super().__init__(source, reason)


# What a car-following recording can hold: beyond these a value is not a measurement but a broken
# file (1e308 would pass every finiteness check and overflow the plots and the simulation instead).
MAX_SPEED_MPS = 100.0     # ego speed and |relative speed| (360 km/h)
MAX_GAP_M = 1000.0        # a radar gap (the sensors see about 250 m)
MAX_ACCEL_MPS2 = 50.0     # |ego acceleration| (5 g)
MAX_TIME_S = 1e10         # |t| (a Unix time in seconds fits)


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
        _check_bound(src, "t", t, MAX_TIME_S, "s")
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
        for key, bound, unit in (("ego_speed", MAX_SPEED_MPS, "m/s"), ("gap", MAX_GAP_M, "m"),
                                 ("rel_speed", MAX_SPEED_MPS, "m/s")):
            _check_bound(src, key, arrays[key], bound, unit)
        for key, a in arrays.items():
            object.__setattr__(self, key, a)
        if self.ego_accel is not None:
            a = np.asarray(self.ego_accel, dtype=float)
            if a.shape != (n,):
                raise DriveError(src, f"ego_accel has shape {a.shape}, expected ({n},)")
            _check_bound(src, "ego_accel", a, MAX_ACCEL_MPS2, "m/s^2")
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


def _check_bound(src: str, key: str, a: np.ndarray, bound: float, unit: str) -> None:
    """|a| <= bound where a is a number (NaN: no value); DriveError names the first sample beyond."""
    over = np.nonzero(np.abs(np.nan_to_num(a, nan=0.0)) > bound)[0]
    if over.size:
        i = int(over[0])
        raise DriveError(src, f"{key} beyond +-{bound:g} {unit} at sample {i} ({a[i]:g}): not a recorded value")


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


def _rows(reader: csv.DictReader, src: str) -> tuple[list[tuple[float, ...]], bool]:
    """The rows (t, v, gap, rel, accel) of a drive CSV, checked cell by cell; and whether it has ego_accel."""
    header = [c.strip() for c in reader.fieldnames or []]
    reader.fieldnames = header
    missing = [c for c in DRIVE_CSV_COLUMNS if c not in header]
    if missing:
        raise DriveError(src, f"missing columns {missing}; found {header}")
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
    return rows, has_acc


def read_drive_csv(path: str | Path, name: str | None = None) -> Drive:
    """Read a drive CSV in the ../shared/data format (see its README); DriveError names line and column."""
    src = str(path)
    try:
        fh = open_text(Path(path))
    except OSError as exc:
        raise DriveError(src, f"cannot read: {exc.strerror or exc}") from None
    with fh:
        try:
            rows, has_acc = _rows(csv.DictReader(fh), src)
        except (OSError, EOFError, UnicodeDecodeError, csv.Error) as exc:
            raise DriveError(src, f"cannot read: {exc}") from None
    if not rows:
        raise DriveError(src, "a drive CSV with a header but no data rows")
    if len(rows) < 2:
        raise DriveError(src, f"a drive needs at least 2 data rows, got {len(rows)}")
    arr = np.array(rows, dtype=float)
    gaps = arr[:, 2][~np.isnan(arr[:, 2])]
    resolution = 1.0 if gaps.size and np.all(gaps == np.round(gaps)) else 0.0
    return Drive(name or _stem(Path(path)), arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3],
                 arr[:, 4] if has_acc else None, source=src, description="drive CSV",
                 gap_resolution=resolution)


def _stem(path: Path) -> str:
    """The name without .csv / .csv.gz."""
    name = path.name
    for suffix in (".gz", ".csv"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
    return name
