"""The ego's actuator: its actual acceleration as a state behind the interface's request.

A car does not take an acceleration request the instant it is sent: the powertrain and the
brakes build it up, after a dead time. The model is a first-order lag behind a pure delay,

    a' = (a_req(t - theta) - a) / tau_a,      tau_a in [tau_lo, tau_hi],  theta in [0, theta_max],

with ``a_req`` what the interface requests: the fs_ecu vehicle's velocity law
``clip((v_cmd - v)/tau, u_min, u_max)`` on the measured speed (:func:`fs_ecu.model.vehicle.ego_accel`),
the RAV4's ACCEL_CMD (that law, rise-limited by :func:`rise_limited_request`, held for the
ACC_CONTROL period). ``tau_a = theta = 0`` is the model without an actuator: ``a = a_req``.

Bounds: ``a`` stays in the vehicle's ``[u_min, u_max]`` with no extra keys. Every request is
clipped to it (the velocity law clips, and so does ACCEL_CMD), and over a step the lag's
``a_next = a_req + (a - a_req) e^(-dt/tau_a)`` is a convex combination of two points of the
interval. At standstill a negative actual acceleration is 0 (:func:`hold_at_standstill`: the
car is held, it does not roll back), so the filter restarts from 0 when the request turns
positive: the quickest pull-away, the follower's worst case.

The functions here are plain scalar arithmetic (``math`` only, no Python objects), so they run on
floats, on numpy arrays of ``a`` and ``a_req`` (``tau_a`` and ``dt`` scalars), and compile with
``numba.njit`` as they are. :class:`ActuatorState` and :class:`DelayLine` are the stepping
objects a simulated plant keeps (the HIL's); the profile's interval is :class:`ActuatorParams`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Mapping

__all__ = ["ActuatorParams", "ActuatorState", "DelayLine", "INSTANT", "actuator_factors", "step_actuator",
           "advance_actuator", "hold_at_standstill", "rise_limited_request", "delay_steps"]

# Beyond these a value is a typo, not a car (s).
TAU_MAX_S = 10.0
DEAD_TIME_MAX_S = 2.0
_KEYS = ("tau_lo", "tau_hi", "dead_time_max")


def _error(reason: str, key: str) -> Exception:
    # ParameterError lives in fs_ecu.model.controller, which imports the vehicle model; importing it
    # lazily keeps this module a leaf the solver and the HIL can import on their own
    from fs_ecu.model.controller import ParameterError
    return ParameterError(reason, key=key)


@dataclass(frozen=True)
class ActuatorParams:
    """The actuator a claim covers: any lag tau_a in [tau_lo, tau_hi] s, any dead time in [0, dead_time_max] s.

    The profile's ``vehicle.actuator`` block. A table records the interval it was built for and
    the guard refuses one whose interval does not :meth:`cover` the running profile's; a table
    without the record (the 3-D tables) is :data:`INSTANT`, ``[0, 0]`` with no dead time.
    """

    tau_lo: float = 0.0
    tau_hi: float = 0.0
    dead_time_max: float = 0.0
    where: str = field(default="vehicle.actuator", compare=False, repr=False)

    def __post_init__(self) -> None:
        w = self.where
        for key in _KEYS:
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise _error(f"{w}.{key} must be a finite number of seconds, got {val!r}", f"{w}.{key}")
            limit = DEAD_TIME_MAX_S if key == "dead_time_max" else TAU_MAX_S
            if not 0.0 <= val <= limit:
                raise _error(f"{w}.{key} must be >= 0 and <= {limit:g} s, got {val!r}", f"{w}.{key}")
            object.__setattr__(self, key, float(val))
        if self.tau_lo > self.tau_hi:
            raise _error(f"{w}: tau_lo = {self.tau_lo:g} s is above tau_hi = {self.tau_hi:g} s "
                         "(the lag interval [tau_lo, tau_hi] is empty)", f"{w}.tau_lo")

    @property
    def instant(self) -> bool:
        """No lag and no dead time: the model without an actuator (a = a_req)."""
        return self.tau_hi == 0.0 and self.dead_time_max == 0.0

    def covers(self, other: "ActuatorParams") -> bool:
        """Every actuator `other` allows, this one allows too (interval containment, dead time bound)."""
        return (self.tau_lo <= other.tau_lo and other.tau_hi <= self.tau_hi
                and other.dead_time_max <= self.dead_time_max)

    def describe(self) -> str:
        return f"tau_a in [{self.tau_lo:g}, {self.tau_hi:g}] s, dead time <= {self.dead_time_max:g} s"

    def to_meta(self) -> dict[str, float]:
        return {"tau_lo": self.tau_lo, "tau_hi": self.tau_hi, "dead_time_max": self.dead_time_max}

    @classmethod
    def from_mapping(cls, block: Any, where: str = "vehicle.actuator") -> "ActuatorParams":
        if not isinstance(block, Mapping):
            raise _error(f"{where} must be a mapping of {list(_KEYS)}, got {type(block).__name__}", where)
        extra = sorted(str(k) for k in set(block) - set(_KEYS))
        if extra:
            raise _error(f"{where}: unknown key(s) {extra}; known: {list(_KEYS)}", f"{where}.{extra[0]}")
        missing = [k for k in _KEYS if k not in block]
        if missing:
            raise _error(f"{where}: missing key(s) {missing} (an actuator block states its whole interval)",
                         f"{where}.{missing[0]}")
        return cls(block["tau_lo"], block["tau_hi"], block["dead_time_max"], where=where)


#: the model without an actuator: what a table without an actuator record was built for
INSTANT = ActuatorParams()


# --------------------------------------------------------------------------- the flow, one step
def actuator_factors(tau_a: float, dt: float) -> tuple[float, float]:
    """(decay, gain) of the lag over a step dt with the request held: e^(-dt/tau_a) and the mean
    acceleration's weight (tau_a/dt)(1 - e^(-dt/tau_a)); (0, 0) for tau_a = 0 (no lag)."""
    if tau_a <= 0.0:
        return 0.0, 0.0
    x = dt / tau_a
    return math.exp(-x), -math.expm1(-x) / x


def advance_actuator(a: Any, a_req: Any, decay: float, gain: float) -> tuple[Any, Any]:
    """(a at the step's end, mean a over the step) for precomputed :func:`actuator_factors`.

    Exact for a request held over the step: a(s) = a_req + (a - a_req) e^(-s/tau_a), and the
    mean is what moves the speed, v_next = v + mean * dt (before the clamp at 0).
    """
    d = a - a_req
    return a_req + d * decay, a_req + d * gain


def step_actuator(a: Any, a_req_delayed: Any, tau_a: float, dt: float) -> tuple[Any, Any]:
    """One step of the lag: (a at the step's end, mean a over the step), the request held.

    ``a_req_delayed`` is the request as the actuator sees it, dead time already applied
    (:class:`DelayLine`). tau_a = 0 gives (a_req, a_req) exactly: the model without an actuator.
    """
    if tau_a <= 0.0:
        return a_req_delayed, a_req_delayed
    x = dt / tau_a     # self-contained (no call to the helpers above): numba.njit compiles it on its own
    d = a - a_req_delayed
    return a_req_delayed + d * math.exp(-x), a_req_delayed + d * (-math.expm1(-x) / x)


def hold_at_standstill(a: float, v: float) -> float:
    """A stopped car is held: its actual acceleration is not below 0 (it does not roll back)."""
    return 0.0 if (v <= 0.0 and a < 0.0) else a


def rise_limited_request(req: float, prev: float, u_min: float, u_max: float, rise_step: float) -> float:
    """The RAV4's ACCEL_CMD arithmetic: `req` clipped to [u_min, u_max], its rise above the last
    ACCEL_CMD `prev` limited to `rise_step` (= jerk limit * period); falls pass unlimited.
    The interface (fs_ecu.ecu's ToyotaAccel) gates it, clamps to panda's limits and rounds it to
    ACCEL_CMD's 0.001 m/s^2 step; the car holds it until the next ACC_CONTROL."""
    a = req if req > u_min else u_min
    if a > u_max:
        a = u_max
    rise = prev + rise_step
    return rise if a > rise else a


# --------------------------------------------------------------------------- the dead time
def delay_steps(dead_time: float, dt: float) -> int:
    """The dead time as a whole number of steps of dt (a ValueError if it is not one)."""
    if not (math.isfinite(dead_time) and dead_time >= 0.0):
        raise ValueError(f"dead time must be a finite number >= 0 s, got {dead_time!r}")
    n = round(dead_time / dt)
    if abs(n * dt - dead_time) > 1e-9 * max(1.0, dead_time):
        raise ValueError(f"dead time {dead_time:g} s is not a whole number of {dt:g} s steps")
    return int(n)


class DelayLine:
    """A pure delay of n steps: :meth:`push` gives back what was pushed n pushes ago (`fill` before)."""

    __slots__ = ("n", "_buf")

    def __init__(self, n: int, fill: float = 0.0) -> None:
        if n < 0:
            raise ValueError(f"a delay line needs n >= 0 steps, got {n}")
        self.n = n
        self._buf: deque[float] = deque([fill] * n)

    def push(self, x: float) -> float:
        if not self.n:
            return x
        buf = self._buf
        buf.append(x)
        return buf.popleft()


class ActuatorState:
    """One car's actuator while it is simulated: its lag tau_a, its dead time, the step dt.

    :meth:`step` takes this step's request and returns the mean actual acceleration over the step
    (what moves the speed); :attr:`a` is the actual acceleration at the step's end.
    """

    __slots__ = ("tau_a", "dead_time", "dt", "a", "line", "_decay", "_gain", "_instant")

    def __init__(self, tau_a: float, dead_time: float, dt: float, a: float = 0.0) -> None:
        if not (math.isfinite(tau_a) and tau_a >= 0.0):
            raise ValueError(f"actuator lag must be a finite number >= 0 s, got {tau_a!r}")
        self.tau_a, self.dead_time, self.dt, self.a = float(tau_a), float(dead_time), float(dt), float(a)
        self.line = DelayLine(delay_steps(dead_time, dt), fill=float(a))
        self._decay, self._gain = actuator_factors(self.tau_a, self.dt)
        self._instant = self.tau_a <= 0.0

    def step(self, a_req: float) -> float:
        """Advance one dt with `a_req` requested now; the mean actual acceleration over the step."""
        seen = self.line.push(a_req)
        if self._instant:
            self.a = seen
            return seen
        self.a, mean = advance_actuator(self.a, seen, self._decay, self._gain)
        return mean

    def bypass(self, a: float) -> None:
        """The car moved with `a` without the interface (the driver's pedals): the state follows it and
        the delay line holds it, so a hand-over starts from what the car was doing."""
        self.line.push(a)
        self.a = a

    def settle(self, v: float) -> None:
        """The standstill rule after a step that ended at speed `v`."""
        self.a = hold_at_standstill(self.a, v)
