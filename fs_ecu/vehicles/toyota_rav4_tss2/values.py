"""The RAV4 TSS2's layouts, messages, rates and limits (opendbc 0.3.1's layouts, panda's rates).

Bit positions are opendbc's (:mod:`fs_ecu.can.opendbc_dbc`); this module only names what the
interface reads and sends, and how often.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PT_DBC", "RADAR_DBC", "KPH", "N_TRACKS", "RX_PERIODS", "WHEEL_TOL_KPH", "WHEEL_TOL_REL",
           "MIN_TRACK_DIST_M", "MAX_TRACK_REL_MPS", "ACC", "LKA", "HUD", "CMD_PERIOD_S", "LKA_PERIOD_S",
           "HUD_PERIOD_S", "HUD_SIGNALS", "LKA_SIGNALS", "DEFAULT_PROFILE", "OPENDBC_PLATFORM", "BUSES"]

#: opendbc's powertrain (generated) and radar DBCs of this car
PT_DBC, RADAR_DBC = "toyota_nodsu_pt_generated", "toyota_tss2_adas"
#: the profile this vehicle runs without --config (its closed loop, its table)
DEFAULT_PROFILE = "toyota_rav4_tss2"
#: opendbc's name of this car (its panda safety mode and param come from opendbc's CarInterface)
OPENDBC_PLATFORM = "TOYOTA_RAV4_TSS2"
#: the car's buses as panda numbers them: the powertrain (where the ECU sends) and the radar's own
#: (the tracks, 0x180-0x19F: on bus 0 TRACK_B_1 would be 0x191, STEERING_LTA, a relay-checked address)
BUSES = MappingProxyType({"powertrain": 0, "radar": 1})

# ------------------------------------------------------------------ receive
KPH = 1.0 / 3.6
N_TRACKS = 16
#: nominal periods (s) of the car's frames on a TSS2 RAV4: panda's rx-check rates
#: (opendbc safety/modes/toyota.h: 0xAA 83 Hz, 0x1D2 33 Hz, 0x226 40 Hz, 0x260 50 Hz); SPEED and the tracks
#: take the profile's ecu.ego_period_s / ecu.radar_period_s
RX_PERIODS = {"WHEEL_SPEEDS": 1 / 83.0, "PCM_CRUISE": 1 / 33.0, "PCM_CRUISE_2": 1 / 33.0, "BRAKE_MODULE": 1 / 40.0,
              "STEER_TORQUE_SENSOR": 1 / 50.0}
#: WHEEL_SPEEDS' mean must agree with SPEED within this (km/h + share of SPEED)
WHEEL_TOL_KPH, WHEEL_TOL_REL = 2.0, 0.05
#: a VALID track must be a possible object: ahead of the bumper, closing or opening slower than this
MIN_TRACK_DIST_M, MAX_TRACK_REL_MPS = 0.5, 50.0

# ----------------------------------------------------------------- transmit
ACC, LKA, HUD = "ACC_CONTROL", "STEERING_LKA", "LKAS_HUD"
#: ACC_CONTROL every command cycle: 30 ms (33.3 Hz, as openpilot); the profile's ecu.cmd_rate_hz must match
CMD_PERIOD_S = 0.03
LKA_PERIOD_S, HUD_PERIOD_S = 0.01, 1.0
#: LKAS_HUD as a camera with nothing to show sends it (the static values openpilot's
#: create_ui_command sends with no lines, no alert)
#: read-only (MappingProxyType): ToyotaTxChannel packs a constant frame once per counter value
HUD_SIGNALS = MappingProxyType({"LKAS_STATUS": 1, "LEFT_LINE": 2, "RIGHT_LINE": 2, "BARRIERS": 0, "SET_ME_X01": 1,
                                "SET_ME_X02": 2, "LANE_SWAY_FLD": 7, "LANE_SWAY_SENSITIVITY": 2, "LANE_SWAY_TOGGLE": 1,
                                "LDA_SA_TOGGLE": 1, "LDA_SENSITIVITY": 2, "LDW_EXIST": 1})
LKA_SIGNALS = MappingProxyType({"SET_ME_1": 1, "STEER_REQUEST": 0, "STEER_TORQUE_CMD": 0, "LKA_STATE": 0})
