"""Shared set-up: the ECU configuration and the guard table the cases run with."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.ecu.guard import Guard, load_guard_table
from fs_ecu.model.table import SafetyTable

__all__ = ["stand_in_table", "ecu_setup", "CaseResult", "certificate_status"]

ROOT = Path(__file__).resolve().parents[2]


def hours_text(hours: float) -> str:
    """A duration for titles: '5 min' for 5/60 h, '1 h', '1.5 h' (never '0.0833333 h')."""
    if hours < 1.0:
        minutes = hours * 60.0
        return f"{minutes:.0f} min" if abs(minutes - round(minutes)) < 1e-6 else f"{minutes:.1f} min"
    return f"{hours:.4g} h"


def certificate_status(guard: Guard) -> tuple[str, str]:
    """('used' | 'set aside' | 'none', a note for the report): whether the ECU's guard uses the table's
    certificate; when set aside, each assumption the loop does not meet with both values (a case at
    another command rate than the certificate's T must say it ran uncertified, not look certified)."""
    use = guard.certificate_use
    if use == "set aside":
        return use, ("certificate set aside, HJ rule only, OUTSIDE_CERTIFIED on every status: "
                     + "; ".join(str(m) for m in guard.certificate_mismatches))
    return use, "certificate used" if use == "used" else "no certificate"


def stand_in_table(config: EcuConfig) -> SafetyTable:
    """A small table for `config` when no solver table is shipped: V = gap - h*ego - 1 m.

    It has the real format and hash, and a bounded grid (gap 0..150 m, rel
    -30..30 m/s, ego 0..40 m/s), so states off the grid exist and must make the
    ECU refuse to engage (UNVERIFIED). Its values only shape when the guard
    overrides; the invariants do not depend on them.
    """
    gap = np.linspace(0.0, 150.0, 31)
    rel = np.linspace(-30.0, 30.0, 7)
    ego = np.linspace(0.0, 40.0, 9)
    h = config.criterion.h
    value = gap[:, None, None] - h * ego[None, None, :] - 1.0 + 0.0 * rel[None, :, None]
    return SafetyTable.from_config(config, gap, rel, ego, value.astype(np.float32), horizon_s=0.0,
                                   scheme="stand-in (reliability benchmark)", solver_version="none",
                                   created="2026-01-01T00:00:00Z")


def ecu_setup(profile: str = "paper") -> tuple[EcuConfig, SafetyTable, str]:
    """The profile with its shipped table if there is one, else :func:`stand_in_table`."""
    config = load_config(profile)
    table = load_guard_table(config, "default")
    if table is not None:
        return config, table, f"shipped table {_shown(table.source)}"
    return config, stand_in_table(config), "stand-in table (no shipped table for the profile)"


def _shown(path: str) -> str:
    """A path relative to the project (fs_ecu/tables/paper.npz), never this machine's absolute path."""
    p = Path(path)
    try:
        return p.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return p.name


@dataclass
class CaseResult:
    """One row of the report."""

    case: str
    inputs: int                       # inputs tried (frames, files, configs, ...)
    violations: int
    reaction_median_s: float | None = None
    reaction_max_s: float | None = None
    lost: int | None = 0
    note: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    examples: list[str] = field(default_factory=list)   # first violations, for the report
