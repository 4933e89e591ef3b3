"""Vehicle model shared by the ECU, the offline solver and the HIL plant.

Ego: first-order speed lag (paper eq. (7)) with acceleration saturation,

    a = clip((v_cmd - v_ego) / tau, u_min, u_max),   speed never below 0.

Lead: its acceleration d is the adversary's (or the recording's).

Two variants:

* ``corrected`` (default): the lead speed is clamped at 0 (a stopped lead
  cannot reverse) and the ego may pull away from standstill.
* ``literal``: the paper's lambda factors, lambda(y) = 1 if y > 0 else 0,
  multiply the accelerations: d * lambda(v_lead) and u * lambda(v_ego). On a
  grid this leaves states with v_lead < 0 driving backwards for ever, and a
  stopped ego can never move again. Kept for reproducing the paper.

Defaults come from the study's own reachability code: tau = 0.1 s,
u in [-5.3, 3.5] m/s^2, d in [-3.5, 3.5] m/s^2.

Actuator: the velocity law above is what the interface *requests*; with a ``vehicle.actuator``
block the car's actual acceleration follows it through a lag and a dead time
(:mod:`fs_ecu.model.actuator`). Without the block (or with tau_a = theta = 0) a is the request:
the model above, bit for bit. The block is not part of :meth:`VehicleParams.to_meta` (the hashed
closed loop): a table records its actuator interval apart and the guard checks that it covers the
profile's, so a table built for a wider interval serves a narrower one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Mapping

import numpy as np

from fs_ecu.model.actuator import INSTANT, ActuatorParams
from fs_ecu.model.controller import ParameterError

__all__ = ["VehicleParams", "DisturbanceParams", "ego_accel", "lead_accel", "lead_speed", "integrate_speed"]

Model = Literal["corrected", "literal"]


@dataclass(frozen=True)
class VehicleParams:
    model: Model = "corrected"
    tau: float = 0.1
    u_min: float = -5.3
    u_max: float = 3.5
    #: the car's actuator (vehicle.actuator); None: a follows the request at once (tau_a = theta = 0)
    actuator: ActuatorParams | None = None

    def __post_init__(self) -> None:
        if self.actuator is not None and not isinstance(self.actuator, ActuatorParams):
            object.__setattr__(self, "actuator", ActuatorParams.from_mapping(self.actuator))
        if self.model not in ("corrected", "literal"):
            raise ParameterError(f"vehicle.model must be 'corrected' or 'literal', got {self.model!r}", key="vehicle.model")
        for key in ("tau", "u_min", "u_max"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ParameterError(f"vehicle.{key} must be a finite number, got {val!r}", key=f"vehicle.{key}")
            object.__setattr__(self, key, float(val))
        # Upper bounds: beyond them a value is a typo, not a vehicle (tau in s, u in m/s^2).
        if not 0 < self.tau <= 10.0:
            raise ParameterError(f"vehicle.tau must be > 0 and <= 10 s, got {self.tau}", key="vehicle.tau")
        if not -20.0 <= self.u_min < 0:
            raise ParameterError(f"vehicle.u_min must be in [-20, 0) m/s^2, got {self.u_min}", key="vehicle.u_min")
        if not 0 < self.u_max <= 20.0:
            raise ParameterError(f"vehicle.u_max must be in (0, 20] m/s^2, got {self.u_max}", key="vehicle.u_max")

    @property
    def actuator_interval(self) -> ActuatorParams:
        """The actuator this vehicle's claims must cover (:data:`INSTANT` without a block)."""
        return INSTANT if self.actuator is None else self.actuator

    def to_meta(self) -> dict[str, Any]:
        """The hashed vehicle block: the velocity law, not the actuator (recorded apart, see the module doc)."""
        return {"model": self.model, "tau": self.tau, "u_min": self.u_min, "u_max": self.u_max}

    @classmethod
    def from_mapping(cls, block: Mapping[str, Any], where: str = "vehicle") -> "VehicleParams":
        if not isinstance(block, Mapping):
            raise ParameterError(f"{where} must be a mapping", key=f"{where}")
        extra = set(block) - {"model", "tau", "u_min", "u_max", "actuator"}
        if extra:
            raise ParameterError(f"{where}: unknown key(s) {sorted(extra)}", key=f"{where}")
        kwargs = dict(block)
        if "actuator" in kwargs:
            kwargs["actuator"] = ActuatorParams.from_mapping(kwargs["actuator"], where=f"{where}.actuator")
        return cls(**kwargs)


@dataclass(frozen=True)
class DisturbanceParams:
    """Bounds on the lead vehicle's acceleration (m/s^2)."""

    d_min: float = -3.5
    d_max: float = 3.5

    def __post_init__(self) -> None:
        for key in ("d_min", "d_max"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ParameterError(f"disturbance.{key} must be a finite number, got {val!r}", key=f"disturbance.{key}")
            object.__setattr__(self, key, float(val))
        if not (-20.0 <= self.d_min <= 0 <= self.d_max <= 20.0) or self.d_min == self.d_max:
            raise ParameterError(f"disturbance: need -20 <= d_min <= 0 <= d_max <= 20 m/s^2, d_min < d_max, got [{self.d_min}, {self.d_max}]", key="disturbance")

    def to_meta(self) -> dict[str, Any]:
        return {"d_min": self.d_min, "d_max": self.d_max}

    @classmethod
    def from_mapping(cls, block: Mapping[str, Any], where: str = "disturbance") -> "DisturbanceParams":
        if not isinstance(block, Mapping):
            raise ParameterError(f"{where} must be a mapping", key=f"{where}")
        extra = set(block) - {"d_min", "d_max"}
        if extra:
            raise ParameterError(f"{where}: unknown key(s) {sorted(extra)}", key=f"{where}")
        return cls(**dict(block))


def ego_accel(v_cmd: Any, v_ego: Any, p: VehicleParams) -> Any:
    """Ego acceleration (m/s^2) for a speed command; floats or arrays."""
    if type(v_cmd) is float and type(v_ego) is float:
        a = (v_cmd - v_ego) / p.tau
        a = p.u_min if a < p.u_min else (p.u_max if a > p.u_max else a)
        if v_ego <= 0.0:
            if p.model == "literal":
                return 0.0
            return a if a > 0.0 else 0.0
        return a
    v_ego = np.asarray(v_ego, dtype=float)
    a = np.clip((np.asarray(v_cmd, dtype=float) - v_ego) / p.tau, p.u_min, p.u_max)
    stopped = v_ego <= 0.0
    if p.model == "literal":
        return np.where(stopped, 0.0, a)
    return np.where(stopped, np.maximum(a, 0.0), a)


def lead_accel(d: Any, v_lead: Any, model: Model = "corrected") -> Any:
    """Lead acceleration actually applied for an adversary choice d.

    corrected: a stopped lead (v_lead <= 0) cannot decelerate further.
    literal:   lambda(v_lead) * d, so a stopped lead stays stopped.
    """
    if type(d) is float and type(v_lead) is float:
        if v_lead > 0.0:
            return d
        if model == "literal":
            return 0.0
        return d if d > 0.0 else 0.0
    d = np.asarray(d, dtype=float)
    v_lead = np.asarray(v_lead, dtype=float)
    moving = v_lead > 0.0
    if model == "literal":
        return np.where(moving, d, 0.0)
    return np.where(moving, d, np.maximum(d, 0.0))


def lead_speed(v_lead: Any, model: Model = "corrected") -> Any:
    """Lead speed that moves the gap: clamped at 0 in the corrected model."""
    if model == "literal":
        return v_lead
    if type(v_lead) is float:
        return v_lead if v_lead > 0.0 else 0.0
    return np.maximum(v_lead, 0.0)


def integrate_speed(v: float, a: float, dt: float) -> float:
    """One explicit step of a speed, never below 0 (the plant's and simulations' rule)."""
    v_next = v + a * dt
    return v_next if v_next > 0.0 else 0.0
