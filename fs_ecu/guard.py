"""Runtime safety guard: the HJ value table consulted every command cycle.

States (published as CRUISE_CMD.GUARD_STATE):

* NOMINAL    V(gap, rel, ego) > margin: the FollowerStopper's command goes out.
* OVERRIDE   V <= margin: the fallback braking command goes out until
             V > margin + hysteresis (the hysteresis stops chattering at the
             boundary).
* UNVERIFIED the state is off the table grid, the inputs are not usable, or
             there is no table and engagement without one was not allowed:
             the ECU does not actuate.
* NO_LEAD    no radar target (LEAD_VALID = 0): nothing to guard.
* DISABLED   no table, run with --allow-unverified: the command is unchecked.

A table is accepted only if its params_sha256 matches the running closed loop
(controller, vehicle, disturbance, criterion): a table certifies one loop.
"""

from __future__ import annotations

import math
from enum import IntEnum
from pathlib import Path
from typing import Callable

import numpy as np

from .config import EcuConfig
from .table import SafetyTable, TableError, blend_corners, default_table_path

__all__ = ["GuardState", "Guard", "load_guard_table", "fast_lookup", "TableError", "GUARD_VALUE_MIN", "GUARD_VALUE_MAX"]

# ECU_STATUS.GUARD_VALUE signal range (DBC: 16 bit signed, 0.01 m).
GUARD_VALUE_MIN = -327.68
GUARD_VALUE_MAX = 327.67


class GuardState(IntEnum):
    NOMINAL = 0
    OVERRIDE = 1
    UNVERIFIED = 2
    NO_LEAD = 3
    DISABLED = 4


_NOMINAL, _OVERRIDE, _UNVERIFIED, _NO_LEAD, _DISABLED = 0, 1, 2, 3, 4


def load_guard_table(config: EcuConfig, spec: str | Path | None, *,
                     relative_to: str | Path | None = None) -> SafetyTable | None:
    """Resolve a table spec: 'default' | a path | None/'none'.

    'default' -> ``fs_ecu/tables/<config.name>.npz`` when shipped, else no
    table. A path -> load it (TableError if missing or corrupt). Either way a
    loaded table must match `config` (TableError naming the differing blocks).
    A relative path is tried against `relative_to` (the config file's folder)
    first, then the working directory.
    """
    if spec is None:
        return None
    text = str(spec)
    if text.lower() in ("none", "null", ""):
        return None
    if text == "default":
        path = default_table_path(config.name)
        if not path.is_file():
            return None
    else:
        path = Path(text).expanduser()
        if not path.is_absolute() and relative_to is not None:
            candidate = Path(relative_to) / path
            if candidate.is_file():
                path = candidate
    table = SafetyTable.load(path)
    table.check_matches(config)
    return table


def fast_lookup(table: SafetyTable) -> Callable[[float, float, float], float]:
    """A scalar V(gap, rel, ego) equal to ``table.value_at``, faster on uniform axes.

    Solver grids are uniform, so the cell index is one multiplication instead
    of a bisection per axis; a one-step correction makes the index (and so the
    result) identical to the bisection's. Non-uniform tables use value_at.
    """
    axes = (table.gap, table.rel_speed, table.ego_speed)
    for a in axes:
        d = np.diff(a)
        if not np.allclose(d, d.mean(), rtol=1e-9, atol=0.0):
            return table.value_at
    (g0, g1, gi, gp), (r0, r1, ri, rp), (e0, e1, ei, ep) = (
        (float(a[0]), float(a[-1]), (a.size - 1) / float(a[-1] - a[0]), tuple(float(x) for x in a)) for a in axes)
    gn, rn, en = len(gp) - 2, len(rp) - 2, len(ep) - 2
    flat = table.value.astype(np.float64).ravel().tolist()
    s1 = len(ep)
    s0 = len(rp) * s1
    nan = math.nan

    def lookup(gap: float, rel: float, ego: float) -> float:
        if not (g0 <= gap <= g1 and r0 <= rel <= r1 and e0 <= ego <= e1):  # also NaN
            return nan
        i = int((gap - g0) * gi)
        i = gn if i > gn else i
        if gap < gp[i]:
            i -= 1
        elif i < gn and gap >= gp[i + 1]:
            i += 1
        j = int((rel - r0) * ri)
        j = rn if j > rn else j
        if rel < rp[j]:
            j -= 1
        elif j < rn and rel >= rp[j + 1]:
            j += 1
        k = int((ego - e0) * ei)
        k = en if k > en else k
        if ego < ep[k]:
            k -= 1
        elif k < en and ego >= ep[k + 1]:
            k += 1
        return blend_corners(flat, i * s0 + j * s1 + k, s0, s1,
                             (gap - gp[i]) / (gp[i + 1] - gp[i]),
                             (rel - rp[j]) / (rp[j + 1] - rp[j]),
                             (ego - ep[k]) / (ep[k + 1] - ep[k]))

    return lookup


class Guard:
    """Per-cycle guard decision; plain floats on the hot path."""

    __slots__ = ("table", "allow_unverified", "margin", "release", "state", "value", "_latched", "_lookup",
                 "table_id", "has_table")

    def __init__(self, config: EcuConfig, table: SafetyTable | None, allow_unverified: bool = False) -> None:
        if table is not None:
            table.check_matches(config)
        self.table = table
        self.allow_unverified = bool(allow_unverified)
        self.margin = float(config.guard.margin)
        self.release = float(config.guard.margin + config.guard.hysteresis)
        self.state = _UNVERIFIED if table is not None or not allow_unverified else _DISABLED
        self.value = math.nan
        # OVERRIDE (and UNVERIFIED, where V was unknown) leave only above margin + hysteresis.
        self._latched = False
        self._lookup = fast_lookup(table) if table is not None else None
        self.has_table = table is not None
        self.table_id = table.table_id if table is not None else 0

    def evaluate(self, gap: float, rel_speed: float, ego_speed: float, lead_valid: bool) -> int:
        """Guard state for one valid input state; also sets ``self.value`` (NaN if unknown)."""
        if not lead_valid:
            self.value = math.inf
            self._latched = False
            self.state = _NO_LEAD
            return _NO_LEAD
        lookup = self._lookup
        if lookup is None:
            self.value = math.nan
            self.state = _DISABLED if self.allow_unverified else _UNVERIFIED
            return self.state
        v = lookup(gap, rel_speed, ego_speed)
        self.value = v
        if v != v:  # off the grid
            self._latched = True
            self.state = _UNVERIFIED
            return _UNVERIFIED
        if v > (self.release if self._latched else self.margin):
            self._latched = False
            self.state = _NOMINAL
            return _NOMINAL
        self._latched = True
        self.state = _OVERRIDE
        return _OVERRIDE

    def unusable(self) -> int:
        """Inputs stale or invalid: nothing can be verified."""
        self.value = math.nan
        if self._lookup is None and self.allow_unverified:
            self.state = _DISABLED
        else:
            self._latched = self._lookup is not None or self._latched
            self.state = _UNVERIFIED
        return self.state

    def published_value(self) -> float:
        """GUARD_VALUE for ECU_STATUS: saturated; +max with no lead, -max when unknown."""
        v = self.value
        if v != v:
            return GUARD_VALUE_MIN
        if v >= GUARD_VALUE_MAX:
            return GUARD_VALUE_MAX
        if v <= GUARD_VALUE_MIN:
            return GUARD_VALUE_MIN
        return v
