"""Receive on our DBC: accepted EGO_SPEED / RADAR_LEAD values -> CarState.

The codec (:class:`fs_ecu.can.codec.FsCodec`) checks each frame (CRC, alive counter, DBC ranges)
and keeps one receive state per input; this keeps the latest accepted values and builds the
cycle's CarState from them. :meth:`FsCarState.feed` / :meth:`FsCarState.reject` are the same
entry without a frame (decoded signals), for the bus-less closed loops of the tests and benchmarks.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from fs_ecu.can.rx_state import MessageState
from fs_ecu.ecu.accel_estimate import SpeedSlope
from fs_ecu.ecu.interface import CarState
from fs_ecu.vehicles.fs_ecu.values import EGO, RADAR

__all__ = ["FsCarState"]

_EPS = 1e-9   # as MessageState.fresh: float slack on time comparisons


class FsCarState:
    """The latest accepted values and their receive states (``radar_state``, ``ego_state``)."""

    radar_state: MessageState
    ego_state: MessageState

    def __init__(self, rx_states: Any) -> None:
        states = {s.name: s for s in rx_states}
        self.radar_state, self.ego_state = states[RADAR], states[EGO]
        self.ego_speed = 0.0
        self.lead_valid = False
        self.lead_gap = math.inf
        self.lead_rel_speed = 0.0
        self.accel = SpeedSlope()     # the measured acceleration: EGO_SPEED's slope (0.01 m/s resolution)

    def apply_signals(self, name: str, signals: Mapping[str, float]) -> None:
        """The values of one accepted frame (decoded, range-checked) of input `name`."""
        if name == RADAR:
            valid = signals["LEAD_VALID"] >= 0.5
            self.lead_valid = valid
            if valid:
                self.lead_gap = float(signals["LEAD_GAP"])
                self.lead_rel_speed = float(signals["LEAD_REL_SPEED"])
            else:
                self.lead_gap = math.inf
                self.lead_rel_speed = 0.0
        elif name == EGO:
            self.ego_speed = float(signals["SPEED"])

    def car_state(self, now: float) -> CarState:
        r, e = self.radar_state, self.ego_state
        tr, te = r.last_valid_t, e.last_valid_t   # MessageState.fresh, inlined (once per command cycle)
        accel = self.accel.update(te, self.ego_speed) if te is not None else None
        return CarState(self.ego_speed, self.lead_valid, self.lead_gap, self.lead_rel_speed,
                        te is not None and now - te <= e.timeout_s + _EPS, not e.invalid,
                        tr is not None and now - tr <= r.timeout_s + _EPS, not r.invalid, r.rejected + e.rejected,
                        ego_accel=accel)

    # ------------------------------------------- decoded signals, no frame
    def _input(self, name: str) -> MessageState | None:
        return self.radar_state if name == RADAR else self.ego_state if name == EGO else None

    def feed(self, name: str, signals: Mapping[str, float], now: float) -> None:
        """A valid, decoded frame of input `name` received at `now` (as the codec accepting it)."""
        state = self._input(name)
        if state is not None:
            self.apply_signals(name, signals)
            state.accept(now)

    def reject(self, name: str) -> None:
        """A frame of input `name` was rejected (as the codec rejecting it)."""
        state = self._input(name)
        if state is not None:
            state.reject()

    def is_fresh(self, name: str, now: float) -> bool:
        state = self._input(name)
        return state is not None and state.fresh(now)
