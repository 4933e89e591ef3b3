"""Far-edge clamps: reading a table beyond its far gap and rel_speed edges.

The grid ends somewhere (160 m, +15 m/s for the shipped tables), and on a
real road leads go farther and pull away faster. Off the grid the guard
could only say UNVERIFIED and hand the car back, which in closed loop
happened four times on one real drive, every time with the lead pulling
away: the safest situation there is.

The clamp reads V(gap, rel, ego) for gap > gap_max at gap_max (and likewise
for rel_speed > rel_max). It is allowed for an axis only when

1. **monotone at the edge** (checked here, on the whole edge face): wherever
   the table claims safety at the edge (V_edge > 0), V does not decrease
   over the last cell towards the edge. A table whose V still falls towards
   its far edge somewhere is not clamped on that axis;
2. **tested beyond it**: ``fs-reach verify`` draws a share of its samples
   beyond the clamped edges (up to twice the gap range, 15 m/s beyond the
   rel_speed edge), simulates them under the whole adversary set and counts
   them in the excess and false-safe figures like every other sample.

This is evidence, not a proof: the closed loop is not a monotone system, so
V need not be monotone in gap or rel_speed in general. The record of both
checks is kept in ``meta['edges']``; the near edges (gap 0, the most negative
rel_speed, ego 0 and the top ego speed) are never clamped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fs_ecu.model.table import EDGE_AXES, SafetyTable

__all__ = ["edge_record", "with_edge_record", "BEYOND"]

#: how far beyond each clamped far edge `verify` samples: gap up to 2x its range, rel_speed +15 m/s
BEYOND = {"gap": lambda axis: float(axis[-1] - axis[0]), "rel_speed": lambda axis: 15.0}


def _face_check(value: np.ndarray, axis: int) -> dict[str, Any]:
    # the whole face: on a 4-D table every (other axes, ego_accel) node of it
    last = np.take(value, -1, axis=axis).astype(np.float64)
    prev = np.take(value, -2, axis=axis).astype(np.float64)
    safe = last > 0.0
    step = last - prev
    bad = safe & (step < 0.0)
    return {
        "face_nodes": int(last.size),
        "face_nodes_safe": int(safe.sum()),
        "monotone_violations": int(bad.sum()),
        "min_step_safe_m": float(step[safe].min()) if safe.any() else None,
        "clamp": bool(not bad.any()),
    }


def edge_record(table: SafetyTable) -> dict[str, Any]:
    """The monotonicity check of each far edge, as kept in meta['edges'] (before verification)."""
    record = {}
    for name in EDGE_AXES:
        ax = ("gap", "rel_speed", "ego_speed").index(name)
        axis = getattr(table, name)
        entry = _face_check(table.value, ax)
        entry["edge"] = float(axis[-1])
        entry["verified_beyond_to"] = float(axis[-1] + BEYOND[name](axis)) if entry["clamp"] else None
        record[name] = entry
    return record


def with_edge_record(table: SafetyTable) -> SafetyTable:
    """A copy of `table` whose meta carries the edge record (clamps where the check allows them)."""
    meta = dict(table.meta)
    meta["edges"] = edge_record(table)
    return SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=table.source,
                       ego_accel=table.ego_accel)
