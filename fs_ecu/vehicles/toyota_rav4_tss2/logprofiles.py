"""The log decoder's profiles of the RAV4's layouts: this car (TSS2) and the 2017 RAV4 (TSS-P).

Both read the same signals (SPEED, WHEEL_SPEEDS, PCM_CRUISE, ACC_CONTROL and the 16 radar tracks;
the TSS2 also PCM_CRUISE_2 and BRAKE_MODULE) and check the Toyota checksum on every message that
has a CHECKSUM signal (no counter). opendbc's [min|max] are display hints, not limits (a
no-target track's 327 m exceeds its 300), so no range check: the checksum is the frames'
integrity check, as on the car. The 2017 TSS-P (the shipped candump sample's car) is decode only:
no interface drives it.
"""

from __future__ import annotations

from typing import Any

from fs_ecu.vehicles import LogProfile
from fs_ecu.vehicles.toyota_rav4_tss2.values import KPH, N_TRACKS, PT_DBC, RADAR_DBC

__all__ = ["LOG_PROFILES", "checksum_vectorized"]


def checksum_vectorized(frame_id: int, data: Any, length: int) -> Any:
    """(id & 0xFF) + (id >> 8) + length + sum(data[:-1]), mod 256, of every row (shared/data/README.md)."""
    import numpy as np   # on use: listing the profiles (`fs-ecu decode --help`) imports nothing heavy
    s = data[:, : length - 1].astype(np.int64).sum(axis=1)
    return ((s + (frame_id & 0xFF) + (frame_id >> 8) + length) & 0xFF).astype(np.uint8)


_TRACKS = tuple(f"TRACK_A_{i}" for i in range(N_TRACKS))
#: SPEED ~41 Hz, tracks 20 Hz (the DBC's GenMsgCycleTime)
_PERIODS = (0.024, 0.05)

LOG_PROFILES = (
    # first: on a detection tie (a log with only the powertrain IDs both share, libpanda's
    # SPEED-only sample) the study's TSS2 wins
    LogProfile("toyota_rav4_tss2", (PT_DBC, RADAR_DBC),
               ("SPEED", "WHEEL_SPEEDS", "PCM_CRUISE", "PCM_CRUISE_2", "BRAKE_MODULE", "ACC_CONTROL") + _TRACKS,
               _TRACKS, ("SPEED", "SPEED", KPH), "WHEEL_SPEEDS", _PERIODS, checksum_vectorized),
    LogProfile("toyota_rav4_tssp", ("toyota_new_mc_pt_generated", "toyota_adas"),
               ("SPEED", "WHEEL_SPEEDS", "PCM_CRUISE", "ACC_CONTROL") + _TRACKS,
               _TRACKS, ("SPEED", "SPEED", KPH), "WHEEL_SPEEDS", _PERIODS, checksum_vectorized, default=True),
)
