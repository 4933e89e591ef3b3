"""The fs_ecu DBC's vehicle interface: EGO_SPEED + RADAR_LEAD in, CRUISE_CMD + ECU_STATUS out.

Everything bus-specific about our own DBC lives in this folder and nowhere in the core: message and
signal names, IDs, the GUARD_VALUE saturation range and the SPEED_CMD range that the
controller's cruise speed must fit (all read from ``dbc/fs_ecu.dbc`` through cantools), and
the freshness timeouts (``ecu.stale_periods`` nominal periods of each input) and counter rule
(``ecu.max_delta_counter``) of the receive states. The frames are byte-identical to the
codec's (the golden-frame and packer tests pin them).
"""

from __future__ import annotations

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.tx_channel import TxChannel
from fs_ecu.ecu.interface import CodecInterface, Output
from fs_ecu.model.config import ConfigError, EcuConfig
from fs_ecu.vehicles import Vehicle
from fs_ecu.vehicles.fs_ecu.carcontroller import FsCarController
from fs_ecu.vehicles.fs_ecu.carstate import FsCarState
from fs_ecu.vehicles.fs_ecu.values import CMD, DEFAULT_PROFILE, EGO, RADAR, RX, STATUS, TX, signal_range

__all__ = ["FsEcuInterface", "VEHICLE", "RADAR", "EGO", "CMD", "STATUS"]


class FsEcuInterface(FsCarState, FsCarController, CodecInterface):
    """Our DBC's frames <-> CarState / CarControl, with one receive state per input."""

    name = "fs_ecu"

    def __init__(self, config: EcuConfig, codec: FsCodec | None = None) -> None:
        ecu = config.ecu
        self.codec = codec or FsCodec(
            rx=RX, tx=TX, max_delta_counter=ecu.max_delta_counter,
            timeouts={RADAR: ecu.stale_periods * ecu.radar_period_s, EGO: ecu.stale_periods * ecu.ego_period_s})
        FsCarState.__init__(self, self.codec.rx_states.values())
        self.guard_value_range = signal_range(self.codec, STATUS, "GUARD_VALUE")
        speed_max = signal_range(self.codec, CMD, "SPEED_CMD")[1]
        r = float(getattr(config.controller, "r", config.fallback().r))
        if r > speed_max:
            raise ConfigError(config.source, "controller.r",
                              f"controller.r = {r} m/s exceeds the {CMD}.SPEED_CMD range (<= {speed_max:g})")
        db = self.codec.db
        self.outputs = (
            Output(TxChannel(db.get_message_by_name(CMD)), self.command_signals, "command"),
            Output(TxChannel(db.get_message_by_name(STATUS)), self.status_signals, "status"),
        )


VEHICLE = Vehicle(FsEcuInterface.name, FsEcuInterface, DEFAULT_PROFILE,
                  summary="our DBC (dbc/fs_ecu.dbc), the default")
