"""The RAV4's driver during the maneuvers: engages cruise at 2 s with the maneuvers' set speed."""

from __future__ import annotations

from typing import Any

__all__ = ["maneuver_options"]


def maneuver_options(set_speed_kph: float) -> dict[str, Any]:
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript
    return {"driver": DriverScript(engage_at=2.0, set_speed_kph=set_speed_kph)}
