"""Shared helpers for tests/test_reach_solver_*.py: small grids, closed-form errors."""

from __future__ import annotations

import numpy as np

from offline_reach.solver.closed_form import both_brake_value
from offline_reach.tables.config import GridSpec, ReachConfig, load_reach_config
from offline_reach.tables.solve import solve_config
from offline_reach.solver.solve import SolveResult


def both_brake_cfg(n: int, **changes: object) -> ReachConfig:
    cfg = load_reach_config("both_brake")
    return cfg.replace(grid=GridSpec(cfg.grid.lo, cfg.grid.hi, (n, n, n)), **changes)


def closed_form_errors(cfg: ReachConfig, result: SolveResult) -> tuple[float, float, np.ndarray]:
    """(mean |error| m, wrong-sign share, error array) of a both-brake solve."""
    g, r, e = np.meshgrid(*result.axes, indexing="ij")
    ref = both_brake_value(cfg.ecu, g, r, e, result.t_reached)
    err = result.value - ref
    return float(np.mean(np.abs(err))), float(np.mean((result.value > 0) != (ref > 0))), err


def quiet_solve(cfg: ReachConfig) -> SolveResult:
    return solve_config(cfg, progress=False)
