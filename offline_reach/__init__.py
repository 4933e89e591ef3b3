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
    "SolverSettings": "settings", "MAX_CFL": "settings",
    "solve": "solver", "SolveResult": "solver", "SOLVER_VERSION": "solver",
    "solve_config": "reach_solve", "target_values": "reach_solve", "to_table": "reach_solve",
    "Grid": "grid", "GridSpec": "grid",
    "Dynamics": "dynamics", "GridDynamics": "dynamics", "ClosedLoopDynamics": "dynamics",
    "BothBrakeDynamics": "dynamics",
    "weno5": "derivatives", "upwind1": "derivatives", "UpwindScheme": "derivatives",
    "tvd_rk3": "time_integration", "forward_euler": "time_integration", "TimeIntegrator": "time_integration",
    "local_lax_friedrichs": "dissipation", "global_lax_friedrichs": "dissipation", "LaxFriedrichs": "dissipation",
    "backwards_reachable_tube": "hamiltonian", "identity": "hamiltonian", "Postprocess": "hamiltonian",
    "ReachConfig": "reach_config", "load_reach_config": "reach_config", "list_reach_configs": "reach_config",
    "build_table": "build", "BuildResult": "build", "BuildInputError": "build",
    "verify_table": "verify", "VerifyReport": "verify",
    "tighten_table": "soundness", "TightenSettings": "soundness",
    "ProgressFn": "progress", "TqdmProgress": "progress",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'offline_reach' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # the same names, for type checkers and IDEs
    from .build import BuildInputError, BuildResult, build_table
    from .derivatives import UpwindScheme, upwind1, weno5
    from .dissipation import LaxFriedrichs, global_lax_friedrichs, local_lax_friedrichs
    from .dynamics import BothBrakeDynamics, ClosedLoopDynamics, Dynamics, GridDynamics
    from .grid import Grid, GridSpec
    from .hamiltonian import Postprocess, backwards_reachable_tube, identity
    from .progress import ProgressFn, TqdmProgress
    from .reach_config import ReachConfig, list_reach_configs, load_reach_config
    from .reach_solve import solve_config, target_values, to_table
    from .settings import MAX_CFL, SolverSettings
    from .solver import SOLVER_VERSION, SolveResult, solve
    from .soundness import TightenSettings, tighten_table
    from .verify import VerifyReport, verify_table
