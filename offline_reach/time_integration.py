"""Explicit time integrators for dV/dtau = L(V).

* ``forward_euler``: first order, one evaluation of L per step.
* ``tvd_rk3``: Shu & Osher's third-order TVD Runge-Kutta (three evaluations),
  the standard partner of WENO5 for HJ equations.

`rate` maps a value array to dV/dtau (the tube rate min(0, H_LF)). Convex
combinations of Euler steps keep the tube property: each stage only lowers V.
The step size comes from dissipation.cfl_time_step (adaptive, CFL <= 0.8).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["forward_euler", "tvd_rk3", "INTEGRATORS", "Rate"]

Rate = Callable[[np.ndarray], np.ndarray]


def forward_euler(v: np.ndarray, rate: Rate, dt: float) -> np.ndarray:
    return v + dt * rate(v)


def tvd_rk3(v: np.ndarray, rate: Rate, dt: float) -> np.ndarray:
    v1 = v + dt * rate(v)
    v2 = 0.75 * v + 0.25 * (v1 + dt * rate(v1))
    return (1.0 / 3.0) * v + (2.0 / 3.0) * (v2 + dt * rate(v2))


INTEGRATORS: dict[str, Callable[[np.ndarray, Rate, float], np.ndarray]] = {
    "euler": forward_euler,
    "rk3": tvd_rk3,
}
