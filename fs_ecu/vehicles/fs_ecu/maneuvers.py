"""How ``fs-ecu identify`` reads this vehicle's request and response from a log of our DBC's bus.

The request is the car's velocity law on what it hears: a = clip((SPEED_CMD - v)/tau, u_min, u_max)
(:func:`fs_ecu.model.vehicle.ego_accel`, the profile's tau) while CRUISE_CMD.ENGAGED, with SPEED_CMD
held between frames and v the measured EGO_SPEED; the response is EGO_SPEED.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fs_ecu.model.vehicle import VehicleParams, ego_accel

__all__ = ["MESSAGES", "database", "request_on_grid", "response"]

#: the messages identify decodes
MESSAGES = ("CRUISE_CMD", "EGO_SPEED")


def database() -> Any:
    from fs_ecu.can.dbc import load_dbc
    return load_dbc()


def response(msgs: Mapping[str, Mapping[str, np.ndarray]]) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, v in m/s) of the measured speed, or None if the log has none."""
    m = msgs.get("EGO_SPEED")
    return None if m is None or m["t"].size < 2 else (m["t"], m["SPEED"])


def request_on_grid(msgs: Mapping[str, Mapping[str, np.ndarray]], t: np.ndarray, v: np.ndarray,
                    vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray] | None:
    """(a_req, engaged) on the grid `t` (v: the measured speed there), or None without CRUISE_CMD."""
    m = msgs.get("CRUISE_CMD")
    if m is None or m["t"].size == 0:
        return None
    i = np.searchsorted(m["t"], t, side="right") - 1
    known = i >= 0
    i = np.maximum(i, 0)
    a = np.asarray(ego_accel(m["SPEED_CMD"][i], v, vehicle), float)
    return np.where(known, a, 0.0), known & (m["ENGAGED"][i] > 0.5)
