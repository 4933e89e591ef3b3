"""Dynamics of z = (gap, rel_speed, ego_speed[, ego_accel]) sampled on the grid.

    gap'  = lead_speed(v_lead) - v_ego             v_lead = ego + rel
    rel'  = lead_accel(d, v_lead) - a
    ego'  = a

The lead's d in [d_min, d_max] is the adversary (minimises V). The ego's
acceleration a is either

* ``closed_loop``: a(z) = ego_accel(controller_command(z), ego) -- the
  fs_ecu controller and vehicle model, evaluated once on the whole grid
  (a does not depend on V), or
* ``both_brake``: a free control u in [u_min, u_max] that maximises V (with the
  vehicle model's standstill rule: a stopped ego cannot brake further), or
* ``actuator`` (4-D, :class:`ActuatorDynamics`): a is a state, the car's actual
  acceleration behind its actuator,

      a' = (a_req(t - theta) - a) / tau_a,   tau_a in [tau_lo, tau_hi],  theta in [0, dead_time_max],

  with a_req = ego_accel(controller_command(gap, rel, ego), ego) the request (the same
  fs_ecu functions as the 3-D closed loop). tau_a is the adversary's: for a fixed
  request x = a_req - a, x / tau_a is monotone in tau_a, so the worst tau_a is an end of
  the interval and a' lies in [min_ends, max_ends]. The dead time is covered as a
  disturbance on the request: a_req(t - theta) is within theta * |d a_req / dt| of
  a_req(t), with the rate taken along the flow from the grid (first order; see
  ``request_rate``), and clipped to [u_min, u_max] as every request is. The speed moves
  with a, except that a stopped car is held (a < 0 at ego = 0 does not move it).

All are stored in one control/disturbance-affine form, :class:`GridDynamics`:
per grid point the interval [lead_lo, lead_hi] of lead accelerations actually
applied, the interval [ego_lo, ego_hi] of ego accelerations (a point interval
in closed loop and in the 4-D model, where it is the actual acceleration), and,
for each axis past the third, the interval of that axis's rate, chosen by the
adversary (the 4-D model's a'). Every model detail (lead speed clamp, lambda
factors of the literal model, saturation) comes from fs_ecu.model.vehicle /
fs_ecu.model.controller.

The solver takes any :class:`Dynamics`: an object whose ``on_grid(grid)``
gives that form on the grid (the solver samples it once per solve; f does not
depend on V). The form is the one the fused kernels evaluate, so a model
outside it (another Hamiltonian shape) needs its own Hamiltonian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import ControllerParams
from fs_ecu.model.vehicle import ego_accel, lead_accel, lead_speed

from offline_reach.law import command_array
from offline_reach.solver.grid import Grid, GridSpec

__all__ = ["Dynamics", "GridDynamics", "ClosedLoopDynamics", "BothBrakeDynamics", "ActuatorDynamics",
           "ActuatorInterval", "closed_loop_dynamics", "both_brake_dynamics", "actuator_dynamics", "request_rate"]


class Dynamics(Protocol):
    """What the solver needs of a model: its interval form sampled on a grid."""

    def on_grid(self, grid: Grid) -> "GridDynamics": ...


@dataclass(frozen=True)
class GridDynamics:
    """Per-point rates and control/disturbance intervals; arrays are C-contiguous float64.

    The lead's acceleration (the adversary, minimising) lies in [lead_lo, lead_hi], the ego's
    (the control, maximising; a point in closed loop) in [ego_lo, ego_hi]:
    gap' = gap_rate, rel' = lead - ego, ego' = ego. Each axis past the third (the 4-D model's
    ego_accel) moves at a rate in [extra_lo[m], extra_hi[m]] chosen by the adversary.
    """

    gap_rate: np.ndarray   # grid.shape[1:]: lead_speed(v_lead) - v_ego
    lead_lo: np.ndarray    # grid.shape[1:]: lead_accel(d_min, v_lead)
    lead_hi: np.ndarray    # grid.shape[1:]: lead_accel(d_max, v_lead)
    ego_lo: np.ndarray     # grid.shape
    ego_hi: np.ndarray     # grid.shape
    gap_scale: np.ndarray  # (n_gap,): 1 / (d gap / d xi), the graded-axis factor on the gap rate (ones if uniform)
    extra_lo: np.ndarray | None = field(default=None)   # (ndim - 3, *grid.shape); None: no axis past the third
    extra_hi: np.ndarray | None = field(default=None)

    @property
    def ndim(self) -> int:
        return int(np.ndim(self.ego_lo))

    @property
    def extra_axes(self) -> int:
        return 0 if self.extra_lo is None else int(np.shape(self.extra_lo)[0])

    def xi_rate(self) -> np.ndarray:
        """Rate of the computational gap coordinate on the whole grid: gap_rate / gap'(xi)."""
        scale = self.gap_scale.reshape((-1,) + (1,) * (self.ndim - 1))
        return self.gap_rate[None] * scale

    def partial_max_magnitudes(self) -> tuple[np.ndarray, ...]:
        """max over controls/disturbances of |f_i| at each point (the Lax-Friedrichs alphas), per axis.

        The gap entry is in the computational coordinate (divided by gap'(xi)).
        """
        shape = self.ego_lo.shape
        a0 = np.broadcast_to(np.abs(self.xi_rate()), shape)
        a1 = np.maximum(np.abs(self.lead_hi - self.ego_lo), np.abs(self.lead_lo - self.ego_hi))
        a2 = np.maximum(np.abs(self.ego_lo), np.abs(self.ego_hi))
        extra = tuple(np.maximum(np.abs(lo), np.abs(hi)) for lo, hi in zip(self._extra(0), self._extra(1)))
        return (a0, a1, a2) + extra

    def _extra(self, side: int) -> tuple[np.ndarray, ...]:
        arr = self.extra_lo if side == 0 else self.extra_hi
        return () if arr is None else tuple(arr)

    def on_grid(self, grid: Grid) -> "GridDynamics":
        """Already sampled: itself, once its arrays are checked against `grid`'s shape."""
        lateral, n_extra = grid.shape[1:], grid.ndim - 3
        want: dict[str, tuple[int, ...] | None] = {
            "gap_rate": lateral, "lead_lo": lateral, "lead_hi": lateral, "ego_lo": grid.shape,
            "ego_hi": grid.shape, "gap_scale": (grid.shape[0],),
            "extra_lo": (n_extra, *grid.shape) if n_extra else None,
            "extra_hi": (n_extra, *grid.shape) if n_extra else None}
        for name, shape in want.items():
            got = getattr(self, name)
            if (None if got is None else np.shape(got)) != shape:
                raise ValueError(f"GridDynamics.{name} has shape {None if got is None else np.shape(got)}, "
                                 f"the grid {grid.shape} needs {shape}")
        return self


def _three_axes(grid: Grid, what: str) -> None:
    if grid.ndim != 3:
        raise ValueError(f"{what} is a 3-D model (gap, rel_speed, ego_speed); the grid has {grid.ndim} axes")


def _gap_scale(grid: Grid) -> np.ndarray:
    return np.ascontiguousarray(1.0 / grid.gap_metric, dtype=np.float64)


def _lead_terms(cfg: EcuConfig, grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gap_rate, lead_lo, lead_hi on (rel, ego); (rel, ego, a) on a 4-D grid (constant along a)."""
    if grid.ndim > 3:
        three = Grid.from_spec(GridSpec(grid.spec.lo[:3], grid.spec.hi[:3], grid.spec.n[:3], grid.spec.gap_grading))
        n_a = grid.shape[3]
        return tuple(np.ascontiguousarray(np.broadcast_to(x[..., None], (*x.shape, n_a)))  # type: ignore[return-value]  # tuple() of a generator over fixed arrays; mypy sees tuple[ndarray, ...]
                     for x in _lead_terms(cfg, three))
    rel, ego = np.meshgrid(grid.axes[1], grid.axes[2], indexing="ij")
    model = cfg.vehicle.model
    v_lead = ego + rel
    gap_rate = lead_speed(v_lead, model) - ego
    lo = lead_accel(np.full(v_lead.shape, cfg.disturbance.d_min), v_lead, model)
    hi = lead_accel(np.full(v_lead.shape, cfg.disturbance.d_max), v_lead, model)
    return (np.ascontiguousarray(gap_rate, dtype=np.float64), np.ascontiguousarray(lo, dtype=np.float64),
            np.ascontiguousarray(hi, dtype=np.float64))


def closed_loop_dynamics(cfg: EcuConfig, controller: ControllerParams, grid: Grid) -> GridDynamics:
    """Closed loop of `controller` (FollowerStopper or fallback) with the fs_ecu vehicle model."""
    _three_axes(grid, "the closed loop without an actuator")
    gap_rate, lo, hi = _lead_terms(cfg, grid)
    g, r, e = grid.mesh()
    v_cmd, _region = command_array(g, r, e, controller)   # the model's law, compiled (offline_reach.law)
    a = np.ascontiguousarray(ego_accel(v_cmd, e, cfg.vehicle), dtype=np.float64)
    return GridDynamics(gap_rate, lo, hi, a, a, _gap_scale(grid))


def both_brake_dynamics(cfg: EcuConfig, grid: Grid) -> GridDynamics:
    """Free ego control u in [u_min, u_max] (maximising); standstill rule of the vehicle model."""
    _three_axes(grid, "the both-brake game")
    gap_rate, lo, hi = _lead_terms(cfg, grid)
    veh = cfg.vehicle
    e = np.broadcast_to(grid.axes[2], grid.shape)
    stopped = e <= 0.0
    if veh.model == "literal":
        u_lo = np.where(stopped, 0.0, veh.u_min)
        u_hi = np.where(stopped, 0.0, veh.u_max)
    else:
        u_lo = np.where(stopped, 0.0, veh.u_min)
        u_hi = np.full(grid.shape, veh.u_max)
    return GridDynamics(gap_rate, lo, hi, np.ascontiguousarray(u_lo, dtype=np.float64),
                        np.ascontiguousarray(u_hi, dtype=np.float64), _gap_scale(grid))


@dataclass(frozen=True)
class ClosedLoopDynamics:
    """The closed loop of `controller` (the FollowerStopper or the guard's fallback) and the vehicle."""

    ecu: EcuConfig
    controller: ControllerParams

    def on_grid(self, grid: Grid) -> GridDynamics:
        return closed_loop_dynamics(self.ecu, self.controller, grid)


@dataclass(frozen=True)
class BothBrakeDynamics:
    """The both-brake game: free ego control against the lead (the accuracy reference)."""

    ecu: EcuConfig

    def on_grid(self, grid: Grid) -> GridDynamics:
        return both_brake_dynamics(self.ecu, grid)


# --------------------------------------------------------------------------- the 4-D model
@dataclass(frozen=True)
class ActuatorInterval:
    """The actuator a 4-D solve covers: any lag tau_a in [tau_lo, tau_hi] s, any dead time up to dead_time_max s.

    The keys of a profile's ``vehicle.actuator`` block; any object with these three attributes
    (fs_ecu's actuator parameters) can stand in for it.
    """

    tau_lo: float
    tau_hi: float
    dead_time_max: float = 0.0

    def __post_init__(self) -> None:
        for key in ("tau_lo", "tau_hi", "dead_time_max"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val < 0:
                raise ValueError(f"actuator.{key} must be a finite number of seconds >= 0, got {val!r}")
            object.__setattr__(self, key, float(val))
        if self.tau_lo > self.tau_hi:
            raise ValueError(f"actuator: tau_lo = {self.tau_lo:g} s is above tau_hi = {self.tau_hi:g} s")

    def to_meta(self) -> dict[str, float]:
        return {"tau_lo": self.tau_lo, "tau_hi": self.tau_hi, "dead_time_max": self.dead_time_max}

    @classmethod
    def of(cls, obj: Any) -> "ActuatorInterval":
        """From a mapping or any object with tau_lo, tau_hi, dead_time_max."""
        if isinstance(obj, Mapping):
            extra = sorted(set(obj) - {"tau_lo", "tau_hi", "dead_time_max"})
            if extra:
                raise ValueError(f"actuator: unknown key(s) {extra}; known: ['tau_lo', 'tau_hi', 'dead_time_max']")
            missing = [k for k in ("tau_lo", "tau_hi", "dead_time_max") if k not in obj]
            if missing:
                raise ValueError(f"actuator: missing key(s) {missing}")
            return cls(obj["tau_lo"], obj["tau_hi"], obj["dead_time_max"])
        return cls(obj.tau_lo, obj.tau_hi, obj.dead_time_max)


def request_rate(grid: Grid, a_req: np.ndarray, gap_rate: np.ndarray, lead_lo: np.ndarray, lead_hi: np.ndarray,
                 a_act: np.ndarray) -> np.ndarray:
    """|d a_req / dt| along the flow at each 4-D point, to first order.

    a_req is 3-D (gap, rel, ego); gap_rate and lead_* are over (rel, ego, accel), a_act over the 4-D grid.

    a_req depends on (gap, rel, ego); its partials come from the grid (central differences,
    one-sided at the faces, np.gradient on the physical axes) and the rates are the model's:
    gap' = gap_rate, rel' in [lead_lo, lead_hi] - a_act (its worst end), ego' = a_act. Across a
    controller switch the difference quotient is the jump over two cells, so the bound there is
    as large as the grid can show, not the jump's full size.
    """
    d_gap, d_rel, d_ego = (d[..., None] for d in np.gradient(a_req, *grid.axes[:3], edge_order=1))
    rel_rate = np.maximum(np.abs(lead_lo[None] - a_act), np.abs(lead_hi[None] - a_act))
    return np.abs(d_gap * gap_rate[None]) + np.abs(d_rel) * rel_rate + np.abs(d_ego * a_act)


def actuator_dynamics(cfg: EcuConfig, controller: ControllerParams, actuator: Any, grid: Grid) -> GridDynamics:
    """The 4-D closed loop: `controller`'s request through the actuator lag interval and dead time."""
    act = ActuatorInterval.of(actuator)
    if grid.ndim != 4:
        raise ValueError(f"the actuator model needs the 4-D grid (gap, rel_speed, ego_speed, ego_accel), "
                         f"got {grid.ndim} axes")
    if act.tau_lo <= 0.0:
        raise ValueError(f"the 4-D actuator model needs tau_lo > 0 s (a' = (a_req - a)/tau_a), got {act.tau_lo:g}; "
                         "an instant actuator is the 3-D model")
    veh = cfg.vehicle
    gap_rate, lead_lo, lead_hi = _lead_terms(cfg, grid)
    g, r, e = np.meshgrid(*grid.axes[:3], indexing="ij")
    v_cmd, _region = command_array(g, r, e, controller)   # the model's law, compiled
    a_req = np.asarray(ego_accel(v_cmd, e, veh), dtype=np.float64)            # the request, 3-D
    a = grid.axes[3][None, None, None, :]
    stopped = (grid.axes[2] <= 0.0)[None, None, :, None]
    # the acceleration that moves the car: a stopped car is held (literal model: it never moves)
    held = np.where(stopped, 0.0, a) if veh.model == "literal" else np.where(stopped & (a < 0.0), 0.0, a)
    a_act = np.ascontiguousarray(np.broadcast_to(held, grid.shape), dtype=np.float64)
    req = np.broadcast_to(a_req[..., None], grid.shape)
    if act.dead_time_max > 0.0:
        slack = act.dead_time_max * request_rate(grid, a_req, gap_rate, lead_lo, lead_hi, a_act)
        req_lo, req_hi = np.maximum(req - slack, veh.u_min), np.minimum(req + slack, veh.u_max)
    else:
        req_lo = req_hi = req
    lo_pull, hi_pull = req_lo - a, req_hi - a
    rate_lo = np.minimum(lo_pull / act.tau_lo, lo_pull / act.tau_hi)
    rate_hi = np.maximum(hi_pull / act.tau_lo, hi_pull / act.tau_hi)
    return GridDynamics(gap_rate, lead_lo, lead_hi, a_act, a_act, _gap_scale(grid),
                        np.ascontiguousarray(rate_lo[None], dtype=np.float64),
                        np.ascontiguousarray(rate_hi[None], dtype=np.float64))


@dataclass(frozen=True)
class ActuatorDynamics:
    """The 4-D closed loop of `controller` with the vehicle's actuator lag interval and dead time."""

    ecu: EcuConfig
    controller: ControllerParams
    actuator: ActuatorInterval

    def on_grid(self, grid: Grid) -> GridDynamics:
        return actuator_dynamics(self.ecu, self.controller, self.actuator, grid)
