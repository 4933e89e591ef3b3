"""The fs_ecu DBC's vehicle interface: EGO_SPEED + RADAR_LEAD in, CRUISE_CMD + ECU_STATUS out.

Everything bus-specific about our own DBC lives here and nowhere in the core: message and
signal names, IDs, the GUARD_VALUE saturation range and the SPEED_CMD range that the
controller's cruise speed must fit (all read from ``dbc/fs_ecu.dbc`` through cantools), and
the freshness timeouts (``ecu.stale_periods`` nominal periods of each input) and counter rule
(``ecu.max_delta_counter``) of the receive states. The frames are byte-identical to the
codec's (the golden-frame and packer tests pin them).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.tx_channel import TxChannel
from fs_ecu.ecu.interface import CarControl, CarState, CodecInterface, Output
from fs_ecu.model.config import ConfigError, EcuConfig

__all__ = ["FsEcuInterface", "RADAR", "EGO", "CMD", "STATUS"]

RADAR, EGO = "RADAR_LEAD", "EGO_SPEED"
CMD, STATUS = "CRUISE_CMD", "ECU_STATUS"
_EPS = 1e-9   # as MessageState.fresh: float slack on time comparisons


def _signal_range(codec: FsCodec, message: str, signal: str) -> tuple[float, float]:
    sig = codec.db.get_message_by_name(message).get_signal_by_name(signal)
    return float(sig.minimum), float(sig.maximum)


class FsEcuInterface(CodecInterface):
    """Our DBC's frames <-> CarState / CarControl, with one receive state per input."""

    name = "fs_ecu"

    def __init__(self, config: EcuConfig, codec: FsCodec | None = None) -> None:
        ecu = config.ecu
        self.codec = codec or FsCodec(
            rx=(EGO, RADAR), tx=(CMD, STATUS), max_delta_counter=ecu.max_delta_counter,
            timeouts={RADAR: ecu.stale_periods * ecu.radar_period_s, EGO: ecu.stale_periods * ecu.ego_period_s})
        states = {s.name: s for s in self.codec.rx_states.values()}
        self.radar_state, self.ego_state = states[RADAR], states[EGO]
        self.guard_value_range = _signal_range(self.codec, STATUS, "GUARD_VALUE")
        speed_max = _signal_range(self.codec, CMD, "SPEED_CMD")[1]
        r = float(getattr(config.controller, "r", config.fallback().r))
        if r > speed_max:
            raise ConfigError(config.source, "controller.r",
                              f"controller.r = {r} m/s exceeds the {CMD}.SPEED_CMD range (<= {speed_max:g})")
        db = self.codec.db
        self.outputs = (
            Output(TxChannel(db.get_message_by_name(CMD)), self.command_signals, "command"),
            Output(TxChannel(db.get_message_by_name(STATUS)), self.status_signals, "status"),
        )
        # latest accepted values (plain floats)
        self.ego_speed = 0.0
        self.lead_valid = False
        self.lead_gap = math.inf
        self.lead_rel_speed = 0.0

    # ------------------------------------------------------------- receive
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
        return CarState(self.ego_speed, self.lead_valid, self.lead_gap, self.lead_rel_speed,
                        te is not None and now - te <= e.timeout_s + _EPS, not e.invalid,
                        tr is not None and now - tr <= r.timeout_s + _EPS, not r.invalid, r.rejected + e.rejected)

    # ------------------------------------------------------------ transmit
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
