"""The solve loop: backward reachable tube of the car-following game on a grid.

    V(z, 0) = l(z),   dV/dtau = min(0, H_LF(z, D-V, D+V)),   tau in [0, T]

stepped with the configured scheme (WENO5 + TVD-RK3 or first-order upwind +
Euler) at the adaptive CFL step, until tau = T or, when ``conv_tol`` is set,
until max |dV/dtau| < conv_tol (the tube has converged: V stops changing).
Boundaries: linear extrapolation into ghost cells (see grid.py).

The result is V(z) at tau = T (equivalently t = -T in the backward-time
convention), float64. :func:`to_table` wraps it as an fs_ecu SafetyTable.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Callable

import numpy as np

from fs_ecu.model.table import SafetyTable

from .derivatives import upwind1, weno5
from .dissipation import cfl_time_step, dissipation_coefficients
from .dynamics import GridDynamics, build_dynamics
from .grid import Grid, pad_extrapolate
from .hamiltonian import lax_friedrichs, tube_rate
from .reach_config import ReachConfig
from .time_integration import INTEGRATORS, Rate

__all__ = ["SolveResult", "solve", "to_table", "make_rate", "make_stepper", "target_values", "SOLVER_VERSION", "Progress"]

SOLVER_VERSION = "offline_reach-hj-0.1"

# progress(t, T, steps, max_rate) -> None
Progress = Callable[[float, float, int, float], None]


@dataclass
class SolveResult:
    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    value: np.ndarray        # float64, V(z) at tau = t_reached (t = -t_reached)
    t_reached: float
    converged: bool
    steps: int
    wall_s: float
    max_rate: float = float("nan")   # max |dV/dtau| over the last step (m/s)
    dt: float = float("nan")         # the CFL step used (s)

    @property
    def point_updates_per_s(self) -> float:
        """Grid-point updates (one per point per time step) per second of wall time."""
        return self.value.size * self.steps / self.wall_s if self.wall_s > 0 else float("nan")


def target_values(cfg: ReachConfig, grid: Grid) -> np.ndarray:
    """l(z) = criterion.target(gap, ego) on the grid (fs_ecu's criterion)."""
    g, _r, e = grid.mesh()
    return np.ascontiguousarray(cfg.ecu.criterion.target(g, e), dtype=np.float64)


def _numpy_rate(dyn: GridDynamics, grid: Grid, alpha: tuple, scheme: str) -> Rate:
    deriv = weno5 if scheme.startswith("weno5") else upwind1

    weights = grid.gap_ghost_weights()

    def rate(v: np.ndarray) -> np.ndarray:
        vp = pad_extrapolate(v, gap_weights=weights)
        left, right = zip(*(deriv(vp, ax, grid.spacing[ax]) for ax in range(3)))
        return tube_rate(lax_friedrichs(dyn, left, right, alpha))

    return rate


Stepper = Callable[[np.ndarray, float], np.ndarray]


def _numba_stepper(dyn: GridDynamics, grid: Grid, alpha: tuple, scheme: str, local: bool) -> Stepper:
    """Fused compiled stages in float32 (kernels.py); returns a fresh array per step."""
    from .kernels import pad_extrapolate_nb, padded_empty, stage_upwind1_nb, stage_weno5_nb

    f32 = np.float32
    vp = padded_empty(grid.shape, f32)
    v1 = np.empty(grid.shape, f32)
    v2 = np.empty(grid.shape, f32)
    inv_dx = np.array([1.0 / dx for dx in grid.spacing], dtype=f32)
    alpha_g = np.zeros(3, f32) if local else np.array([float(a) for a in alpha], dtype=f32)
    arrays = tuple(np.ascontiguousarray(a, dtype=f32) for a in
                   (dyn.gap_rate, dyn.lead_lo, dyn.lead_hi, dyn.ego_lo, dyn.ego_hi, dyn.gap_scale))
    args = (*arrays, alpha_g, inv_dx, f32(1.0 if local else 0.0))
    stage = stage_weno5_nb if scheme.startswith("weno5") else stage_upwind1_nb
    rk3 = scheme.endswith("rk3")
    w_lo, w_hi = grid.gap_ghost_weights()
    zero, one = f32(0.0), f32(1.0)
    c2a, c2b, c3a, c3b = f32(0.75), f32(0.25), f32(1.0 / 3.0), f32(2.0 / 3.0)

    def step(v: np.ndarray, dt: float) -> np.ndarray:
        v = np.ascontiguousarray(v, dtype=f32)
        h = f32(dt)
        out = np.empty(grid.shape, f32)
        pad_extrapolate_nb(v, vp, w_lo, w_hi)
        if not rk3:
            stage(vp, v, out, zero, one, h, *args)
            return out
        stage(vp, v, v1, zero, one, h, *args)
        pad_extrapolate_nb(v1, vp, w_lo, w_hi)
        stage(vp, v, v2, c2a, c2b, h, *args)
        pad_extrapolate_nb(v2, vp, w_lo, w_hi)
        stage(vp, v, out, c3a, c3b, h, *args)
        return out

    return step


def make_rate(cfg: ReachConfig, grid: Grid, dyn: GridDynamics) -> tuple[Rate, float]:
    """The numpy reference tube rate V -> dV/dtau for this config's scheme, and its CFL step."""
    alpha = dissipation_coefficients(dyn, cfg.dissipation)
    return _numpy_rate(dyn, grid, alpha, cfg.scheme), cfl_time_step(alpha, grid.spacing, cfg.cfl)


def make_stepper(cfg: ReachConfig, grid: Grid, dyn: GridDynamics) -> tuple[Stepper, float]:
    """One time step V(tau) -> V(tau + dt) for this config's backend/scheme, and the CFL step."""
    alpha = dissipation_coefficients(dyn, cfg.dissipation)
    dt = cfl_time_step(alpha, grid.spacing, cfg.cfl)
    if cfg.backend == "numba":
        return _numba_stepper(dyn, grid, alpha, cfg.scheme, cfg.dissipation == "local"), dt
    rate = _numpy_rate(dyn, grid, alpha, cfg.scheme)
    integrate = INTEGRATORS["rk3" if cfg.scheme.endswith("rk3") else "euler"]
    return (lambda v, h: integrate(v, rate, h)), dt


class _TextBar:
    """A one-line stderr progress bar (no dependency): t/T, steps, max |dV/dt|."""

    def __init__(self, width: int = 30, every_s: float = 0.25) -> None:
        self.width, self.every_s, self.last = width, every_s, 0.0
        self.t0 = time.perf_counter()

    def __call__(self, t: float, horizon: float, steps: int, max_rate: float) -> None:
        now = time.perf_counter()
        done = t >= horizon * (1 - 1e-12)
        if not done and now - self.last < self.every_s:
            return
        self.last = now
        frac = min(t / horizon, 1.0)
        fill = int(round(frac * self.width))
        sys.stderr.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] t={t:6.2f}/{horizon:.2f} s "
                         f"steps={steps:5d} max|dV/dt|={max_rate:9.3e} {now - self.t0:6.1f}s")
        sys.stderr.flush()

    def close(self) -> None:
        sys.stderr.write("\n")
        sys.stderr.flush()


def solve(cfg: ReachConfig, progress: bool | Progress = True) -> SolveResult:
    """Solve the backward reachable tube for `cfg`; V > 0 is the safe set.

    progress: True -> text bar on stderr; False -> silent; a callable gets
    (t, T, steps, max|dV/dt|) after every step.
    """
    t_start = time.perf_counter()
    grid = Grid.from_spec(cfg.grid)
    dyn = build_dynamics(cfg, grid)
    step, dt_cfl = make_stepper(cfg, grid, dyn)
    v = target_values(cfg, grid)
    horizon = cfg.horizon_s
    bar = _TextBar() if progress is True else None
    report: Progress | None = bar if bar is not None else (progress if callable(progress) else None)
    t, steps, converged, max_rate = 0.0, 0, False, float("inf")
    try:
        if not np.isfinite(dt_cfl):  # nothing moves: V = l for all time
            t, converged, max_rate = horizon, True, 0.0
        while t < horizon * (1 - 1e-12) and not converged:
            dt = min(dt_cfl, horizon - t)
            v_next = step(v, dt)
            max_rate = float(np.max(np.abs(v_next - v))) / dt
            if not np.isfinite(max_rate):
                raise FloatingPointError(f"solve diverged at t={t:.3f} s (non-finite values); lower cfl")
            v, t, steps = v_next, t + dt, steps + 1
            if report is not None:
                report(t, horizon, steps, max_rate)
            if cfg.conv_tol is not None and max_rate < cfg.conv_tol:
                converged = True
    finally:
        if bar is not None:
            bar.close()
    return SolveResult(grid.axes, np.asarray(v, dtype=np.float64), t, converged, steps, time.perf_counter() - t_start, max_rate, dt_cfl)


def to_table(cfg: ReachConfig, result: SolveResult) -> SafetyTable:
    """Wrap a solve as an fs_ecu SafetyTable (meta: closed loop, horizon, scheme, reach config)."""
    if cfg.system != "closed_loop":
        raise ValueError(f"only closed_loop solves make a guard table, this is {cfg.system!r}")
    controller = cfg.ecu.fallback() if cfg.controller == "fallback" else None
    extra = {
        "reach": cfg.to_meta(),
        "solve": {"t_reached": result.t_reached, "converged": result.converged, "steps": result.steps,
                  "wall_s": round(result.wall_s, 3), "max_rate": result.max_rate},
    }
    return SafetyTable.from_config(
        cfg.ecu, *result.axes, result.value,
        horizon_s=result.t_reached, scheme=f"{cfg.scheme}/{cfg.dissipation}_lax_friedrichs/cfl={cfg.cfl:g}",
        solver_version=SOLVER_VERSION, created=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        controller=controller, extra=extra,
    )
