"""The RAV4 TSS2's layouts, messages, rates and limits (opendbc 0.3.1's layouts, panda's rates).

Bit positions are opendbc's (:mod:`fs_ecu.can.opendbc_dbc`); this module only names what the
interface reads and sends, and how often.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PT_DBC", "RADAR_DBC", "KPH", "N_TRACKS", "RX_PERIODS", "WHEEL_TOL_KPH", "WHEEL_TOL_REL",
           "MIN_TRACK_DIST_M", "MAX_TRACK_REL_MPS", "ACC", "LKA", "LTA", "HUD", "CMD_PERIOD_S", "LKA_PERIOD_S",
           "LTA_PERIOD_S", "HUD_PERIOD_S", "HUD_SIGNALS", "LKA_SIGNALS", "LTA_SIGNALS", "LOW_SPEED_LEAD_MPS",
           "DEFAULT_PROFILE", "OPENDBC_PLATFORM", "BUSES"]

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
ACC, LKA, LTA, HUD = "ACC_CONTROL", "STEERING_LKA", "STEERING_LTA", "LKAS_HUD"
#: ACC_CONTROL every command cycle: 30 ms (33.3 Hz, as openpilot); the profile's ecu.cmd_rate_hz must match
CMD_PERIOD_S = 0.03
#: STEERING_LKA 100 Hz, STEERING_LTA 50 Hz (every TSS2 car, torque-steered ones included: the
#: camera's own is cut off by the harness), LKAS_HUD 5 Hz: openpilot's rates (its carcontroller)
LKA_PERIOD_S, LTA_PERIOD_S, HUD_PERIOD_S = 0.01, 0.02, 0.2
#: below this speed MINI_CAR (the lead-present bit) is set with or without a lead, as openpilot
#: does "so ACC can be engaged" at low speed (m/s)
LOW_SPEED_LEAD_MPS = 12.0
#: LKAS_HUD as openpilot's create_ui_command sends it with no lines and no alert (its static values;
#: the lane-sway fields its defaults: fs-ecu does not read the camera's bus, docs/toyota_rav4.md);
#: BARRIERS and TWO_BEEPS are set per frame (interface.py)
HUD_SIGNALS = MappingProxyType({"LKAS_STATUS": 1, "LEFT_LINE": 2, "RIGHT_LINE": 2, "BARRIERS": 0, "SET_ME_X01": 1,
                                "SET_ME_X02": 2, "LANE_SWAY_FLD": 7, "LANE_SWAY_SENSITIVITY": 2, "LANE_SWAY_TOGGLE": 1,
                                "LDA_SA_TOGGLE": 1, "LDA_SENSITIVITY": 2, "LDW_EXIST": 1, "TWO_BEEPS": 0})
#: read-only (MappingProxyType): ToyotaTxChannel packs a constant frame once per counter value
LKA_SIGNALS = MappingProxyType({"SET_ME_1": 1, "STEER_REQUEST": 0, "STEER_TORQUE_CMD": 0, "LKA_STATE": 0})
#: STEERING_LTA as openpilot sends it on a torque-steered TSS2 car: no request, angle 0, no wind-down
#: (panda blocks any of those without its LTA flag), SETME_X3 3 (TSS 2.0), PERCENTAGE 100
LTA_SIGNALS = MappingProxyType({"SETME_X1": 1, "SETME_X3": 3, "PERCENTAGE": 100, "TORQUE_WIND_DOWN": 0, "ANGLE": 0,
                                "STEER_ANGLE_CMD": 0, "STEER_REQUEST": 0, "STEER_REQUEST_2": 0,
                                "CLEAR_HOLD_STEERING_ALERT": 0})
