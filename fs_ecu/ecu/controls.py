"""The core: a pure step ``(CarState, now) -> CarControl``; no bus, no clock, no DBC.

:class:`Controls` (openpilot's name for the part between CarState and CarControl) is fed one
:class:`fs_ecu.ecu.interface.CarState` per command cycle and returns the cycle's
:class:`fs_ecu.ecu.interface.CarControl`. Because time only enters through `now`, the same core
runs on a real bus in real time (:meth:`fs_ecu.ecu.node.EcuNode.run`) and in lockstep under a
simulated clock (HIL), with identical results for identical inputs; because it sees only the
typed state, it runs unchanged behind any vehicle interface.

State machine (ECU_STATUS.STATE)::

    INIT --(reengage_cycles good cycles)--> ACTIVE --(bad cycle)--> FAIL_SAFE
                                              ^                        |
                                              +--(reengage_cycles good)-+
    any --shutdown()--> SHUTDOWN (terminal)

Engaging and staying engaged are different tests:

* to (re-)engage, ``reengage_cycles`` consecutive cycles must have both inputs fresh and valid
  (as the CarState says) and the guard must allow it (:meth:`fs_ecu.ecu.guard.Guard.may_engage`:
  inside the safe set with the hysteresis, V > margin + hysteresis, or no lead, or no table
  where ``allow_unverified``). Until then the driver keeps control, and ``inhibit`` says why;
* with a certified table, engaging also needs the certified NOMINAL (inside the invariant set W),
  and outside W the cycle carries FAULT OUTSIDE_CERTIFIED (docs/certify.md); a certificate whose
  assumptions the running loop does not meet is set aside by the guard, and then every cycle
  carries OUTSIDE_CERTIFIED;
* once ACTIVE, the ECU stays engaged while the inputs stay fresh and valid and the state is on
  the table's grid: outside the safe set the guard picks, each cycle, the policy with the
  better worst case (fallback or FollowerStopper), which never does worse than the
  FollowerStopper alone.

Engaged only in ACTIVE; otherwise the speed command ramps down. Engaged, the command is never
above the driver's set speed where the CarState has one (``CarState.set_speed``, lowered in the
limiter).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable

from fs_ecu.ecu.guard import FROM_CONFIG, DecisionAccelerator, Guard, GuardState
from fs_ecu.ecu.interface import CarControl, CarState
from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.ecu.states import INPUT_FAULTS, EcuState, Fault, Inhibit
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import FallbackParams, fallback_brake, follower_stopper
from fs_ecu.model.table import SafetyTable
from fs_ecu.model.vehicle import ego_accel

__all__ = ["Controls", "CoreStats", "TargetLaw"]

#: replaces the FollowerStopper's speed target (e.g. :class:`fs_ecu.ecu.maneuvers.ManeuverProgram`):
#: (car state, now, guard state, engaged, the FollowerStopper's or the guard's fallback target) -> target;
#: everything after the target (the state machine, the limiter, the vehicle's rules) is unchanged
TargetLaw = Callable[[CarState, float, GuardState, bool, float], float]

# The fault bits as plain ints, taken from the enum once: `int | Fault.X` dispatches to
# IntFlag.__ror__ and builds a Flag member, ~1.5 us each (measured), several times per cycle.
_RADAR_STALE, _EGO_STALE, _RADAR_INVALID, _EGO_INVALID, _FRAME_REJECTED, _GUARD_OVERRIDE, \
    _GUARD_UNVERIFIED, _NO_TABLE, _TX_ERROR, _LATE_CYCLE, _LOG_ERROR, _OUTSIDE_CERTIFIED = (int(f) for f in (
        Fault.RADAR_STALE, Fault.EGO_STALE, Fault.RADAR_INVALID, Fault.EGO_INVALID, Fault.FRAME_REJECTED,
        Fault.GUARD_OVERRIDE, Fault.GUARD_UNVERIFIED, Fault.NO_TABLE, Fault.TX_ERROR, Fault.LATE_CYCLE,
        Fault.LOG_ERROR, Fault.OUTSIDE_CERTIFIED))
_NAN = math.nan     # a measured acceleration not yet known (a 4-D table reads it as UNVERIFIED)
_INPUT_FAULTS = int(INPUT_FAULTS)
# The enum members bound once (an enum attribute lookup costs ~0.1 us; the step makes ~15).
_OVERRIDE, _OUTSIDE_FS, _UNVERIFIED = GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.UNVERIFIED
_INIT, _ACTIVE, _FAIL_SAFE, _SHUTDOWN = EcuState.INIT, EcuState.ACTIVE, EcuState.FAIL_SAFE, EcuState.SHUTDOWN


@dataclass
class CoreStats:
    cycles: int = 0
    transitions: Counter = field(default_factory=Counter)   # (from, to) state names
    overrides: int = 0                                       # entries into OVERRIDE
    engaged_cycles: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "cycles": self.cycles,
            "engaged_cycles": self.engaged_cycles,
            "transitions": {f"{a}->{b}": n for (a, b), n in self.transitions.items()},
            "overrides": self.overrides,
        }


class Controls:
    """Fault flags, state machine, controller, guard and limiter, on typed state."""

    def __init__(self, config: EcuConfig, table: SafetyTable | None = None, *, allow_unverified: bool = False,
                 fallback_table: SafetyTable | str | None = FROM_CONFIG, use_certificate: bool = True,
                 target: TargetLaw | None = None, car_actuator: ActuatorParams | None = None,
                 accelerator: DecisionAccelerator | None = None) -> None:
        config.check_command_period()
        self.target_law = target
        self.config = config
        ecu = config.ecu
        self.controller = config.controller
        self.vehicle = config.vehicle
        self.fallback = config.fallback()
        self.r = float(getattr(config.controller, "r", self.fallback.r))
        self.cmd_period = 1.0 / ecu.cmd_rate_hz
        self.reengage_cycles = int(ecu.reengage_cycles)
        self.guard = Guard(config, table, allow_unverified, fallback_table, use_certificate, car_actuator, accelerator)
        # A set-aside certificate (the loop is not covered by it): the state is never known to be in W,
        # so every cycle says so on the bus, stale inputs included, like NO_TABLE.
        self._always = _OUTSIDE_CERTIFIED if self.guard.certificate_mismatches else 0
        self.allow_unverified = bool(allow_unverified)
        self.limiter = CommandLimiter(self.r, ecu.max_accel, ecu.max_jerk, ecu.failsafe_decel)
        self.stats = CoreStats()
        self.state = _INIT
        self.faults = 0            # this cycle's fault bits
        self._latched = 0          # bits kept until clear_latched() (the status frame went out)
        self._rejected_seen = 0    # CarState.frames_rejected at the last cycle
        self._good = 0
        self._last_step: float | None = None
        self.ego_speed = 0.0       # of the last CarState (the limiter re-engages from it)
        self.region = 0
        self.target = 0.0
        self.inhibit = Inhibit.INPUTS
        self.last = CarControl(0.0, 0.0, False, 0, self.guard.state, self.state, 0, self.inhibit,
                               math.nan, self.guard.table_id)

    # ------------------------------------------------------------ events
    def note_tx_error(self) -> None:
        self._latched |= _TX_ERROR

    def note_late_cycle(self) -> None:
        self._latched |= _LATE_CYCLE

    def note_log_error(self) -> None:
        self._latched |= _LOG_ERROR

    def note_rejected(self, total: int) -> None:
        """The interface's count of rejected input frames is `total`: latch FRAME_REJECTED if it grew."""
        if total != self._rejected_seen:
            self._rejected_seen = total
            self._latched |= _FRAME_REJECTED

    # -------------------------------------------------------------- step
    def step(self, cs: CarState, now: float) -> CarControl:
        """One command cycle at time `now` (s, any monotonic timebase)."""
        last = self._last_step
        dt = self.cmd_period if last is None else now - last
        if not (dt >= 0.0):  # time went backwards or NaN: no rate budget this cycle
            dt = 0.0
        self._last_step = now
        self.stats.cycles += 1
        if self.state is _SHUTDOWN:
            return self.last
        if cs.frames_rejected != self._rejected_seen:
            self.note_rejected(cs.frames_rejected)
        self.ego_speed = cs.ego_speed
        guard = self.guard

        faults = self._always
        if not cs.radar_fresh:
            faults |= _RADAR_STALE
        if not cs.ego_fresh:
            faults |= _EGO_STALE
        if not cs.radar_valid:
            faults |= _RADAR_INVALID
        if not cs.ego_valid:
            faults |= _EGO_INVALID
        if not guard.has_table:
            faults |= _NO_TABLE

        prev_guard = guard.state
        may_engage = False
        if faults & _INPUT_FAULTS:
            gstate = guard.unusable()
            ok = False
        else:
            gap, rel, ego = cs.lead_gap, cs.lead_rel_speed, cs.ego_speed
            if isinstance(self.controller, FallbackParams):
                u, region = fallback_brake(gap, rel, ego, self.controller)
            else:
                u, region = follower_stopper(gap, rel, ego, self.controller)
            acc = cs.ego_accel
            # a target law (a maneuver) may command anything: the certificate then bounds no request
            gstate = guard.evaluate(gap, rel, ego, cs.lead_valid, _NAN if acc is None else acc,
                                    u if self.target_law is None else _NAN)
            if gstate is _OVERRIDE:
                u = fallback_brake(gap, rel, ego, self.fallback)[0]
                region = 0
                faults |= _GUARD_OVERRIDE
                if prev_guard is not _OVERRIDE:
                    self.stats.overrides += 1
            elif gstate is _OUTSIDE_FS:
                faults |= _GUARD_OVERRIDE   # outside the safe set; the FollowerStopper's worst case is better
            elif gstate is _UNVERIFIED and guard.has_table:
                faults |= _GUARD_UNVERIFIED
            if guard.outside_certified:
                faults |= _OUTSIDE_CERTIFIED
            self.region = region
            self.target = u
            # no table: never engage unless allowed, also with no lead (NO_LEAD would pass otherwise)
            ok = gstate is not _UNVERIFIED and (guard.has_table or self.allow_unverified)
            may_engage = ok and guard.may_engage()
        self.faults = faults

        # state machine: staying engaged needs `ok`; (re-)engaging needs `may_engage` for
        # reengage_cycles consecutive cycles (inside the safe set with the hysteresis)
        if self.state is _ACTIVE:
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

        engaged = self.state is _ACTIVE
        if self.target_law is not None:
            # under the guard's override the law sees the fallback's target and must abort on it
            self.target = self.target_law(cs, now, gstate, engaged, self.target)
        if engaged:
            # the driver's set speed caps the command (None: the vehicle has none); only lowering,
            # so the certificate's FS action still covers it (the limiter's docstring says why)
            cmd = self.limiter.engaged(self.target, dt, cs.set_speed)
            self.stats.engaged_cycles += 1
        else:
            cmd = self.limiter.disengaged(dt)
            guard.known = False     # the driver drives: the certified rule did not hold this cycle
        self.last = cc = CarControl(cmd, ego_accel(cmd, self.ego_speed, self.vehicle), engaged, self.region,
                                    gstate, self.state, faults | self._latched, self.inhibit, guard.value,
                                    guard.table_id)
        return cc

    def _inhibit_reason(self, faults: int, gstate: int, may_engage: bool) -> Inhibit:
        if self.state is _ACTIVE:
            return Inhibit.NONE
        if faults & _INPUT_FAULTS:
            return Inhibit.INPUTS
        if may_engage:
            return Inhibit.SETTLING
        if gstate is _UNVERIFIED:
            return Inhibit.UNVERIFIED if self.guard.has_table else Inhibit.NO_TABLE
        return Inhibit.OUTSIDE_SAFE_SET

    def _transition(self, new: EcuState) -> None:
        self.stats.transitions[(self.state.name, new.name)] += 1
        self.state = new

    # ------------------------------------------------------------ report
    def report(self) -> CarControl:
        """The last cycle's CarControl with every latched fault up to now (for the status frame)."""
        last = self.last
        faults = self.faults | self._latched
        if faults == last.faults and last.state is self.state and last.inhibit is self.inhibit:
            return last
        return CarControl(last.speed_cmd, last.accel_cmd, last.engaged, last.region, last.guard_state,
                          self.state, faults, self.inhibit, last.guard_value, last.table_id)

    def clear_latched(self) -> None:
        """The status carrying the latched bits went out: start a new window."""
        self._latched = 0

    @property
    def engaged(self) -> bool:
        return self.state is _ACTIVE

    def shutdown(self, now: float | None = None) -> CarControl:
        """Enter SHUTDOWN: the final, disengaged command (the speed command ramped one cycle)."""
        if self.state is not _SHUTDOWN:
            dt = self.cmd_period
            if now is not None and self._last_step is not None and now >= self._last_step:
                dt = now - self._last_step
            cmd = self.limiter.disengaged(dt)
            self._transition(_SHUTDOWN)
            self.inhibit = Inhibit.SHUTDOWN
            last = self.last
            self.last = CarControl(cmd, ego_accel(cmd, self.ego_speed, self.vehicle), False, self.region,
                                   last.guard_state, self.state, self.faults | self._latched, self.inhibit,
                                   self.guard.value, self.guard.table_id)
            if now is not None:
                self._last_step = now
        return self.report()
