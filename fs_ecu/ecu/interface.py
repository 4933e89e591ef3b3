"""The typed boundary between the bus and the core: CarState in, CarControl out.

Named after opendbc's ``CarInterface`` / ``CarState`` / ``CarControl``. A vehicle interface
turns that vehicle's frames into a :class:`CarState` and packs a :class:`CarControl` into that
vehicle's frames; the core (:class:`fs_ecu.ecu.controls.Controls`) sees only these two types.
Why the seam: a vehicle is one folder ``fs_ecu/vehicles/<name>/`` whose interface is a
:class:`VehicleInterface`; the core, the guard, the limiter and the node stay as they are and know
no vehicle (this package never imports ``fs_ecu.vehicles``).

Plain dataclasses with slots and plain numbers (no enum arithmetic): both are built once per
command cycle, on the hot path.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Literal, Mapping

import can

from fs_ecu.can.codec import CodecStats, FsCodec
from fs_ecu.can.tx_channel import TxChannel
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.states import EcuState, Fault, Inhibit

__all__ = ["CarState", "CarControl", "Output", "VehicleInterface", "CodecInterface"]


@dataclass(slots=True)
class CarState:
    """What the vehicle reports at one instant, in SI units, already checked (E2E, ranges).

    Freshness and validity are per input, as the receive states have them: `*_fresh` a valid
    frame arrived within the input's timeout; `*_valid` the newest frame on it was not
    rejected. The cruise and pedal fields are for vehicles that report them (None: this
    vehicle has no such signal, as the fs_ecu DBC has not).

    `set_speed` is the driver's cruise set speed where one applies now (the interface decides
    when: the RAV4 only while its cruise is engaged with a set speed > 0); the core never
    commands more (:meth:`fs_ecu.ecu.limiter.CommandLimiter.engaged`). None: no set speed.

    `ego_accel` is the ego's measured actual acceleration (m/s^2), what a 4-D table is read at:
    the slope of the speed signal (:class:`fs_ecu.ecu.accel_estimate.SpeedSlope`, its error bound
    there). None: not measured yet (a 4-D table then reads UNVERIFIED).
    """

    ego_speed: float                 # m/s
    lead_valid: bool                 # a lead target is tracked
    lead_gap: float                  # m, bumper to bumper (inf without a lead)
    lead_rel_speed: float            # m/s, lead minus ego (0 without a lead)
    ego_fresh: bool
    ego_valid: bool
    radar_fresh: bool
    radar_valid: bool
    frames_rejected: int = 0         # rejected frames on our input IDs so far (monotonic)
    cruise_available: bool | None = None   # the vehicle's cruise main switch
    cruise_enabled: bool | None = None     # the vehicle's cruise is engaged
    gas_pressed: bool | None = None
    brake_pressed: bool | None = None
    set_speed: float | None = None         # m/s, the driver's cruise set speed (caps the command)
    ego_accel: float | None = None         # m/s^2, measured (the speed's slope); None: not yet


@dataclass(slots=True)
class CarControl:
    """What the core decided for one command cycle; the interface packs it.

    `speed_cmd` is the (rate-limited) speed command; `accel_cmd` the acceleration the shared
    vehicle model gives for it, a = clip((speed_cmd - ego_speed) / tau, u_min, u_max), for
    vehicles that take an acceleration (send it only while `engaged`). `faults` is the bit set
    of :class:`Fault` (an int: IntFlag arithmetic is too slow per cycle; see :attr:`fault_flags`),
    `guard_value` the guard's V in m (NaN unknown, +inf no lead; the interface saturates it).
    """

    speed_cmd: float
    accel_cmd: float
    engaged: bool
    region: int
    guard_state: GuardState
    state: EcuState
    faults: int
    inhibit: Inhibit
    guard_value: float = math.nan
    table_id: int = 0

    @property
    def fault_flags(self) -> Fault:
        return Fault(self.faults)


@dataclass(frozen=True, slots=True)
class Output:
    """One transmitted message: its channel, how its signals follow from a CarControl, its schedule.

    every = "command": sent each command cycle (ecu.cmd_rate_hz); "status": at
    ecu.status_rate_hz, carrying every fault since the previous one (a successful send of
    every status output clears the latched faults); a number: its own period in s (frames a car
    needs at a fixed rate, e.g. the RAV4's STEERING_LKA at 100 Hz), with the last CarControl.
    """

    channel: TxChannel
    signals: Callable[[CarControl], Mapping[str, float]]
    every: Literal["command", "status"] | float


class VehicleInterface(ABC):
    """One vehicle's side of the bus: frames -> :class:`CarState`; :class:`CarControl` -> frames.

    Each input has one receive state (:class:`fs_ecu.can.rx_state.MessageState`), each output
    one transmit channel (:class:`fs_ecu.can.tx_channel.TxChannel`); the node never touches a
    counter. IDs, layouts and ranges come from the vehicle's DBC.
    """

    #: registry name (its folder's in ``fs_ecu.vehicles``)
    name: str = ""

    outputs: tuple[Output, ...] = ()

    @abstractmethod
    def receive(self, msg: can.Message, now: float) -> bool | None:
        """One received frame at `now`: True accepted, False rejected (one of our IDs), None not ours.

        Never raises (a malformed frame is counted and dropped).
        """

    @abstractmethod
    def car_state(self, now: float) -> CarState:
        """The state at `now` from the latest accepted frames and the receive states."""

    @property
    @abstractmethod
    def stats(self) -> CodecStats:
        """Frames accepted / rejected (by reason) / sent / lost (counter jumps), live."""

    @property
    @abstractmethod
    def rx_ids(self) -> tuple[int, ...]:
        """The standard IDs this interface receives."""

    def can_filters(self) -> list[dict[str, Any]]:
        """python-can ``can_filters`` for the input IDs (kernel-side on SocketCAN)."""
        return [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in self.rx_ids]

    def output(self, name: str) -> Output:
        for out in self.outputs:
            if out.channel.name == name:
                return out
        raise KeyError(f"{type(self).__name__} sends no {name!r}")


class CodecInterface(VehicleInterface):
    """A vehicle whose frames an :class:`FsCodec` checks (E2E counter + CRC, DBC ranges).

    Subclasses set ``self.codec`` (its ``rx_states`` are the receive states) and implement
    :meth:`apply_signals` (the values of one accepted frame), :meth:`car_state` and ``outputs``.
    """

    codec: FsCodec

    @property
    def stats(self) -> CodecStats:
        return self.codec.stats

    @property
    def rx_ids(self) -> tuple[int, ...]:
        return tuple(self.codec.rx_states)

    def receive(self, msg: can.Message, now: float) -> bool | None:
        res = self.codec.receive(msg, now)
        if res is None:
            return False if getattr(msg, "arbitration_id", None) in self.codec.rx_states else None
        self.apply_signals(res[0], res[1])
        return True

    @abstractmethod
    def apply_signals(self, name: str, signals: Mapping[str, float]) -> None:
        """The decoded, range-checked values of one accepted frame of message `name`."""
