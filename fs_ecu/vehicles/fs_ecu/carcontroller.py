"""Transmit on our DBC: CarControl -> CRUISE_CMD (each command cycle) and ECU_STATUS (status rate)."""

from __future__ import annotations

from typing import Any

from fs_ecu.ecu.interface import CarControl

__all__ = ["FsCarController"]


class FsCarController:
    """The signals of our two outputs; GUARD_VALUE saturated to its DBC range (``guard_value_range``)."""

    guard_value_range: tuple[float, float]

    def command_signals(self, cc: CarControl) -> dict[str, Any]:
        """CRUISE_CMD: the speed command (this DBC has no acceleration signal)."""
        return {"SPEED_CMD": cc.speed_cmd, "ENGAGED": 1 if cc.engaged else 0, "REGION": cc.region,
                "GUARD_STATE": cc.guard_state}

    def status_signals(self, cc: CarControl) -> dict[str, Any]:
        """ECU_STATUS; GUARD_VALUE saturated to its DBC range (max with no lead, min when unknown)."""
        v = cc.guard_value
        lo, hi = self.guard_value_range
        v = lo if v != v else (hi if v >= hi else (lo if v <= lo else v))   # saturate_guard_value, inlined
        return {"STATE": cc.state, "FAULT": cc.faults, "GUARD_VALUE": v, "TABLE_ID": cc.table_id,
                "INHIBIT": cc.inhibit}

    def saturate_guard_value(self, v: float) -> float:
        lo, hi = self.guard_value_range
        if v != v:
            return lo
        return hi if v >= hi else (lo if v <= lo else v)
