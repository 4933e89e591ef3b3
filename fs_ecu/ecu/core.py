"""The ECU core: a pure step ``(inputs, now) -> outputs``; no bus, no clock.

:class:`EcuCore` is fed decoded, validated frames (:meth:`EcuCore.feed`) and
rejections (:meth:`EcuCore.reject`) with the time they were received, and
computes one command cycle per :meth:`EcuCore.step`. Because time only enters
through the ``now`` arguments, the same core runs on a real bus in real time
(:class:`fs_ecu.ecu.node.EcuNode.run`) and in lockstep under a simulated clock
(HIL), with identical results for identical inputs.

State machine (ECU_STATUS.STATE)::

    INIT --(reengage_cycles good cycles)--> ACTIVE --(bad cycle)--> FAIL_SAFE
                                              ^                        |
                                              +--(reengage_cycles good)-+
    any --shutdown()--> SHUTDOWN (terminal)

Engaging and staying engaged are different tests:

* to (re-)engage, ``reengage_cycles`` consecutive cycles must have both
  inputs fresh (a valid frame within ``stale_periods`` of its period) and
  valid (the newest frame on the ID was not rejected), and the guard must
  allow it (:meth:`fs_ecu.ecu.guard.Guard.may_engage`: inside the safe set with
  the hysteresis, V > margin + hysteresis, or no lead, or no table where
  ``allow_unverified``). Until then the driver keeps control, and
  ECU_STATUS.INHIBIT says why;
* once ACTIVE, the ECU stays engaged while the inputs stay fresh and valid
  and the state is on the table's grid: outside the safe set the guard
  picks, each cycle, the policy with the better worst case (fallback or
  FollowerStopper), which never does worse than the FollowerStopper alone.

Engaged only in ACTIVE; otherwise SPEED_CMD ramps down.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import Any, Mapping

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import FallbackParams, fallback_brake, follower_stopper
from fs_ecu.ecu.guard import FROM_CONFIG, Guard, GuardState
from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.model.table import SafetyTable

__all__ = ["EcuState", "Fault", "Inhibit", "EcuOutputs", "CoreStats", "EcuCore", "RADAR", "EGO"]

RADAR = "RADAR_LEAD"
EGO = "EGO_SPEED"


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
    TABLE_MISMATCH = 0x400   # reserved: a mismatching table is refused at start (TableError)
    LOG_ERROR = 0x800        # a frame could not be written to --log (set by the node, latched)


class Inhibit(IntEnum):
    """ECU_STATUS.INHIBIT: why the ECU is not engaged (see the DBC comment)."""

    NONE = 0              # engaged
    SETTLING = 1          # every condition holds; counting the re-engage cycles
    INPUTS = 2            # an input is stale or invalid
    OUTSIDE_SAFE_SET = 3  # V <= margin + hysteresis: engaging only inside the safe set
    UNVERIFIED = 4        # the state is off the table's grid
    NO_TABLE = 5          # no table, and unverified engagement was not allowed
    SHUTDOWN = 6


_INIT, _ACTIVE, _FAIL_SAFE, _SHUTDOWN = 0, 1, 2, 3
_OVERRIDE, _UNVERIFIED, _OUTSIDE_FS = int(GuardState.OVERRIDE), int(GuardState.UNVERIFIED), int(GuardState.OUTSIDE_FS)
_IN_NONE, _IN_SETTLING, _IN_INPUTS, _IN_OUTSIDE, _IN_UNVERIFIED, _IN_NO_TABLE, _IN_SHUTDOWN = range(7)
_F_RADAR_STALE, _F_EGO_STALE, _F_RADAR_INVALID, _F_EGO_INVALID = 0x1, 0x2, 0x4, 0x8
_F_FRAME_REJECTED, _F_GUARD_OVERRIDE, _F_GUARD_UNVERIFIED, _F_NO_TABLE = 0x10, 0x20, 0x40, 0x80
_F_TX_ERROR, _F_LATE_CYCLE = 0x100, 0x200
_EPS = 1e-9  # float slack on time comparisons (simulated clocks accumulate rounding)


@dataclass
class EcuOutputs:
    """One command cycle: the CRUISE_CMD signals and the current ECU_STATUS signals."""

    command: dict[str, float]
    status: dict[str, float]


@dataclass
class CoreStats:
    cycles: int = 0
    transitions: Counter = field(default_factory=Counter)   # (from, to) state names
    overrides: int = 0                                       # entries into OVERRIDE
    engaged_cycles: int = 0
    rejected_inputs: Counter = field(default_factory=Counter)  # by input name

    def as_dict(self) -> dict[str, Any]:
        return {
            "cycles": self.cycles,
            "engaged_cycles": self.engaged_cycles,
            "transitions": {f"{a}->{b}": n for (a, b), n in self.transitions.items()},
            "overrides": self.overrides,
            "rejected_inputs": dict(self.rejected_inputs),
        }


class EcuCore:
    """Freshness, fault flags, state machine, controller, guard and limiter."""

    def __init__(self, config: EcuConfig, table: SafetyTable | None = None, *, allow_unverified: bool = False,
                 fallback_table: SafetyTable | str | None = FROM_CONFIG) -> None:
        config.check_command_period()
        self.config = config
        ecu = config.ecu
        self.controller = config.controller
        self.fallback = config.fallback()
        self.r = float(getattr(config.controller, "r", self.fallback.r))
        self.cmd_period = 1.0 / ecu.cmd_rate_hz
        self.reengage_cycles = int(ecu.reengage_cycles)
        self.stale_after = {RADAR: ecu.stale_periods * ecu.radar_period_s + _EPS,
                            EGO: ecu.stale_periods * ecu.ego_period_s + _EPS}
        self.guard = Guard(config, table, allow_unverified, fallback_table)
        self.allow_unverified = bool(allow_unverified)
        self.limiter = CommandLimiter(self.r, ecu.max_accel, ecu.max_jerk, ecu.failsafe_decel)
        self.stats = CoreStats()
        self._is_fs = not isinstance(self.controller, FallbackParams)
        self.state = _INIT
        self.faults = 0
        self._latched = 0
        self._good = 0
        self._last_step: float | None = None
        self._last_valid: dict[str, float | None] = {RADAR: None, EGO: None}
        self._invalid = {RADAR: False, EGO: False}
        # latest valid input values (plain floats)
        self.gap = math.inf
        self.rel_speed = 0.0
        self.lead_valid = False
        self.ego_speed = 0.0
        self.region = 0
        self.target = 0.0
        self.inhibit = _IN_INPUTS
        self._command: dict[str, float] = {"SPEED_CMD": 0.0, "ENGAGED": 0, "REGION": 0,
                                           "GUARD_STATE": self.guard.state}

    # ------------------------------------------------------------- inputs
    def feed(self, name: str, signals: Mapping[str, float], now: float) -> None:
        """A valid, decoded frame of input `name` received at `now`."""
        if name == RADAR:
            valid = signals["LEAD_VALID"] >= 0.5
            self.lead_valid = valid
            if valid:
                self.gap = float(signals["LEAD_GAP"])
                self.rel_speed = float(signals["LEAD_REL_SPEED"])
            else:
                self.gap = math.inf
                self.rel_speed = 0.0
        elif name == EGO:
            self.ego_speed = float(signals["SPEED"])
        else:
            return
        self._last_valid[name] = now
        self._invalid[name] = False

    def reject(self, name: str | None, now: float) -> None:
        """A frame on one of our input IDs was rejected (None: on an unknown input)."""
        self._latched |= _F_FRAME_REJECTED
        if name in self._invalid:
            self._invalid[name] = True
            self.stats.rejected_inputs[name] += 1

    def note_tx_error(self) -> None:
        self._latched |= _F_TX_ERROR

    def note_late_cycle(self) -> None:
        self._latched |= _F_LATE_CYCLE

    def is_fresh(self, name: str, now: float) -> bool:
        last = self._last_valid.get(name)
        return last is not None and now - last <= self.stale_after[name]

    # --------------------------------------------------------------- step
    def step(self, now: float) -> EcuOutputs:
        """One command cycle at time `now` (s, any monotonic timebase)."""
        last = self._last_step
        dt = self.cmd_period if last is None else now - last
        if not (dt >= 0.0):  # time went backwards or NaN: no rate budget this cycle
            dt = 0.0
        self._last_step = now
        self.stats.cycles += 1
        guard = self.guard
        if self.state == _SHUTDOWN:
            return EcuOutputs(dict(self._command), self.status())

        faults = 0
        lr, le = self._last_valid[RADAR], self._last_valid[EGO]
        if lr is None or now - lr > self.stale_after[RADAR]:
            faults |= _F_RADAR_STALE
        if le is None or now - le > self.stale_after[EGO]:
            faults |= _F_EGO_STALE
        if self._invalid[RADAR]:
            faults |= _F_RADAR_INVALID
        if self._invalid[EGO]:
            faults |= _F_EGO_INVALID
        if not guard.has_table:
            faults |= _F_NO_TABLE

        prev_guard = guard.state
        may_engage = False
        if faults & 0xF:
            gstate = guard.unusable()
            ok = False
        else:
            gap, rel, ego = self.gap, self.rel_speed, self.ego_speed
            if self._is_fs:
                u, region = follower_stopper(gap, rel, ego, self.controller)
            else:
                u, region = fallback_brake(gap, rel, ego, self.controller)
            gstate = guard.evaluate(gap, rel, ego, self.lead_valid)
            if gstate == _OVERRIDE:
                u = fallback_brake(gap, rel, ego, self.fallback)[0]
                region = 0
                faults |= _F_GUARD_OVERRIDE
                if prev_guard != _OVERRIDE:
                    self.stats.overrides += 1
            elif gstate == _OUTSIDE_FS:
                faults |= _F_GUARD_OVERRIDE   # outside the safe set; the FollowerStopper's worst case is better
            elif gstate == _UNVERIFIED and guard.has_table:
                faults |= _F_GUARD_UNVERIFIED
            self.region = region
            self.target = u
            # no table: never engage unless allowed, also with no lead (NO_LEAD would pass otherwise)
            ok = gstate != _UNVERIFIED and (guard.has_table or self.allow_unverified)
            may_engage = ok and guard.may_engage()
        self.faults = faults

        # state machine: staying engaged needs `ok`; (re-)engaging needs `may_engage` for
        # reengage_cycles consecutive cycles (inside the safe set with the hysteresis)
        state = self.state
        if state == _ACTIVE:
            self._good = 0
            if not ok:
                self._transition(_FAIL_SAFE)
        else:
            self._good = self._good + 1 if may_engage else 0
            if self._good >= self.reengage_cycles:
                self._good = 0
                self._transition(_ACTIVE)
                # start from the ego's speed: engaging never commands a step
                self.limiter.reset(self.ego_speed)
        self.inhibit = self._inhibit_reason(faults, gstate, may_engage)

        if self.state == _ACTIVE:
            cmd = self.limiter.engaged(self.target, dt)
            engaged = 1
            self.stats.engaged_cycles += 1
        else:
            cmd = self.limiter.disengaged(dt)
            engaged = 0
        command = {"SPEED_CMD": cmd, "ENGAGED": engaged, "REGION": self.region, "GUARD_STATE": gstate}
        self._command = command
        return EcuOutputs(command, self.status())

    def _inhibit_reason(self, faults: int, gstate: int, may_engage: bool) -> int:
        if self.state == _ACTIVE:
            return _IN_NONE
        if faults & 0xF:
            return _IN_INPUTS
        if may_engage:
            return _IN_SETTLING
        if gstate == _UNVERIFIED:
            return _IN_UNVERIFIED if self.guard.has_table else _IN_NO_TABLE
        return _IN_OUTSIDE

    def _transition(self, new: int) -> None:
        self.stats.transitions[(EcuState(self.state).name, EcuState(new).name)] += 1
        self.state = new

    # ------------------------------------------------------------- status
    def status(self) -> dict[str, float]:
        """Current ECU_STATUS signals (latched bits included; see :meth:`clear_latched`)."""
        return {
            "STATE": self.state,
            "FAULT": self.faults | self._latched,
            "GUARD_VALUE": self.guard.published_value(),
            "TABLE_ID": self.guard.table_id,
            "INHIBIT": self.inhibit,
        }

    def clear_latched(self) -> None:
        """The ECU_STATUS carrying the latched bits went out: start a new window."""
        self._latched = 0

    @property
    def engaged(self) -> bool:
        return self.state == _ACTIVE

    @property
    def command(self) -> dict[str, float]:
        """The last CRUISE_CMD signals."""
        return self._command

    def shutdown(self, now: float | None = None) -> EcuOutputs:
        """Enter SHUTDOWN: the final, disengaged command (SPEED_CMD ramped one cycle)."""
        if self.state != _SHUTDOWN:
            dt = self.cmd_period
            if now is not None and self._last_step is not None and now >= self._last_step:
                dt = now - self._last_step
            cmd = self.limiter.disengaged(dt)
            self._transition(_SHUTDOWN)
            self.inhibit = _IN_SHUTDOWN
            self._command = {"SPEED_CMD": cmd, "ENGAGED": 0, "REGION": self.region,
                             "GUARD_STATE": self._command["GUARD_STATE"]}
            if now is not None:
                self._last_step = now
        return EcuOutputs(dict(self._command), self.status())
