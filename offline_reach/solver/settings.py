"""Solver settings: the numerical schemes as values, after hj_reachability's ``solver.SolverSettings``.

A solve is configured by passing the schemes themselves, not their names::

    SolverSettings(derivative=weno5, integrator=tvd_rk3, dissipation=local_lax_friedrichs,
                   postprocess=backwards_reachable_tube, cfl=0.75)
    SolverSettings.weno5_rk3()                                  # the same: the tables' preset
    SolverSettings.upwind_euler(dissipation=global_lax_friedrichs)

hj_reachability's names, for orientation: derivative = ``upwind_scheme``,
dissipation = ``artificial_dissipation_scheme``, postprocess =
``hamiltonian_postprocessor``, integrator = ``time_integrator``, cfl =
``CFL_number``. The YAML's ``scheme:`` / ``dissipation:`` strings are mapped
to these values once, in the config layer (reach_config.py); the solver never
looks at a name.

The fields are callables (see each module for the signature), so the numpy
reference path takes any function of that shape. The compiled path needs the
project's own values, which carry their fused kernel (UpwindScheme), stage
coefficients (TimeIntegrator), local flag (LaxFriedrichs) and cap (Postprocess).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

from offline_reach.solver.derivatives import upwind1, weno5
from offline_reach.solver.dissipation import local_lax_friedrichs
from offline_reach.solver.hamiltonian import backwards_reachable_tube
from offline_reach.solver.time_integration import forward_euler, tvd_rk3

__all__ = ["SolverSettings", "MAX_CFL"]

MAX_CFL = 0.8   # stability bound of explicit Euler / TVD-RK3 on the LF scheme


@dataclass(frozen=True)
class SolverSettings:
    """The schemes of one solve; defaults are the shipped tables' (WENO5, TVD-RK3, local LF, tube, 0.75)."""

    derivative: Callable[..., Any] = weno5
    integrator: Callable[..., Any] = tvd_rk3
    dissipation: Callable[..., Any] = local_lax_friedrichs
    postprocess: Callable[..., Any] = backwards_reachable_tube
    cfl: float = 0.75

    def __post_init__(self) -> None:
        for field in ("derivative", "integrator", "dissipation", "postprocess"):
            if not callable(getattr(self, field)):
                raise TypeError(f"SolverSettings.{field} must be callable, got {getattr(self, field)!r}")
        cfl = self.cfl
        if isinstance(cfl, bool) or not isinstance(cfl, (int, float)) or not (math.isfinite(cfl) and 0 < cfl <= MAX_CFL):
            raise ValueError(f"SolverSettings.cfl must be in (0, {MAX_CFL}], got {cfl!r}")

    @classmethod
    def weno5_rk3(cls, **changes: Any) -> "SolverSettings":
        """Fifth-order WENO with TVD-RK3 (hj_reachability's 'very_high'); the tables use it."""
        return cls(derivative=weno5, integrator=tvd_rk3, **changes)

    @classmethod
    def upwind_euler(cls, **changes: Any) -> "SolverSettings":
        """First-order upwind with forward Euler: cheap, about 20x less accurate."""
        return cls(derivative=upwind1, integrator=forward_euler, **changes)

    def replace(self, **changes: Any) -> "SolverSettings":
        return dataclasses.replace(self, **changes)

    def describe(self) -> str:
        """'weno5_rk3/local_lax_friedrichs/cfl=0.75' (the tables' meta 'scheme' entry)."""
        parts = [getattr(self.derivative, "name", None), getattr(self.integrator, "name", None)]
        scheme = "_".join(p if p else "custom" for p in parts)
        dissipation = getattr(self.dissipation, "name", "custom")
        post = getattr(self.postprocess, "name", "custom")
        tail = "" if self.postprocess is backwards_reachable_tube else f"/{post}"
        return f"{scheme}/{dissipation}{tail}/cfl={self.cfl:g}"
