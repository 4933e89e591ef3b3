"""How ``fs-ecu identify`` reads this car's request and response from a log of its bus.

The request is ACC_CONTROL.ACCEL_CMD, held between frames (the car holds it), and 0 while the
PCM holds the car at standstill (CRUISE_STATE 7); it acts only while PCM_CRUISE.CRUISE_ACTIVE and
the gas is released. The response is SPEED.SPEED (km/h, 0.01 steps).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fs_ecu.vehicles.toyota_rav4_tss2.values import KPH, PT_DBC

__all__ = ["MESSAGES", "database", "request_on_grid", "response"]

MESSAGES = ("ACC_CONTROL", "SPEED", "PCM_CRUISE")
_STANDSTILL = 7


def database() -> Any:
    from fs_ecu.can.opendbc_dbc import merged_database
    return merged_database(PT_DBC)


def response(msgs: Mapping[str, Mapping[str, np.ndarray]]) -> tuple[np.ndarray, np.ndarray] | None:
    m = msgs.get("SPEED")
    return None if m is None or m["t"].size < 2 else (m["t"], m["SPEED"] * KPH)


def _held(m: Mapping[str, np.ndarray], t: np.ndarray, sig: str) -> tuple[np.ndarray, np.ndarray]:
    i = np.searchsorted(m["t"], t, side="right") - 1
    return m[sig][np.maximum(i, 0)], i >= 0


def request_on_grid(msgs: Mapping[str, Mapping[str, np.ndarray]], t: np.ndarray, v: np.ndarray,
                    vehicle: Any) -> tuple[np.ndarray, np.ndarray] | None:
    acc = msgs.get("ACC_CONTROL")
    if acc is None or acc["t"].size == 0:
        return None
    a, known = _held(acc, t, "ACCEL_CMD")
    engaged = known.copy()
    pcm = msgs.get("PCM_CRUISE")
    if pcm is not None and pcm["t"].size:
        active, k1 = _held(pcm, t, "CRUISE_ACTIVE")
        gas_released, _ = _held(pcm, t, "GAS_RELEASED")
        state, _ = _held(pcm, t, "CRUISE_STATE")
        engaged &= k1 & (active > 0.5) & (gas_released > 0.5)
        a = np.where(state == _STANDSTILL, 0.0, a)
    return np.where(known, a, 0.0), engaged
