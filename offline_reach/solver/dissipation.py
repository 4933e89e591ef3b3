"""Lax-Friedrichs dissipation schemes (values) and the CFL time step they imply.

* ``global_lax_friedrichs``: alpha_i = max over the grid of max_{u,d} |f_i|
  (classic LF, most diffusive, one number per axis).
* ``local_lax_friedrichs``: alpha_i(z) = max_{u,d} |f_i(z, u, d)| at each
  point (local LF, "local_local" in hj_reachability's terms since f does not
  depend on grad V here): less smearing where the closed loop is slow, same
  stability bound.

A scheme is called with the grid dynamics and returns alpha per axis (one
float, or one grid-shaped array, per axis). Its `local` flag is what the fused
kernels need: they blend the local and global coefficients without a branch.

The time step is dt = cfl / max_z sum_i alpha_i(z) / dx_i (hj_reachability's
bound); with cfl <= 0.8 explicit Euler / TVD-RK3 on the LF scheme is stable.
Because f does not depend on V here, alpha and hence dt are fixed per grid:
the solver computes them once per solve (a V-dependent Hamiltonian would
have to recompute them every step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from offline_reach.solver.dynamics import GridDynamics

__all__ = ["LaxFriedrichs", "global_lax_friedrichs", "local_lax_friedrichs", "cfl_time_step", "Alphas"]

Alphas = tuple[np.ndarray | float, ...]


@dataclass(frozen=True)
class LaxFriedrichs:
    """Lax-Friedrichs coefficients, per point (`local`) or the grid maximum per axis."""

    name: str
    local: bool

    def __call__(self, dyn: "GridDynamics") -> Alphas:
        mags = dyn.partial_max_magnitudes()
        if self.local:
            return tuple(np.ascontiguousarray(m, dtype=np.float64) for m in mags)
        return tuple(float(np.max(m)) for m in mags)


global_lax_friedrichs = LaxFriedrichs("global_lax_friedrichs", local=False)
local_lax_friedrichs = LaxFriedrichs("local_lax_friedrichs", local=True)


def cfl_time_step(alpha: Alphas, spacing: tuple[float, ...], cfl: float) -> float:
    """Largest stable explicit step for these coefficients (inf if nothing moves)."""
    rate = sum(np.asarray(a, dtype=np.float64) / dx for a, dx in zip(alpha, spacing))
    peak = float(np.max(rate))
    return cfl / peak if peak > 0 else float("inf")
