"""The fs_ecu DBC's messages and the ranges the interface reads from it.

IDs, layouts and signal ranges are the DBC's (``dbc/fs_ecu.dbc``, read through cantools); the
rates are the profile's (``ecu.ego_period_s``, ``ecu.radar_period_s``, ``ecu.cmd_rate_hz``,
``ecu.status_rate_hz``): this bus is ours, so the profile says how fast it runs.
"""

from __future__ import annotations

from fs_ecu.can.codec import FsCodec

__all__ = ["RADAR", "EGO", "CMD", "STATUS", "RX", "TX", "DEFAULT_PROFILE", "signal_range"]

RADAR, EGO = "RADAR_LEAD", "EGO_SPEED"
CMD, STATUS = "CRUISE_CMD", "ECU_STATUS"
RX, TX = (EGO, RADAR), (CMD, STATUS)
#: the profile this vehicle runs without --config
DEFAULT_PROFILE = "paper"


def signal_range(codec: FsCodec, message: str, signal: str) -> tuple[float, float]:
    """The DBC's [min|max] of one signal."""
    sig = codec.db.get_message_by_name(message).get_signal_by_name(signal)
    if sig.minimum is None or sig.maximum is None:   # our DBC gives every signal its range
        raise ValueError(f"{message}.{signal} has no [min|max] in the DBC")
    return float(sig.minimum), float(sig.maximum)
