"""Explicit time integrators for dV/dtau = L(V), as values in Shu-Osher form.

* ``forward_euler``: first order, one evaluation of L per step.
* ``tvd_rk3``: Shu & Osher's third-order TVD Runge-Kutta (three evaluations),
  the standard partner of WENO5 for HJ equations.

Both are convex combinations of Euler steps: stage k computes

    u_k = c0_k * v + c1_k * (u_{k-1} + dt * L(u_{k-1})),      u_0 = v,

so one integrator is just its list of (c0, c1). That list is all the fused
kernels need (kernels.py runs one compiled pass per stage), and calling the
value integrates with any numpy `rate` (the reference path). Convex
combinations keep the tube property: each stage only lowers V. The step size
comes from dissipation.cfl_time_step (adaptive, CFL <= 0.8).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["TimeIntegrator", "forward_euler", "tvd_rk3", "Rate"]

Rate = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class TimeIntegrator:
    """An explicit Runge-Kutta method in Shu-Osher form: one (c0, c1) per stage."""

    name: str
    stages: tuple[tuple[float, float], ...]

    def __call__(self, v: np.ndarray, rate: Rate, dt: float) -> np.ndarray:
        u = v
        for c0, c1 in self.stages:
            euler = u + dt * rate(u)
            # a plain Euler stage is returned as it is: bit for bit the textbook formula
            u = euler if (c0 == 0.0 and c1 == 1.0) else c0 * v + c1 * euler
        return u


forward_euler = TimeIntegrator("euler", ((0.0, 1.0),))
tvd_rk3 = TimeIntegrator("rk3", ((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0)))
