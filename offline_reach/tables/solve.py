"""Solve a reach config: the YAML wrapper around :func:`offline_reach.solver.solve.solve`, and its table.

Why apart from the solver: the solver takes values (settings, dynamics, grid,
initial values); this module is where a :class:`ReachConfig` is turned into
them (the grid from its spec, the dynamics and settings from its keys, the
initial values from the profile's criterion) and where a solve becomes an
fs_ecu :class:`SafetyTable` with the config in its meta.
"""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np

from fs_ecu.model.table import SafetyTable

from offline_reach.solver.grid import Grid
from offline_reach.progress import ProgressFn
from offline_reach.tables.config import ReachConfig
from offline_reach.solver.solve import SOLVER_VERSION, SolveResult, solve

__all__ = ["solve_config", "target_values", "to_table"]


def target_values(cfg: ReachConfig, grid: Grid) -> np.ndarray:
    """l(z) = criterion.target(gap, ego) on the grid (fs_ecu's criterion): the initial values."""
    mesh = grid.mesh()
    g, e = mesh[0], mesh[2]
    return np.ascontiguousarray(cfg.ecu.criterion.target(g, e), dtype=np.float64)


def solve_config(cfg: ReachConfig, progress: bool | ProgressFn | None = True) -> SolveResult:
    """Solve the backward reachable tube of `cfg` (grid, dynamics, target, settings all from it)."""
    grid = Grid.from_spec(cfg.grid)
    return solve(cfg.settings, cfg.dynamics, grid, target_values(cfg, grid), cfg.horizon_s,
                 conv_tol=cfg.conv_tol, compiled=cfg.compiled, progress=progress)


def to_table(cfg: ReachConfig, result: SolveResult) -> SafetyTable:
    """Wrap a solve as an fs_ecu SafetyTable (meta: closed loop, horizon, scheme, reach config).

    A 4-D solve gives a 4-D table: its ego_accel axis and the actuator interval it holds for.
    """
    if cfg.system != "closed_loop":
        raise ValueError(f"only closed_loop solves make a guard table, this is {cfg.system!r}")
    controller = cfg.ecu.fallback() if cfg.controller == "fallback" else None
    extra = {
        "reach": cfg.to_meta(),
        "solve": {"t_reached": result.t_reached, "converged": result.converged, "steps": result.steps,
                  "wall_s": round(result.wall_s, 3), "max_rate": result.max_rate},
    }
    four_d = len(result.axes) > 3
    gap, rel, ego = result.axes[:3]
    return SafetyTable.from_config(
        cfg.ecu, gap, rel, ego, result.value,
        horizon_s=result.t_reached, scheme=cfg.settings.describe(),
        solver_version=SOLVER_VERSION, created=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        controller=controller, extra=extra,
        ego_accel=result.axes[3] if four_d else None,
        actuator=cfg.actuator_interval.to_meta() if four_d else None,  # type: ignore[union-attr]  # a 4-D grid has an interval (ReachConfig checks it)
    )
