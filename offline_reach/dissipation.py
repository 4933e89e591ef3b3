"""Lax-Friedrichs dissipation coefficients and the CFL time step they imply.

* ``global``: alpha_i = max over the grid of max_{u,d} |f_i| (classic LF, most
  diffusive, one number per axis).
* ``local``: alpha_i(z) = max_{u,d} |f_i(z, u, d)| at each point (local LF,
  "local_local" in hj_reachability's terms since f does not depend on grad V
  here): less smearing where the closed loop is slow, same stability bound.

The time step is dt = cfl / max_z sum_i alpha_i(z) / dx_i (hj_reachability's
bound); with cfl <= 0.8 explicit Euler / TVD-RK3 on the LF scheme is stable.
Because f does not depend on V here, alpha and hence dt are fixed per grid:
the solver computes them once per solve (a V-dependent Hamiltonian would
have to recompute them every step).
"""

from __future__ import annotations

import numpy as np

from .dynamics import GridDynamics

__all__ = ["dissipation_coefficients", "cfl_time_step"]


def dissipation_coefficients(dyn: GridDynamics, kind: str) -> tuple[np.ndarray | float, ...]:
    """alpha per axis: three floats (global) or three grid-shaped arrays (local)."""
    mags = dyn.partial_max_magnitudes()
    if kind == "global":
        return tuple(float(np.max(m)) for m in mags)
    if kind == "local":
        return tuple(np.ascontiguousarray(m, dtype=np.float64) for m in mags)
    raise ValueError(f"dissipation must be 'global' or 'local', got {kind!r}")


def cfl_time_step(alpha: tuple[np.ndarray | float, ...], spacing: tuple[float, float, float], cfl: float) -> float:
    """Largest stable explicit step for these coefficients (inf if nothing moves)."""
    rate = sum(np.asarray(a, dtype=np.float64) / dx for a, dx in zip(alpha, spacing))
    peak = float(np.max(rate))
    return cfl / peak if peak > 0 else float("inf")
