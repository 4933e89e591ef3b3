"""openpilot's longitudinal maneuvers as data, and the program that drives them through the core.

The maneuver set is openpilot's ``tools/longitudinal_maneuvers`` (come to stop, start from stop,
creep, brake and gas steps from 20 mph), each repeated. :class:`ManeuverProgram` is a target law of
:class:`fs_ecu.ecu.controls.Controls`: it replaces only the FollowerStopper's speed target; the
guard, the limiter and the vehicle's own rules (panda's on the RAV4, the profile's u_min/u_max)
still apply to what it asks for. Why a speed target: every vehicle's velocity law turns a speed
command into an acceleration request, a = (v_cmd - v)/tau; commanding v_cmd = v + tau * a makes it
request the maneuver's a, so the RAV4's ACCEL_CMD and our DBC's SPEED_CMD both carry it.

Per run (one repeat of one maneuver) the program first brings the car to the maneuver's initial
speed (a proportional law, at most ``reach_accel``), holds it for ``hold_s`` (a = 0; at standstill
a small brake request, which holds the car), then plays the actions. It acts only while the core
is engaged (on the RAV4: the driver engaged cruise); it aborts, once and for good, on gas, brake,
cruise off, a stale or invalid input, the core leaving ACTIVE, or a guard state other than
NOMINAL / NO_LEAD (a lead closer than the guard allows). After an abort, or when every run is done,
the target is the FollowerStopper's again (what ``fs-ecu run`` does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarState

__all__ = ["MANEUVERS", "MPH", "Action", "Maneuver", "ManeuverProgram", "ProgramRun", "maneuver_set"]

MPH = 0.44704      # m/s per mph


@dataclass(frozen=True)
class Action:
    accel: float       # m/s^2, requested for the whole action
    duration: float    # s


@dataclass(frozen=True)
class Maneuver:
    name: str                      # a slug: file names in the report
    description: str
    initial_speed: float           # m/s
    actions: tuple[Action, ...]
    repeat: int = 3

    @property
    def duration(self) -> float:
        return sum(a.duration for a in self.actions)


_20MPH = 20.0 * MPH
#: openpilot's set, each three times
MANEUVERS: tuple[Maneuver, ...] = (
    Maneuver("come_to_stop", "come to stop at -0.5 m/s^2", 5.0, (Action(-0.5, 12.0),)),
    Maneuver("start_from_stop", "start from stop at +1.5 m/s^2", 0.0, (Action(1.5, 6.0),)),
    Maneuver("creep", "creep: +1 / -1 m/s^2 near standstill", 0.0, (Action(1.0, 3.0), Action(-1.0, 3.0)) * 2),
    Maneuver("brake_step_1", "brake step -1 m/s^2 from 20 mph", _20MPH, (Action(-1.0, 3.0),)),
    Maneuver("brake_step_4", "brake step -4 m/s^2 from 20 mph", _20MPH, (Action(-4.0, 3.0),)),
    Maneuver("gas_step_1", "gas step +1 m/s^2 from 20 mph", _20MPH, (Action(1.0, 3.0),)),
    Maneuver("gas_step_4", "gas step +4 m/s^2 from 20 mph", _20MPH, (Action(4.0, 3.0),)),
)


def maneuver_set(names: list[str] | None = None, repeat: int | None = None) -> tuple[Maneuver, ...]:
    """The named maneuvers (all by default), optionally with another repeat count (ValueError on a bad name)."""
    by_name = {m.name: m for m in MANEUVERS}
    if names:
        bad = [n for n in names if n not in by_name]
        if bad:
            raise ValueError(f"unknown maneuver(s) {bad}; known: {list(by_name)}")
    chosen = [by_name[n] for n in names] if names else list(MANEUVERS)
    if repeat is not None:
        if repeat < 1:
            raise ValueError(f"repeat must be >= 1, got {repeat}")
        chosen = [Maneuver(m.name, m.description, m.initial_speed, m.actions, repeat) for m in chosen]
    return tuple(chosen)


@dataclass
class ProgramRun:
    """One repeat of one maneuver as it happened (times on the core's clock)."""

    maneuver: str
    repeat: int
    t_start: float             # the first action began
    t_end: float | None = None


_ACTING = frozenset((GuardState.NOMINAL, GuardState.NO_LEAD))


@dataclass
class ManeuverProgram:
    """The target law (see the module doc); call it once per cycle."""

    tau: float                                  # s, the vehicle's velocity law (the profile's vehicle.tau)
    maneuvers: tuple[Maneuver, ...] = MANEUVERS
    hold_s: float = 1.5                         # s at the initial speed before the actions
    reach_accel: float = 1.0                    # m/s^2, at most, getting to the initial speed
    reach_gain: float = 0.5                     # 1/s, of that proportional law
    speed_tol: float = 0.25                     # m/s, "at the initial speed"
    say: Callable[[str], None] | None = None    # where the one-line abort / progress messages go
    runs: list[ProgramRun] = field(default_factory=list)
    aborted: str | None = None
    done: bool = False
    started: bool = False

    def __post_init__(self) -> None:
        self._queue = [(m, r) for m in self.maneuvers for r in range(m.repeat)]
        self._phase = "reach"
        self._since = 0.0           # time the current phase (hold / actions) began
        self._accel = 0.0           # the last request (m/s^2)

    @property
    def finished(self) -> bool:
        return self.done or self.aborted is not None

    @property
    def accel_request(self) -> float:
        return self._accel

    def _abort(self, now: float, why: str) -> None:
        self.aborted = why
        if self.runs and self.runs[-1].t_end is None:
            self.runs.pop()           # an interrupted run is not a measurement
        if self.say is not None:
            self.say(f"maneuvers aborted at t={now:.2f} s: {why}")

    def _check(self, cs: CarState, guard_state: GuardState, engaged: bool) -> str | None:
        if cs.gas_pressed:
            return "gas pressed"
        if cs.brake_pressed:
            return "brake pressed"
        if cs.cruise_enabled is False:
            return "cruise off"
        if not (cs.ego_fresh and cs.radar_fresh):
            return "stale input (" + ", ".join(n for n, ok in (("ego", cs.ego_fresh), ("radar", cs.radar_fresh))
                                               if not ok) + ")"
        if not (cs.ego_valid and cs.radar_valid):
            return "invalid input"
        if guard_state not in _ACTING:
            return f"guard {guard_state.name}: a lead closer than the guard allows"
        if not engaged:
            return "the ECU left ACTIVE"
        return None

    def __call__(self, cs: CarState, now: float, guard_state: GuardState, engaged: bool, default: float) -> float:
        """The speed target of this cycle; `default` is the FollowerStopper's (or the guard's fallback's)."""
        if self.finished:
            return default
        if not self.started:
            # wait for the driver (cruise engaged, the core ACTIVE) with usable inputs; act only then
            if not (engaged and cs.cruise_enabled is not False and cs.ego_fresh and cs.radar_fresh
                    and guard_state in _ACTING):
                return default
            self.started = True
            if self.say is not None:
                self.say(f"maneuvers started at t={now:.2f} s ({len(self._queue)} runs)")
        why = self._check(cs, guard_state, engaged)
        if why is not None:
            self._abort(now, why)
            return default
        a = self._accel_at(cs.ego_speed, now)
        if a is None:
            return default
        self._accel = a
        target = cs.ego_speed + self.tau * a
        return max(0.0, target)

    def _accel_at(self, v: float, now: float) -> float | None:
        while True:
            if not self._queue:
                self.done = True
                if self.say is not None:
                    self.say(f"maneuvers done at t={now:.2f} s ({len(self.runs)} runs)")
                return None
            m, rep = self._queue[0]
            v0 = m.initial_speed
            if self._phase == "reach":
                err = v0 - v
                near = v <= 0.05 if v0 <= 0.0 else abs(err) <= self.speed_tol
                if near:
                    self._phase, self._since = "hold", now
                    continue
                a = self.reach_gain * err if v0 > 0.0 else -self.reach_accel
                return max(-self.reach_accel, min(self.reach_accel, a)) if v0 > 0.0 else a
            if self._phase == "hold":
                if now - self._since >= self.hold_s:
                    self._phase, self._since = "act", now
                    self.runs.append(ProgramRun(m.name, rep, now))
                    continue
                return -0.5 if v0 <= 0.0 else self.reach_gain * (v0 - v)
            t = now - self._since
            for act in m.actions:
                if t < act.duration:
                    return act.accel
                t -= act.duration
            self.runs[-1].t_end = now
            self._queue.pop(0)
            self._phase = "reach"
