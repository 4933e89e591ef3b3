"""Driving data overlaid on safe sets: which recorded states lie inside V > 0.

For every table, each data point with a valid lead and ego speed gets
V = table.interpolate(gap, rel_speed, ego_speed). V > 0 is inside the safe set;
V <= 0 is outside; points off the table's grid (NaN) are counted apart and
never as safe (``fraction_safe`` divides by *all* points). Per speed band
(each panel speed +- band) the same counts; the worst points are the lowest V
with their source and time stamp. The figure is drawn by
:mod:`fs_ecu.logs.overlay_plot`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.atomic import atomic_output
from fs_ecu.model.table import SafetyTable

__all__ = ["DataSet", "load_data", "evaluate_table", "overlay_report", "DEFAULT_SPEEDS", "format_report"]

DEFAULT_SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)


@dataclass
class DataSet:
    """Valid points of one recording: gap, rel_speed, ego_speed and the time stamp."""

    name: str
    t: np.ndarray
    gap: np.ndarray
    rel_speed: np.ndarray
    ego_speed: np.ndarray
    n_rows: int
    n_no_lead: int

    @classmethod
    def from_columns(cls, name: str, cols: dict[str, np.ndarray]) -> "DataSet":
        gap, rel, ego = (np.asarray(cols[c], float) for c in ("gap", "rel_speed", "ego_speed"))
        ok = np.asarray(cols["lead_valid"]).astype(bool) & np.isfinite(gap) & np.isfinite(rel) & np.isfinite(ego)
        if "ego_valid" in cols:
            ok &= np.asarray(cols["ego_valid"]).astype(bool)
        return cls(name, np.asarray(cols["t"], float)[ok], gap[ok], rel[ok], ego[ok], int(gap.size), int((~ok).sum()))


def load_data(paths: Sequence[str | Path], profile: str | None = None) -> list[DataSet]:
    """Decoded series (.csv/.npz), Parquet datasets of `fs-ecu decode --format parquet` (one DataSet per
    drive), drive CSVs, or raw CAN logs (decoded in memory with `profile`, detected from the log's IDs
    when None)."""
    from fs_ecu.logs.decode import decode_log, load_series
    from fs_ecu.logs.decode.dataset import read_dataset
    from fs_ecu.logs.decode.detect import detect_profile
    from fs_ecu.logs.formats import csv_kind

    out = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out += [DataSet.from_columns(drive, cols) for drive, (cols, _) in read_dataset(p).items()]
            continue
        if not p.is_file():
            raise FileNotFoundError(f"no such data file: {p}")
        suf = p.suffix.lower()
        if suf == ".npz" or (suf == ".csv" and csv_kind(p)[0] in ("drive", "series")):
            cols, _ = load_series(p)
        else:
            series = decode_log(p, profile=profile or detect_profile(p)).series
            assert series is not None, "a decode without an output file keeps its rows"
            cols = series
        out.append(DataSet.from_columns(p.name, cols))
    return out


def evaluate_table(table: SafetyTable, data: Sequence[DataSet], speeds: Sequence[float] = DEFAULT_SPEEDS,
                   band: float = 1.0, worst: int = 10) -> dict[str, Any]:
    """Counts and fractions of points inside V > 0 for one table (see the module doc)."""
    vs = [table.interpolate(d.gap, d.rel_speed, d.ego_speed) for d in data]
    v = np.concatenate(vs) if vs else np.zeros(0)
    ego = np.concatenate([d.ego_speed for d in data]) if data else np.zeros(0)

    def counts(mask: np.ndarray) -> dict[str, Any]:
        n = int(mask.sum())
        on = mask & np.isfinite(v)
        safe = int((on & (v > 0)).sum())
        n_on = int(on.sum())
        return {"n": n, "n_safe": safe, "n_unsafe": n_on - safe, "n_off_grid": n - n_on,
                "fraction_safe": safe / n if n else None,
                "fraction_safe_on_grid": safe / n_on if n_on else None}

    res: dict[str, Any] = {
        "table": table.source, "controller": table.meta.get("controller", {}).get("name"),
        "criterion": table.meta.get("criterion"), "table_id": table.table_id,
        **counts(np.ones(v.shape, bool)),
        "bands": [{"speed": float(s), "lo": float(s - band), "hi": float(s + band),
                   **counts(np.abs(ego - s) <= band)} for s in speeds],
    }
    rows = []
    for d, vv in zip(data, vs):
        for i in np.flatnonzero(np.isfinite(vv)):
            rows.append((float(vv[i]), d.name, i))
    rows.sort(key=lambda r: r[0])
    res["worst"] = []
    by_name = {d.name: d for d in data}
    for val, name, i in rows[:worst]:
        d = by_name[name]
        res["worst"].append({"source": name, "t": float(d.t[i]), "gap": float(d.gap[i]),
                             "rel_speed": float(d.rel_speed[i]), "ego_speed": float(d.ego_speed[i]), "V": val})
    return res


def overlay_report(tables: Sequence[SafetyTable], data: Sequence[DataSet], speeds: Sequence[float] = DEFAULT_SPEEDS,
                   band: float = 1.0, worst: int = 10) -> dict[str, Any]:
    return {
        "data": [{"name": d.name, "rows": d.n_rows, "points": int(d.gap.size), "no_lead_or_invalid": d.n_no_lead}
                 for d in data],
        "speeds": [float(s) for s in speeds], "band_m_s": float(band),
        "tables": [evaluate_table(t, data, speeds, band, worst) for t in tables],
    }


def _pct(x: float | None) -> str:
    return "   n/a" if x is None else f"{100 * x:6.2f}%"


def format_report(rep: dict[str, Any]) -> str:
    lines = []
    for d in rep["data"]:
        lines.append(f"data {d['name']}: {d['points']} points with a valid lead and ego speed "
                     f"({d['no_lead_or_invalid']} of {d['rows']} rows without)")
    for t in rep["tables"]:
        lines.append(f"table {t['table']} ({t['controller']}, id {t['table_id']:04x}): "
                     f"inside the safe set {_pct(t['fraction_safe'])} of {t['n']} points; "
                     f"{t['n_unsafe']} outside, {t['n_off_grid']} off the grid (not counted safe)")
        for b in t["bands"]:
            lines.append(f"    ego {b['lo']:5.1f}..{b['hi']:5.1f} m/s: {_pct(b['fraction_safe'])} of {b['n']:6d}"
                         f"  (outside {b['n_unsafe']}, off grid {b['n_off_grid']})")
        for w in t["worst"][:5]:
            lines.append(f"    worst V {w['V']:8.3f} m at {w['source']} t={w['t']:.3f} s: gap {w['gap']:.2f} m, "
                         f"rel {w['rel_speed']:+.2f} m/s, ego {w['ego_speed']:.2f} m/s")
    return "\n".join(lines)


def write_json(rep: dict[str, Any], path: str | Path) -> Path:
    """Write the report atomically (a reader never sees half of it)."""
    path = Path(path)
    with atomic_output(path, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(rep, indent=2) + "\n")
    return path
