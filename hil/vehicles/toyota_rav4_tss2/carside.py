"""The RAV4 TSS2's side of the buses in the HIL: the car's frames out, ACC_CONTROL & co. in.

:class:`ToyotaVehicleSide` is a :class:`hil.vehicle_side.VehicleSide` whose codec speaks
opendbc's Toyota layouts (Toyota checksum, STEERING_LKA's rolling counter, no E2E counter
otherwise). It sends what the car sends, at the car's rates (:data:`CAR_PERIODS`: the four
frames panda checks at panda's rates, SPEED, PCM_CRUISE_2 and the radar at 20 Hz); each message
keeps its own schedule on the simulated clock, so a rate that is no whole number of ticks
(0x0AA's 83 Hz on 10 ms ticks) still averages right.

Two buses, as the car is wired behind a panda (docs/toyota_rav4.md): the powertrain frames on
panda's bus 0 (:data:`PT_BUS`), where the ECU sends; the radar's tracks on their own bus
(:data:`RADAR_BUS`). On bus 0 a track ID would collide with the ECU's own addresses (TRACK_B_1
is 0x191, STEERING_LTA), which panda takes for a failed relay. Every frame reaches the log with
its bus as python-can's ``channel`` (an int: ASC and BLF write it as their channel number) and
its direction (``is_rx`` False for the ECU's frames), so a replay of the log knows where it was.
"""

from __future__ import annotations

import math
from typing import Any

import can

from fs_ecu.can.codec import CodecStats, Reject
from fs_ecu.can.motorola import MotorolaLayout
from fs_ecu.can.opendbc_dbc import load_opendbc, merged_database
from fs_ecu.vehicles.toyota_rav4_tss2.values import BUSES, N_TRACKS, PT_DBC, RADAR_DBC
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import toyota_checksum

from hil.vehicle_side import VehicleSide

__all__ = ["ToyotaCarCodec", "ToyotaVehicleSide", "CAR_PERIODS", "ECU_MESSAGES", "PT_BUS", "RADAR_BUS", "BUS_NAMES"]

#: panda's bus numbers of the car's buses (the vehicle's BUSES)
PT_BUS, RADAR_BUS = BUSES["powertrain"], BUSES["radar"]
BUS_NAMES = {n: name for name, n in BUSES.items()}

#: the car's frames and their periods (s): panda's rx checks (opendbc safety/modes/toyota.h) and the rest
CAR_PERIODS = {"WHEEL_SPEEDS": 1 / 83.0, "STEER_TORQUE_SENSOR": 1 / 50.0, "PCM_CRUISE": 1 / 33.0,
               "BRAKE_MODULE": 1 / 40.0, "SPEED": 1 / 50.0, "PCM_CRUISE_2": 1 / 33.0}
RADAR_PERIOD_S = 0.05
ECU_MESSAGES = ("ACC_CONTROL", "STEERING_LKA", "STEERING_LTA", "LKAS_HUD")
TRACKS_A = tuple(f"TRACK_A_{i}" for i in range(N_TRACKS))
TRACKS_B = tuple(f"TRACK_B_{i}" for i in range(N_TRACKS))


class ToyotaCarCodec:
    """encode(name, signals, t) and receive(msg) with the car's checks; counts like FsCodec."""

    def __init__(self, rx: tuple[str, ...], tx: tuple[str, ...]) -> None:
        db = merged_database(PT_DBC, RADAR_DBC)
        pt = load_opendbc(PT_DBC)   # the ECU's frames: STEERING_LTA shares 0x191 with the radar's TRACK_B_1
        self.layouts = {n: MotorolaLayout((pt if n in ECU_MESSAGES else db).get_message_by_name(n))
                        for n in set(rx) | set(tx)}
        self.rx_by_id = {self.layouts[n].frame_id: self.layouts[n] for n in rx}
        self.stats = CodecStats()

    def frame_id(self, name: str) -> int:
        return self.layouts[name].frame_id

    def encode(self, name: str, signals: dict[str, float], t: float) -> can.Message:
        lay = self.layouts[name]
        data = lay.pack(signals)
        if lay.has_checksum:
            data[-1] = toyota_checksum(lay.frame_id, data, lay.length)
        return can.Message(timestamp=t, arbitration_id=lay.frame_id, data=data, is_extended_id=False, check=False)

    def receive(self, msg: can.Message) -> tuple[str, dict[str, float]] | None:
        lay = self.rx_by_id.get(msg.arbitration_id)
        st = self.stats
        if lay is None:
            st.rejected[Reject.UNKNOWN_ID] += 1
            return None
        d = msg.data
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            st.rejected[Reject.FRAME_TYPE] += 1
            return None
        if len(d) != lay.length:
            st.rejected[Reject.DLC] += 1
            return None
        if lay.has_checksum and toyota_checksum(lay.frame_id, d, lay.length) != d[-1]:
            st.rejected[Reject.CHECKSUM] += 1
            return None
        st.accepted[lay.name] += 1
        return lay.name, lay.unpack(d)


class ToyotaVehicleSide(VehicleSide):
    """The RAV4 on its powertrain bus endpoint (`bus`) and its radar's (`radar_bus`).

    `radar_bus` None puts the tracks on the powertrain bus: the one-bus layout no panda-equipped
    car has, kept only so that a test can show panda refusing it (relay malfunction).
    """

    TX = tuple(CAR_PERIODS) + TRACKS_A + TRACKS_B
    RX = ECU_MESSAGES

    def __init__(self, bus: can.BusABC, *, radar_bus: can.BusABC | None = None,
                 log: can.Listener | None = None, **kwargs: Any) -> None:
        super().__init__(bus, **kwargs)
        self.radar_bus = radar_bus if radar_bus is not None else bus
        self.radar_bus_no = RADAR_BUS if radar_bus is not None else PT_BUS
        self._log_frame = log.on_message_received if log is not None else None
        # the base logs what it receives (the ECU's frames, bus 0) through _log
        self._log = self._log_ecu_frame if log is not None else None
        track_ids = {self.codec.frame_id(n) for n in TRACKS_A + TRACKS_B}
        self._bus_of = {name: (self.radar_bus, self.radar_bus_no) if self.codec.frame_id(name) in track_ids
                        else (bus, PT_BUS) for name in self.TX}
        self._ecu_ids = frozenset(self.codec.frame_id(n) for n in self.RX)
        self._radar_last: dict[int, bytes] = {}   # each radar ID's last frame sent, to tell a leak from the ECU's
        self._next = {name: 0.0 for name in CAR_PERIODS}
        self._radar_next = 0.0
        self.acc_id = self.codec.frame_id("ACC_CONTROL")

    def _log_ecu_frame(self, msg: can.Message) -> None:
        fid = msg.arbitration_id
        if fid not in self._ecu_ids or self._radar_last.get(fid) == bytes(msg.data):
            # not the ECU's: an echo of the car's own frame, or the radar's heard on this bus (python-can's
            # udp_multicast delivers every group on its one port to each socket: TRACK_B_1 is 0x191 too)
            return
        msg.channel, msg.is_rx = PT_BUS, False
        self._log_frame(msg)   # type: ignore[misc]  # _log_frame is set per instance (a callable attribute), mypy sees the method

    def send(self, name: str, signals: dict[str, float], t: float) -> can.Message | None:
        """Encode and send one of the car's frames on its bus; None if the bus refused it."""
        msg = self._encode(name, signals, t)
        if self._corrupt is not None and self._corrupt(msg):
            self.corrupted += 1
        bus, bus_no = self._bus_of[name]
        if bus_no != PT_BUS:
            self._radar_last[msg.arbitration_id] = bytes(msg.data)
        if not self._put(bus, name, msg, t):
            return None
        if self._log_frame is not None:
            msg.channel, msg.is_rx = bus_no, True
            self._log_frame(msg)
        return msg

    def send_raw(self, msg: can.Message, bus_no: int = PT_BUS) -> None:
        """A frame as it is (fuzzing, malformed input) on panda's bus `bus_no` (the radar's or bus 0)."""
        (self.radar_bus if bus_no == self.radar_bus_no else self.bus).send(msg)
        if self._log_frame is not None:
            msg.channel, msg.is_rx = bus_no, True
            self._log_frame(msg)

    def accounting(self, ecu_codec: CodecStats | None = None) -> dict[str, Any]:
        """As the base's, but the car's frames the ECU does not take as inputs (TRACK_B, the steering
        sensor: a real car sends them) are counted apart as ``not_inputs``, not as rejected."""
        out = super().accounting(ecu_codec)
        if ecu_codec is not None:
            foreign = ecu_codec.rejected.get(Reject.UNKNOWN_ID, 0)
            to = out["to_ecu"]
            to["not_inputs"] = foreign
            to["rejected_total"] -= foreign
            to["rejected"].pop(Reject.UNKNOWN_ID.value, None)
            out["rejected"] -= foreign
            out["lost"] = out["sent"] - out["received"] - out["rejected"] - foreign
            to["lost"] = to["sent_total"] - to["accepted_total"] - to["rejected_total"] - foreign
        return out

    def make_codec(self) -> ToyotaCarCodec:  # type: ignore[override]  # the Toyota codec has FsCodec's receive/encode, not its class
        return ToyotaCarCodec(self.RX, self.TX)

    def due(self, t: float) -> list[str]:
        """The car's frames due at `t` (each advanced by its own period)."""
        out = []
        for name, nxt in self._next.items():
            if t + 1e-9 >= nxt:
                out.append(name)
                period = CAR_PERIODS[name]
                k = math.floor((t + 1e-9 - nxt) / period) + 1
                self._next[name] = nxt + k * period
        return out

    def radar_due(self, t: float) -> bool:
        if t + 1e-9 >= self._radar_next:
            self._radar_next += RADAR_PERIOD_S * (math.floor((t + 1e-9 - self._radar_next) / RADAR_PERIOD_S) + 1)
            return True
        return False

    def send_tracks(self, tracks: list[tuple[float, float, float]], t: float) -> None:
        """All 16 TRACK_A slots (the given (dist, lat, rel) in the first slots, the rest empty),
        TRACK_B for the occupied ones; the radar's 8-bit COUNTER is its frame count."""
        for i in range(N_TRACKS):
            if i < len(tracks):
                dist, lat, rel = tracks[i]
                # the radar's ranges: nothing nearer than 0.5 m (contact), |rel| < 50 m/s
                sig = {"LONG_DIST": min(max(dist, 0.5), 327.0), "LAT_DIST": min(max(lat, -40.0), 40.0),
                       "REL_SPEED": min(max(rel, -50.0), 50.0), "VALID": 1}
            else:
                sig = {"LONG_DIST": 327.0, "LAT_DIST": 0.0, "REL_SPEED": 0.0, "VALID": 0}
            sig["COUNTER"] = self.sent[TRACKS_A[i]] & 0xFF
            self.send(TRACKS_A[i], sig, t)
            if i < len(tracks):
                self.send(TRACKS_B[i], {"COUNTER": self.sent[TRACKS_B[i]] & 0xFF, "SCORE": 100}, t)
