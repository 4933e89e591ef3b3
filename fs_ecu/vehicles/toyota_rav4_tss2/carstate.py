"""The RAV4 TSS2's receive side: checked frames -> the latest values, per input a receive state.

Every input has one :class:`fs_ecu.can.rx_state.MessageState` (last valid time, invalid flag,
timeout = ``ecu.stale_periods`` nominal periods). The checks, in the order of the fs_ecu
codec's, each counted by :class:`fs_ecu.can.codec.Reject` reason: frame type, DLC, the Toyota
checksum (on every message whose layout has CHECKSUM), then plausibility (RANGE):

* WHEEL_SPEEDS must agree with SPEED (their mean within 2 km/h + 5 %). opendbc 0.3.1's TSS2
  layout has no wheel-speed fault bits (four 16-bit speeds), so this is the check that catches
  a failed wheel-speed sensor or a mis-scaled SPEED;
* a radar track that says VALID must be a possible object: ahead of the bumper (LONG_DIST >=
  0.5 m) and closing or opening by less than 50 m/s.

SET_SPEED (PCM_CRUISE_2) is in km/h whatever the cluster shows: the DBC's unit is km/h and
opendbc's own carstate converts it with KPH_TO_MS unconditionally; the display unit
(BODY_CONTROL_STATE_2.UNITS) applies to PCM_CRUISE_SM.UI_SET_SPEED, which is not read. On a car set
up in mph, SET_SPEED is the set speed in whole km/h (up to 0.5 km/h off the displayed mph value).

STEER_TORQUE_SENSOR carries nothing the ECU uses, but it is one of panda's RX checks (with
WHEEL_SPEEDS, PCM_CRUISE and BRAKE_MODULE): a broken checksum there, or a silence, ends panda's
controls_allowed, and then panda blocks every non-zero ACCEL_CMD. So it is checked here like an
input (fresh, checksum-valid): the ECU stops and cancels on the same frame panda does, instead of
sending what panda would block (the Toyota fuzz case in benchmarks/reliability found it). panda
latches: one bad frame of a checked message ends controls_allowed even if a good one follows
before the next command cycle, so every rejected frame of those messages is counted
(``panda_checked_rejects``) and the interface cancels on the next cycle.

The Toyota powertrain frames carry no alive counter: freshness is arrival time only. The lead is
picked among the 16 TRACK_A slots by the log decoder's selector
(:class:`fs_ecu.model.lead_selection.LeadSelector`: nearest usable in-lane track, lateral and
longitudinal hysteresis), so the car and its logs agree on which car is the lead.
"""

from __future__ import annotations

import math
from typing import Any

import can
from fs_ecu.can.codec import CodecStats, Reject
from fs_ecu.can.motorola import MotorolaLayout
from fs_ecu.can.opendbc_dbc import merged_database
from fs_ecu.can.rx_state import MessageState
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.lead_selection import NO_TARGET_M, LeadSelector, LeadSelectorParams
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import checksum_base
from fs_ecu.vehicles.toyota_rav4_tss2.values import (KPH, MAX_TRACK_REL_MPS, MIN_TRACK_DIST_M, N_TRACKS, PT_DBC,
                                                     RADAR_DBC, RX_PERIODS, WHEEL_TOL_KPH, WHEEL_TOL_REL)

__all__ = ["ToyotaReceiver", "RX_PERIODS", "N_TRACKS", "KPH", "PANDA_RX_CHECKS"]

#: the messages panda's Toyota safety mode RX-checks (opendbc safety/modes/toyota.h)
PANDA_RX_CHECKS = frozenset({"WHEEL_SPEEDS", "STEER_TORQUE_SENSOR", "PCM_CRUISE", "BRAKE_MODULE"})

_FRAME_TYPE, _DLC, _CHECKSUM, _RANGE, _UNKNOWN = (Reject.FRAME_TYPE, Reject.DLC, Reject.CHECKSUM, Reject.RANGE,
                                                  Reject.UNKNOWN_ID)
_EPS = 1e-9
#: the signals each input's frames are read for: (kind code used by receive(), names)
_READ = {"TRACK_A": (0, ("LONG_DIST", "LAT_DIST", "REL_SPEED", "VALID")), "SPEED": (1, ("SPEED",)),
         "WHEEL_SPEEDS": (2, ("WHEEL_SPEED_FR", "WHEEL_SPEED_FL", "WHEEL_SPEED_RR", "WHEEL_SPEED_RL")),
         "PCM_CRUISE": (3, ("CRUISE_ACTIVE", "GAS_RELEASED", "CRUISE_STATE")),
         "PCM_CRUISE_2": (4, ("MAIN_ON", "ACC_FAULTED", "SET_SPEED")), "BRAKE_MODULE": (5, ("BRAKE_PRESSED",)),
         "STEER_TORQUE_SENSOR": (6, ())}


class ToyotaReceiver:
    """Frames of the car bus (and the radar bus) -> checked latest values; never raises."""

    def __init__(self, config: EcuConfig, lead_params: LeadSelectorParams | None = None) -> None:
        ecu = config.ecu
        self.db = db = merged_database(PT_DBC, RADAR_DBC)
        periods = dict(RX_PERIODS, SPEED=ecu.ego_period_s)
        periods.update({f"TRACK_A_{i}": ecu.radar_period_s for i in range(N_TRACKS)})
        self.layouts: dict[int, MotorolaLayout] = {}
        self.states: dict[int, MessageState] = {}
        self.by_name: dict[str, MessageState] = {}
        for name, period in periods.items():
            lay = MotorolaLayout(db.get_message_by_name(name))
            st = MessageState(name, lay.frame_id, ecu.stale_periods * period)
            self.layouts[lay.frame_id], self.states[lay.frame_id], self.by_name[name] = lay, st, st
        self.track_ids = tuple(db.get_message_by_name(f"TRACK_A_{i}").frame_id for i in range(N_TRACKS))
        self.powertrain = tuple(self.by_name[n] for n in ("SPEED", "WHEEL_SPEEDS", "PCM_CRUISE", "PCM_CRUISE_2",
                                                         "BRAKE_MODULE", "STEER_TORQUE_SENSOR"))
        self.tracks = tuple(self.states[f] for f in self.track_ids)
        self._speed = self.by_name["SPEED"]
        # One lookup per frame on the hot path: per ID everything receive() needs. The checksum's
        # ID-and-length part precomputed (-1: the frame has none); the kind code and the fields it
        # reads (only the signals used, in this order); its track slot (-1: not a track).
        slot = {fid: i for i, fid in enumerate(self.track_ids)}
        self._rx: dict[int, tuple] = {}
        for fid, lay in self.layouts.items():
            kind, names = _READ["TRACK_A" if lay.name.startswith("TRACK_A_") else lay.name]
            self._rx[fid] = (lay.length, checksum_base(fid, lay.length) if lay.has_checksum else -1, kind,
                             lay.extractor(names), self.states[fid], lay.name, slot.get(fid, -1))
        self._scan_new = False    # a track frame arrived since the last lead selection (none yet: no lead)
        self._lead = (False, math.inf, 0.0)
        self.stats = CodecStats()
        self.selector = LeadSelector(lead_params)
        # latest accepted values (plain numbers)
        self.speed_kph = 0.0
        self.cruise_active = False
        self.gas_released = True
        self.cruise_state = 0
        self.main_on = False
        self.acc_faulted = False
        self.set_speed = 0.0
        self.brake_pressed = False
        # plain lists: one slot written per frame, all read once per scan (numpy scalars cost more here)
        self.track_dist = [NO_TARGET_M] * N_TRACKS
        self.track_lat = [0.0] * N_TRACKS
        self.track_rel = [0.0] * N_TRACKS
        self.track_valid = [False] * N_TRACKS
        #: rejected frames of panda's RX-checked messages so far: each one ends panda's controls_allowed
        #: at once, even if a valid frame follows before the next command cycle
        self.panda_checked_rejects = 0

    # ---------------------------------------------------------------- receive
    def receive(self, msg: can.Message, now: float) -> bool | None:
        """True accepted, False rejected (counted by reason), None not one of our IDs."""
        fid = msg.arbitration_id
        entry = self._rx.get(fid)
        if entry is None:
            self.stats.rejected[_UNKNOWN] += 1   # counted as FsCodec does (not an error)
            return None
        length, ck_base, kind, fields, st, name, slot = entry
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
            return self._reject(st, _FRAME_TYPE)
        data = msg.data
        n = len(data)
        if n != length or msg.dlc != length:
            return self._reject(st, _DLC)
        if ck_base >= 0 and (ck_base + sum(data[:-1])) & 0xFF != data[-1]:
            return self._reject(st, _CHECKSUM)
        v = MotorolaLayout.values(fields, data)
        if kind == 0:     # a track: LONG_DIST, LAT_DIST, REL_SPEED, VALID
            dist, lat, rel, vflag = v
            valid = vflag >= 0.5 and dist < NO_TARGET_M
            if valid and (dist < MIN_TRACK_DIST_M or abs(rel) > MAX_TRACK_REL_MPS):
                return self._reject(st, _RANGE)
            self.track_dist[slot] = dist if valid else NO_TARGET_M
            self.track_lat[slot] = lat
            self.track_rel[slot] = rel
            self.track_valid[slot] = valid
            self._scan_new = True
        elif kind == 1:
            self.speed_kph = v[0]
        elif kind == 2:
            mean = 0.25 * (v[0] + v[1] + v[2] + v[3])
            sp = self._speed
            ts = sp.last_valid_t   # compared only against a fresh SPEED (none yet at start-up)
            if ts is not None and now - ts <= sp.timeout_s + _EPS and \
                    abs(mean - self.speed_kph) > WHEEL_TOL_KPH + WHEEL_TOL_REL * self.speed_kph:
                return self._reject(st, _RANGE)
        elif kind == 3:
            self.cruise_active = v[0] >= 0.5
            self.gas_released = v[1] >= 0.5
            self.cruise_state = int(v[2])
        elif kind == 4:
            self.main_on = v[0] >= 0.5
            self.acc_faulted = v[1] >= 0.5
            self.set_speed = v[2]
        elif kind == 5:
            self.brake_pressed = v[0] >= 0.5
        # kind 6, STEER_TORQUE_SENSOR: no value read; only fresh and checksum-valid (one of panda's RX checks)
        st.last_valid_t = now
        st.invalid = False
        self.stats.accepted[name] += 1
        return True

    def _reject(self, st: MessageState, reason: Reject) -> bool:
        st.invalid = True
        st.rejected += 1
        if st.name in PANDA_RX_CHECKS:
            self.panda_checked_rejects += 1
        self.stats.rejected[reason] += 1
        return False

    # ------------------------------------------------------------------ state
    def set_speed_cap(self) -> float | None:
        """The driver's set speed (m/s) while the car's cruise is engaged, else None (no cap).

        Why only while CRUISE_ACTIVE and SET_SPEED > 0: the PCM sends SET_SPEED 0 until cruise is
        first engaged (opendbc's carstate: "hide until first enable"), and a cap of 0 would make the
        core command a stop the moment the driver hands over. Before the hand-over ACCEL_CMD is 0
        whatever the core commands; from the hand-over SET_SPEED is what the driver set (SET: about
        the car's speed, RES: the last one), and the cap lowers the command at once (a fall, never
        limited). PCM_CRUISE and PCM_CRUISE_2 arrive apart: for up to one 30 ms period at the
        hand-over the cap may be the previous one (or none), while ACCEL_CMD rises by at most
        4 m/s^3 x 30 ms = 0.12 m/s^2 from 0.
        """
        sp = self.set_speed
        return sp * KPH if self.cruise_active and sp > 0.0 else None

    @staticmethod
    def _ok(states: tuple[MessageState, ...], now: float) -> tuple[bool, bool]:
        """(all fresh, none invalid) over `states`."""
        fresh = valid = True
        for st in states:
            t = st.last_valid_t
            if t is None or now - t > st.timeout_s + _EPS:
                fresh = False
            if st.invalid:
                valid = False
        return fresh, valid

    def powertrain_ok(self, now: float) -> tuple[bool, bool]:
        return self._ok(self.powertrain, now)

    def radar_ok(self, now: float) -> tuple[bool, bool]:
        return self._ok(self.tracks, now)

    def select_lead(self, now: float) -> tuple[bool, float, float]:
        """(valid, gap m, relative speed m/s) of the lead among the fresh tracks at `now`.

        One selector row per radar scan (as the log decoder has one per sample), not per command
        cycle: the hysteresis counts scans; between scans the last result holds.
        """
        if not self._scan_new:
            return self._lead
        self._scan_new = False
        valid = self.track_valid
        usable = [bool(valid[i]) and st.last_valid_t is not None and now - st.last_valid_t <= st.timeout_s + _EPS
                  for i, st in enumerate(self.tracks)]
        k = self.selector.step_one(self.track_dist, self.track_lat, usable)
        self._lead = (False, math.inf, 0.0) if k < 0 else (True, float(self.track_dist[k]), float(self.track_rel[k]))
        return self._lead

    @property
    def rejected(self) -> int:
        return self.stats.rejected_total

    def freshness(self, now: float) -> dict[str, Any]:
        """Per input: age of the last valid frame (s, None never) and the invalid flag (for logs/tests)."""
        return {st.name: {"age_s": None if st.last_valid_t is None else now - st.last_valid_t,
                          "invalid": st.invalid} for st in self.states.values()}
