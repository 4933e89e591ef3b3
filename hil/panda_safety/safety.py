"""panda's safety code in a Python object: the RX/TX hooks, the 1 Hz tick, the timer, the flags.

One :class:`PandaSafety` is one panda in one safety mode, with its own copy of panda's C state
(hil.panda_safety.build). Nothing here re-states a rule of panda's: every verdict is the C code's.

Time is the log's: :meth:`PandaSafety.advance` moves panda's microsecond timer to a frame's
timestamp and runs the 1 Hz ticks that passed, as panda's tick handler would (the count the relay
check waits on, then ``safety_tick``'s lag test of the RX checks). The timer starts at 0 on the
first frame and wraps at 2^32 us as panda's does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from fs_ecu.model.errors import FsEcuError
from hil.panda_safety.build import load

__all__ = ["PandaSafety", "PandaSafetyError", "SafetyConfig", "openpilot_safety", "safety_mode_id"]

TICK_S = 1.0            # panda's safety tick runs at 1 Hz
MAX_GAP_S = 86400.0     # a longer jump between two frames is not one log's clock (epoch mixed with 0-based)
_U32 = 1 << 32


class PandaSafetyError(FsEcuError, ValueError):
    """A request panda's code cannot take: an unknown mode or platform, a frame no CAN bus carries."""


@dataclass(frozen=True)
class SafetyConfig:
    """The (mode, param) openpilot hands panda for a platform, with their names."""

    mode: int
    param: int
    mode_name: str
    platform: str = ""


def safety_mode_id(mode: int | str) -> tuple[int, str]:
    """(number, name) of a safety mode, by name (opendbc's CarParams.SafetyModel, e.g. 'toyota') or number."""
    from opendbc.car import structs

    names: dict[str, int] = dict(structs.CarParams.SafetyModel.schema.enumerants)
    if isinstance(mode, str):
        if mode not in names:
            raise PandaSafetyError(f"unknown safety mode {mode!r} (opendbc's CarParams.SafetyModel: "
                                   f"{', '.join(sorted(names))})", source="panda safety")
        return names[mode], mode
    by_id = {v: k for k, v in names.items()}
    return int(mode), by_id.get(int(mode), str(mode))


def openpilot_safety(platform: str, *, alpha_long: bool = False) -> SafetyConfig:
    """The first panda's safety mode and param that opendbc's CarInterface sets for `platform`.

    `platform` is opendbc's name (e.g. 'TOYOTA_RAV4_TSS2'); `alpha_long` is openpilot's alpha
    longitudinal toggle. The param comes from opendbc itself (for a Toyota: the EPS torque factor
    in the low byte, ALT_BRAKE / STOCK_LONGITUDINAL / LTA / SECOC flags above it), so it follows
    the pinned opendbc rather than a copy of its rules.
    """
    from opendbc.car import gen_empty_fingerprint
    from opendbc.car.car_helpers import interfaces

    if platform not in interfaces:
        raise PandaSafetyError(f"opendbc knows no platform {platform!r}", source="panda safety")
    cp = interfaces[platform].get_params(platform, gen_empty_fingerprint(), [], alpha_long, False, False)
    cfg = cp.safetyConfigs[0]
    return SafetyConfig(mode=int(cfg.safetyModel.raw), param=int(cfg.safetyParam),
                        mode_name=str(cfg.safetyModel), platform=platform)


class PandaSafety:
    """One panda in safety `mode` with `param`; feed it a log's frames in order."""

    def __init__(self, mode: int | str, param: int = 0, *, alternative_experience: int = 0,
                 platform: str = "") -> None:
        mode_id, mode_name = safety_mode_id(mode)
        if not (0 <= param < 1 << 16):
            raise PandaSafetyError(f"safety param must be a 16-bit number, got {param!r}", source="panda safety")
        self._ffi, self._lib = load()
        if self._lib.fs_init(mode_id, param, alternative_experience) != 0:
            raise PandaSafetyError(f"panda's release firmware has no safety mode {mode_name!r} ({mode_id})",
                                   source="panda safety")
        self.config = SafetyConfig(mode=mode_id, param=param, mode_name=mode_name, platform=platform)
        self._t0: float | None = None
        self._t_last = 0.0
        self._clock_ticks = 0   # ticks run by advance(): the next is at t0 + (this + 1) s
        self.ticks = 0

    @classmethod
    def for_platform(cls, platform: str, *, alpha_long: bool = False) -> PandaSafety:
        """panda as openpilot sets it up for opendbc's `platform` (:func:`openpilot_safety`)."""
        cfg = openpilot_safety(platform, alpha_long=alpha_long)
        return cls(cfg.mode, cfg.param, platform=platform)

    # ------------------------------------------------------------------ time
    def set_timer_us(self, t_us: int) -> None:
        """panda's free-running microsecond timer, as the hooks and the tick read it."""
        self._lib.fs_set_timer(int(t_us) % _U32)

    def tick(self) -> None:
        """panda's 1 Hz tick: the safety mode's age in ticks + 1, then the RX checks' lag test."""
        self._lib.fs_tick()
        self.ticks += 1

    def advance(self, t: float, on_tick: Callable[[float], None] | None = None) -> None:
        """Move panda's clock to log time `t` (s), running each 1 Hz tick that passed on the way.

        The first call anchors the timer (0 us) and the ticks (one each whole second after it).
        A timestamp before the last one (two processes' clocks in one log) leaves the clock where
        it was: panda's timer never runs backwards. `on_tick(t_tick)` hears of each tick after it ran.
        """
        if not math.isfinite(t):
            raise PandaSafetyError(f"a frame's timestamp is {t!r}", source="panda safety")
        if self._t0 is None:
            self._t0 = self._t_last = t
        if t - self._t_last > MAX_GAP_S:
            raise PandaSafetyError(f"timestamps jump from {self._t_last:.6f} to {t:.6f} s: not one log's clock",
                                   source="panda safety")
        t = max(t, self._t_last)
        while t >= (t_tick := self._t0 + (self._clock_ticks + 1) * TICK_S):
            self._set_log_time(t_tick)
            self.tick()
            self._clock_ticks += 1
            if on_tick is not None:
                on_tick(t_tick)
        self._set_log_time(t)
        self._t_last = t

    def _set_log_time(self, t: float) -> None:
        assert self._t0 is not None
        self.set_timer_us(round((t - self._t0) * 1e6))

    # ---------------------------------------------------------------- frames
    def _frame(self, msg: can.Message, bus: int) -> tuple[int, int, bool, bytes, int]:
        data = bytes(msg.data)
        if not 0 <= bus <= 7:
            raise PandaSafetyError(f"bus {bus!r} is not one of panda's (0-7)", source="panda safety")
        return bus, int(msg.arbitration_id), bool(msg.is_extended_id), data, len(data)

    def _verdict(self, rc: int, msg: can.Message, bus: int) -> bool:
        if rc < 0:
            raise PandaSafetyError(f"0x{msg.arbitration_id:X} on bus {bus}: no CAN frame has {len(msg.data)} "
                                   "data bytes", source="panda safety")
        return rc == 1

    def rx(self, msg: can.Message, bus: int = 0) -> bool:
        """A frame panda received from the car on `bus`: False if its RX checks find it invalid."""
        return self._verdict(self._lib.fs_rx(*self._frame(msg, bus)), msg, bus)

    def tx(self, msg: can.Message, bus: int = 0) -> bool:
        """A frame the ECU asks panda to send on `bus`: True if panda sends it, False if it blocks it."""
        return self._verdict(self._lib.fs_tx(*self._frame(msg, bus)), msg, bus)

    def fwd(self, bus: int, addr: int) -> int:
        """Where panda forwards `addr` arriving on `bus` (0 <-> 2 through the harness); -1: blocked."""
        return int(self._lib.fs_fwd(bus, addr))

    # ----------------------------------------------------------------- state
    @property
    def controls_allowed(self) -> bool:
        return bool(self._lib.fs_controls_allowed())

    @property
    def longitudinal_allowed(self) -> bool:
        """Controls allowed and the gas not pressed on the last frame: what an accel command needs."""
        return bool(self._lib.fs_longitudinal_allowed())

    @property
    def relay_malfunction(self) -> bool:
        """A relay-checked TX address was seen from the car on its bus: panda blocks every TX from then."""
        return bool(self._lib.fs_relay_malfunction())

    @property
    def rx_checks_valid(self) -> bool:
        """Every RX check seen, not lagging (as of the last tick), checksum/counter/quality valid."""
        return bool(self._lib.fs_rx_checks_valid())

    @property
    def rx_checks_invalid(self) -> bool:
        """panda's own flag from its last tick (what it reports to openpilot in its health)."""
        return bool(self._lib.fs_rx_checks_invalid())

    @property
    def cruise_engaged(self) -> bool:
        """The car's cruise as panda last saw it (the PCM-cruise modes' cruise_engaged_prev)."""
        return bool(self._lib.fs_cruise_engaged_prev())

    @property
    def gas_pressed(self) -> bool:
        return bool(self._lib.fs_gas_pressed_prev())

    @property
    def brake_pressed(self) -> bool:
        return bool(self._lib.fs_brake_pressed_prev())

    @property
    def vehicle_moving(self) -> bool:
        return bool(self._lib.fs_vehicle_moving())

    @property
    def mode_age_ticks(self) -> int:
        """Ticks since the safety mode was set (the relay check waits for more than 1)."""
        return int(self._lib.fs_safety_mode_cnt())

    def state(self) -> dict[str, Any]:
        return {"mode": self.config.mode_name, "param": self.config.param, "ticks": self.ticks,
                "controls_allowed": self.controls_allowed, "relay_malfunction": self.relay_malfunction,
                "rx_checks_valid": self.rx_checks_valid, "cruise_engaged": self.cruise_engaged,
                "gas_pressed": self.gas_pressed, "brake_pressed": self.brake_pressed}
