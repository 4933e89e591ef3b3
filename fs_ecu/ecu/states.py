"""The ECU's vocabulary: its state, its fault bits and why it is not engaged.

These enums are the one definition of the numbers on the bus (ECU_STATUS.STATE, .FAULT,
.INHIBIT; the DBC's VAL_ tables and comments spell the same values). They live apart from the
core so that the typed boundary (:mod:`fs_ecu.ecu.interface`) and every vehicle interface can
name them without importing the core.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag

__all__ = ["EcuState", "Fault", "Inhibit", "INPUT_FAULTS"]


class EcuState(IntEnum):
    INIT = 0
    ACTIVE = 1
    FAIL_SAFE = 2
    SHUTDOWN = 3


class Fault(IntFlag):
    """ECU_STATUS.FAULT bits (see the DBC comment of the signal)."""

    RADAR_STALE = 0x1
    EGO_STALE = 0x2
    RADAR_INVALID = 0x4
    EGO_INVALID = 0x8
    FRAME_REJECTED = 0x10    # latched until the next ECU_STATUS went out
    GUARD_OVERRIDE = 0x20
    GUARD_UNVERIFIED = 0x40
    NO_TABLE = 0x80
    TX_ERROR = 0x100         # latched until the next ECU_STATUS went out
    LATE_CYCLE = 0x200       # latched until the next ECU_STATUS went out
    OUTSIDE_CERTIFIED = 0x400  # the table carries a certificate and the state is not known to be in W (every cycle while set aside)
    LOG_ERROR = 0x800        # a frame could not be written to --log (set by the node, latched)


#: The input faults: any of them and nothing can be verified, so the ECU does not actuate.
INPUT_FAULTS = Fault.RADAR_STALE | Fault.EGO_STALE | Fault.RADAR_INVALID | Fault.EGO_INVALID


class Inhibit(IntEnum):
    """ECU_STATUS.INHIBIT: why the ECU is not engaged (see the DBC comment)."""

    NONE = 0              # engaged
    SETTLING = 1          # every condition holds; counting the re-engage cycles
    INPUTS = 2            # an input is stale or invalid
    OUTSIDE_SAFE_SET = 3  # V <= margin + hysteresis: engaging only inside the safe set
    UNVERIFIED = 4        # the state is off the table's grid
    NO_TABLE = 5          # no table, and unverified engagement was not allowed
    SHUTDOWN = 6
