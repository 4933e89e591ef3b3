"""offline_reach: HJ reachability tables for the fs_ecu guard (solve, tighten, verify, build).

The solver, in hj_reachability's style (schemes are values, any dynamics)::

    import offline_reach as reach
    cfg = reach.load_reach_config("both_brake")
    grid = reach.Grid.from_spec(cfg.grid)
    result = reach.solve(reach.SolverSettings.weno5_rk3(), reach.BothBrakeDynamics(cfg.ecu), grid,
                         reach.target_values(cfg, grid), horizon=4.0)
    result = reach.solve_config(cfg)               # the same, everything taken from the reach config

The table pipeline: ``build_table("paper", "paper.npz")`` -> :class:`BuildResult`; a table's
check: ``verify_table(table)``; its tightening: ``tighten_table(table)``.

Names are loaded on first use (PEP 562), so ``fs-reach`` starts without importing scipy or
numba for commands that do not need them.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "SolverSettings": "solver.settings", "MAX_CFL": "solver.settings",
    "solve": "solver.solve", "SolveResult": "solver.solve", "SOLVER_VERSION": "solver.solve",
    "solve_config": "tables.solve", "target_values": "tables.solve", "to_table": "tables.solve",
    "Grid": "solver.grid", "GridSpec": "solver.grid",
    "Dynamics": "solver.dynamics", "GridDynamics": "solver.dynamics", "ClosedLoopDynamics": "solver.dynamics",
    "BothBrakeDynamics": "solver.dynamics",
    "weno5": "solver.derivatives", "upwind1": "solver.derivatives", "UpwindScheme": "solver.derivatives",
    "tvd_rk3": "solver.time_integration", "forward_euler": "solver.time_integration", "TimeIntegrator": "solver.time_integration",
    "local_lax_friedrichs": "solver.dissipation", "global_lax_friedrichs": "solver.dissipation", "LaxFriedrichs": "solver.dissipation",
    "backwards_reachable_tube": "solver.hamiltonian", "identity": "solver.hamiltonian", "Postprocess": "solver.hamiltonian",
    "ReachConfig": "tables.config", "load_reach_config": "tables.config", "list_reach_configs": "tables.config",
    "build_table": "tables.build", "BuildSettings": "tables.build", "BuildResult": "tables.build", "BuildInputError": "tables.build",
    "verify_table": "tables.verify", "VerifyReport": "tables.verify", "VerifySettings": "tables.verify",
    "tighten_table": "tables.tighten", "TightenSettings": "tables.tighten",
    "ProgressFn": "progress", "TqdmProgress": "progress",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'offline_reach' has no attribute {name!r}")
    value = getattr(import_module(f"offline_reach.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # the same names, for type checkers and IDEs
    from offline_reach.tables.build import BuildInputError, BuildResult, BuildSettings, build_table
    from offline_reach.solver.derivatives import UpwindScheme, upwind1, weno5
    from offline_reach.solver.dissipation import LaxFriedrichs, global_lax_friedrichs, local_lax_friedrichs
    from offline_reach.solver.dynamics import BothBrakeDynamics, ClosedLoopDynamics, Dynamics, GridDynamics
    from offline_reach.solver.grid import Grid, GridSpec
    from offline_reach.solver.hamiltonian import Postprocess, backwards_reachable_tube, identity
    from offline_reach.progress import ProgressFn, TqdmProgress
    from offline_reach.tables.config import ReachConfig, list_reach_configs, load_reach_config
    from offline_reach.tables.solve import solve_config, target_values, to_table
    from offline_reach.solver.settings import MAX_CFL, SolverSettings
    from offline_reach.solver.solve import SOLVER_VERSION, SolveResult, solve
    from offline_reach.tables.tighten import TightenSettings, tighten_table
    from offline_reach.tables.verify import VerifyReport, VerifySettings, verify_table
