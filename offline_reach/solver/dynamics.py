"""Dynamics of z = (gap, rel_speed, ego_speed) sampled on the grid.

    gap'  = lead_speed(v_lead) - v_ego             v_lead = ego + rel
    rel'  = lead_accel(d, v_lead) - a
    ego'  = a

The lead's d in [d_min, d_max] is the adversary (minimises V). The ego's
acceleration a is either

* ``closed_loop``: a(z) = ego_accel(controller_command(z), ego) -- the
  fs_ecu controller and vehicle model, evaluated once on the whole grid
  (a does not depend on V), or
* ``both_brake``: a free control u in [u_min, u_max] that maximises V (with the
  vehicle model's standstill rule: a stopped ego cannot brake further).

Both are stored in one control/disturbance-affine form, :class:`GridDynamics`:
per grid point the interval [lead_lo, lead_hi] of lead accelerations actually
applied and the interval [ego_lo, ego_hi] of ego accelerations (a point
interval in closed loop). Every model detail (lead speed clamp, lambda factors
of the literal model, saturation) comes from fs_ecu.model.vehicle /
fs_ecu.model.controller.

The solver takes any :class:`Dynamics`: an object whose ``on_grid(grid)``
gives that form on the grid (the solver samples it once per solve; f does not
depend on V). :class:`ClosedLoopDynamics` and :class:`BothBrakeDynamics` are
the two of this project; a GridDynamics built by hand is one too. The form is
the one the fused kernels evaluate, so a model outside it (a state other than
(gap, rel_speed, ego_speed), a Hamiltonian not of this interval shape) needs
its own Hamiltonian, which is out of scope here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import ControllerParams
from fs_ecu.model.vehicle import ego_accel, lead_accel, lead_speed

from offline_reach.law import command_array
from offline_reach.solver.grid import Grid

__all__ = ["Dynamics", "GridDynamics", "ClosedLoopDynamics", "BothBrakeDynamics", "closed_loop_dynamics",
           "both_brake_dynamics"]


class Dynamics(Protocol):
    """What the solver needs of a model: its interval form sampled on a grid."""

    def on_grid(self, grid: Grid) -> "GridDynamics": ...


@dataclass(frozen=True)
class GridDynamics:
    """Per-point rates and control/disturbance intervals; arrays are C-contiguous float64.

    The lead's acceleration (the adversary, minimising) lies in [lead_lo, lead_hi], the ego's
    (the control, maximising; a point in closed loop) in [ego_lo, ego_hi]:
    gap' = gap_rate, rel' = lead - ego, ego' = ego.
    """

    gap_rate: np.ndarray   # (n_rel, n_ego): lead_speed(v_lead) - v_ego
    lead_lo: np.ndarray    # (n_rel, n_ego): lead_accel(d_min, v_lead)
    lead_hi: np.ndarray    # (n_rel, n_ego): lead_accel(d_max, v_lead)
    ego_lo: np.ndarray     # (n_gap, n_rel, n_ego)
    ego_hi: np.ndarray     # (n_gap, n_rel, n_ego)
    gap_scale: np.ndarray  # (n_gap,): 1 / (d gap / d xi), the graded-axis factor on the gap rate (ones if uniform)

    def xi_rate(self) -> np.ndarray:
        """Rate of the computational gap coordinate, 3-D: gap_rate / gap'(xi)."""
        return self.gap_rate[None, :, :] * self.gap_scale[:, None, None]

    def partial_max_magnitudes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """max over controls/disturbances of |f_i| at each point (the Lax-Friedrichs alphas), 3-D.

        The gap entry is in the computational coordinate (divided by gap'(xi)).
        """
        shape = self.ego_lo.shape
        a0 = np.broadcast_to(np.abs(self.xi_rate()), shape)
        a1 = np.maximum(np.abs(self.lead_hi - self.ego_lo), np.abs(self.lead_lo - self.ego_hi))
        a2 = np.maximum(np.abs(self.ego_lo), np.abs(self.ego_hi))
        return a0, a1, a2

    def on_grid(self, grid: Grid) -> "GridDynamics":
        """Already sampled: itself, once its arrays are checked against `grid`'s shape."""
        n_gap, n_rel, n_ego = grid.shape
        want = {"gap_rate": (n_rel, n_ego), "lead_lo": (n_rel, n_ego), "lead_hi": (n_rel, n_ego),
                "ego_lo": grid.shape, "ego_hi": grid.shape, "gap_scale": (n_gap,)}
        for name, shape in want.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"GridDynamics.{name} has shape {np.shape(getattr(self, name))}, "
                                 f"the grid needs {shape}")
        return self


def _gap_scale(grid: Grid) -> np.ndarray:
    return np.ascontiguousarray(1.0 / grid.gap_metric, dtype=np.float64)


def _lead_terms(cfg: EcuConfig, grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    gap_rate, lo, hi = _lead_terms(cfg, grid)
    g, r, e = grid.mesh()
    v_cmd, _region = command_array(g, r, e, controller)   # the model's law, compiled (offline_reach.law)
    a = np.ascontiguousarray(ego_accel(v_cmd, e, cfg.vehicle), dtype=np.float64)
    return GridDynamics(gap_rate, lo, hi, a, a, _gap_scale(grid))


def both_brake_dynamics(cfg: EcuConfig, grid: Grid) -> GridDynamics:
    """Free ego control u in [u_min, u_max] (maximising); standstill rule of the vehicle model."""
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
