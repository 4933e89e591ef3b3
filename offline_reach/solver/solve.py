"""The solve loop: backward reachable tube of a car-following game on a grid.

    V(z, 0) = values,   dV/dtau = postprocess(H_LF(z, D-V, D+V)),   tau in [0, horizon]

After hj_reachability's ``solve(solver_settings, dynamics, grid, times,
initial_values)``: the schemes come in as a :class:`SolverSettings` (values,
not names), the model as any :class:`~offline_reach.solver.dynamics.Dynamics`, the
initial values as an array on the grid. It steps at the adaptive CFL step
until tau = horizon or, when ``conv_tol`` is set, until max |dV/dtau| <
conv_tol (the tube has converged: V stops changing). Boundaries: linear
extrapolation into ghost cells (see grid.py). Ctrl-C stops the solve with
KeyboardInterrupt (after closing its progress bar).

The result is V(z) at tau = t_reached (t = -t_reached in backward time),
float64. The YAML wrapper, which builds all the arguments from a reach config,
is :func:`offline_reach.tables.solve.solve_config`.
"""

from __future__ import annotations

import math
import time
from contextlib import nullcontext
from dataclasses import dataclass
from typing import ContextManager

import numpy as np

from offline_reach.solver.dynamics import Dynamics
from offline_reach.solver.grid import Grid
from offline_reach.progress import ProgressFn, progress_bar
from offline_reach.solver.settings import SolverSettings
from offline_reach.solver.stepper import make_stepper

__all__ = ["SolveResult", "solve", "SOLVER_VERSION"]

SOLVER_VERSION = "offline_reach-hj-0.1"


@dataclass
class SolveResult:
    axes: tuple[np.ndarray, ...]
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


def _reporter(progress: bool | ProgressFn | None) -> ContextManager[ProgressFn | None]:
    if progress is True:
        return progress_bar("solve")
    return nullcontext(progress if callable(progress) else None)


def solve(settings: SolverSettings, dynamics: Dynamics, grid: Grid, values: np.ndarray, horizon: float, *,
          conv_tol: float | None = None, compiled: bool = True,
          progress: bool | ProgressFn | None = True) -> SolveResult:
    """Solve the backward reachable tube from `values` over `horizon` seconds; V > 0 is the safe set.

    compiled: the fused numba kernels (float32); False runs the numpy reference (float64).
    progress: True -> a tqdm bar on stderr; False/None -> silent; a callable gets
    (t / horizon, label) after every step.
    """
    if isinstance(horizon, bool) or not (isinstance(horizon, (int, float)) and math.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be a number > 0, got {horizon!r}")
    if conv_tol is not None and not (math.isfinite(conv_tol) and conv_tol > 0):
        raise ValueError(f"conv_tol must be None or a number > 0, got {conv_tol!r}")
    t_start = time.perf_counter()
    v = np.ascontiguousarray(values, dtype=np.float64)
    if v.shape != grid.shape:
        raise ValueError(f"values have shape {v.shape}, the grid is {grid.shape}")
    dyn = dynamics.on_grid(grid)
    step, dt_cfl = make_stepper(settings, dyn, grid, compiled=compiled)
    t, steps, converged, max_rate = 0.0, 0, False, float("inf")
    with _reporter(progress) as report:
        if not np.isfinite(dt_cfl):  # nothing moves: V = values for all time
            t, converged, max_rate = float(horizon), True, 0.0
        while t < horizon * (1 - 1e-12) and not converged:
            dt = min(dt_cfl, horizon - t)
            v_next = step(v, dt)
            max_rate = float(np.max(np.abs(v_next - v))) / dt
            if not np.isfinite(max_rate):
                raise FloatingPointError(f"solve diverged at t={t:.3f} s (non-finite values); lower cfl")
            v, t, steps = v_next, t + dt, steps + 1
            if report is not None:
                report(min(t / horizon, 1.0),
                       f"t={t:6.2f}/{horizon:.2f} s steps={steps:5d} max|dV/dt|={max_rate:9.3e}")
            if conv_tol is not None and max_rate < conv_tol:
                converged = True
    return SolveResult(grid.axes, np.asarray(v, dtype=np.float64), t, converged, steps,
                       time.perf_counter() - t_start, max_rate, dt_cfl)
