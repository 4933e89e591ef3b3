"""Fractions of real driving-data states inside a table's safe set (the paper's test).

The drives (`../shared/data/rav4_drive_*_1hz.csv`, not shipped) have columns
t_s, ego_speed_mps, lead_gap_m, rel_speed_mps, ego_accel_mps2 and are read by
the shared reader :func:`fs_ecu.logs.drive.read_drive_csv`; rows with an empty
gap have no lead and are excluded. Each remaining state (gap,
rel_speed, ego_speed) is looked up in the table and counted as

* inside: V > 0 (the safe set);
* outside: V <= 0;
* off-grid: outside the table's axes (never counted as safe).

Alongside, the share of states that already violate the target (l <= 0, e.g.
a time headway below h) is given: such a state can be in no safe set.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from fs_ecu.logs.drive import DriveError, read_drive_csv
from fs_ecu.model.table import SafetyTable

from offline_reach.sim.simulate import ClosedLoop
from fs_ecu.model.errors import FsEcuError

__all__ = ["Drive", "DataError", "load_drive", "load_dataset", "Fractions", "fractions", "fractions_table"]


class DataError(FsEcuError, ValueError):
    """A driving-data file that cannot be used; names the file and the reason."""


@dataclass
class Drive:
    """The states with a lead of one drive (what the safe sets are tested on)."""

    name: str
    gap: np.ndarray
    rel_speed: np.ndarray
    ego_speed: np.ndarray
    rows_total: int
    ego_accel: np.ndarray | None = None     # the recorded acceleration (m/s^2), when the file has it

    @property
    def n(self) -> int:
        return int(self.gap.size)


def load_drive(path: str | Path) -> Drive:
    """Read one drive CSV with the shared reader (:mod:`fs_ecu.logs.drive`); keep the rows with a lead."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such driving-data file")
    try:
        drive = read_drive_csv(path)
    except DriveError as exc:
        raise DataError(str(exc)) from None
    lead = drive.has_lead
    accel = drive.ego_accel[lead] if drive.ego_accel is not None else None
    return Drive(path.name, drive.gap[lead], drive.rel_speed[lead], drive.ego_speed[lead], int(drive.t.size), accel)


def load_dataset(folder: str | Path) -> list[Drive]:
    """Every drive of a Parquet dataset of `fs-ecu decode --format parquet`: its rows with a valid lead and
    ego speed (the overlay's selection, :meth:`fs_ecu.logs.overlay.DataSet.from_columns`)."""
    from fs_ecu.logs.decode.dataset import read_dataset
    from fs_ecu.logs.overlay import DataSet

    try:
        found = read_dataset(folder)
    except (OSError, ValueError) as exc:
        raise DataError(str(exc)) from None
    sets = [DataSet.from_columns(name, cols) for name, (cols, _) in found.items()]
    return [Drive(d.name, d.gap, d.rel_speed, d.ego_speed, d.n_rows) for d in sets]


@dataclass
class Fractions:
    table: str
    controller: str
    criterion: str
    drives: list[str]
    n_states: int
    inside: float
    outside: float
    off_grid: float
    n_inside: int
    n_outside: int
    n_off_grid: int
    target_violated: float     # share with l(z) <= 0 already
    on_grid_inside: float      # inside / (inside + outside)
    min_value: float           # smallest V among on-grid states

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def pooled_states(drives: Sequence[Drive]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(gap, rel_speed, ego_speed, ego_accel) of every drive's states with a lead, one array each
    (ego_accel NaN where a drive has none recorded)."""
    g, r, e = (np.concatenate([getattr(d, k) for d in drives]) for k in ("gap", "rel_speed", "ego_speed"))
    a = np.concatenate([d.ego_accel if d.ego_accel is not None else np.full(d.gap.size, np.nan) for d in drives])
    return g, r, e, a


def fractions(table: SafetyTable, drives: Sequence[Drive]) -> Fractions:
    g, r, e, _ = pooled_states(drives)
    v = table.interpolate(g, r, e)
    off = np.isnan(v)
    inside = ~off & (v > 0)
    outside = ~off & (v <= 0)
    loop = ClosedLoop.from_meta(table.meta)
    n = max(g.size, 1)
    crit = table.meta["criterion"]
    on = int((~off).sum())
    return Fractions(
        table=table.source, controller=str(table.meta["controller"].get("name", "?")),
        criterion=f"{crit.get('kind')}" + (f" h={crit.get('h')}" if crit.get("kind") == "headway" else ""),
        drives=[d.name for d in drives], n_states=int(g.size),
        inside=float(inside.sum() / n), outside=float(outside.sum() / n), off_grid=float(off.sum() / n),
        n_inside=int(inside.sum()), n_outside=int(outside.sum()), n_off_grid=int(off.sum()),
        target_violated=float((loop.target(g, e) <= 0).sum() / n),
        on_grid_inside=float(inside.sum() / on) if on else float("nan"),
        min_value=float(np.nanmin(v)) if on else float("nan"),
    )


def fractions_table(results: Iterable[Fractions]) -> str:
    """A markdown table of the results."""
    lines = ["| table | controller | criterion | states | inside (V>0) | outside (V<=0) | off-grid | "
             "inside, of on-grid | l<=0 already |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for f in results:
        lines.append(f"| {Path(f.table).name} | {f.controller} | {f.criterion} | {f.n_states} | "
                     f"{f.inside * 100:.2f}% ({f.n_inside}) | {f.outside * 100:.2f}% ({f.n_outside}) | "
                     f"{f.off_grid * 100:.2f}% ({f.n_off_grid}) | {f.on_grid_inside * 100:.2f}% | "
                     f"{f.target_violated * 100:.2f}% |")
    return "\n".join(lines)
