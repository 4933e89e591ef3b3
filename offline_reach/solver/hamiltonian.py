"""Hamiltonian of the reach game and its Lax-Friedrichs numerical version.

With time-to-go tau (V(z, 0) = l(z)), the backward reachable tube solves

    dV/dtau = min(0, H(z, grad V)),
    H(z, p) = max_u min_d p . f(z, u, d)
            = p_gap * gap_rate + min(p_rel * lead_lo, p_rel * lead_hi)
              + max((p_ego - p_rel) * ego_lo, (p_ego - p_rel) * ego_hi)

(the lead acceleration enters rel' with +, the ego acceleration enters rel'
with - and ego' with +). Each axis past the third (the 4-D model's ego_accel)
adds its own adversarial term min(p_i * rate_lo_i, p_i * rate_hi_i). The restriction to min(0, H) is helperOC's 'zero' /
hj_reachability's backwards_reachable_tube: V never rises, so V(z) is the
worst-case minimum of l over [0, T], not its value at T.

Lax-Friedrichs (Osher & Shu 1991; hj_reachability's sign convention mapped
to tau): with left/right one-sided derivatives p-, p+,

    H_LF = H(z, (p- + p+)/2) + sum_i alpha_i (p+_i - p-_i) / 2,

alpha_i >= max |dH/dp_i| (see dissipation.py). The + sign is diffusion in tau.

The postprocessors (hj_reachability's ``hamiltonian_postprocessor``) are
values: ``backwards_reachable_tube`` (min(0, H), the tables' choice) and
``identity`` (the backward reachable set at exactly T). Both are
H -> min(H, cap), which is the form the fused kernels take.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offline_reach.solver.dynamics import GridDynamics

__all__ = ["hamiltonian", "lax_friedrichs", "Postprocess", "backwards_reachable_tube", "identity"]


def hamiltonian(dyn: GridDynamics, p_gap: np.ndarray, p_rel: np.ndarray, p_ego: np.ndarray,
                *p_extra: np.ndarray) -> np.ndarray:
    """H(z, p) on the whole grid (arrays of the grid's shape); p_gap is d/dxi on a graded gap axis.

    `p_extra`: the derivatives along the axes past the third, one per axis of dyn.extra_lo.
    """
    if len(p_extra) != dyn.extra_axes:
        raise ValueError(f"the dynamics have {3 + dyn.extra_axes} axes, got {3 + len(p_extra)} derivatives")
    q = p_ego - p_rel
    h = (p_gap * dyn.xi_rate()
         + np.minimum(p_rel * dyn.lead_lo, p_rel * dyn.lead_hi)
         + np.maximum(q * dyn.ego_lo, q * dyn.ego_hi))
    for m, p in enumerate(p_extra):
        h = h + np.minimum(p * dyn.extra_lo[m], p * dyn.extra_hi[m])  # type: ignore[index]  # extra_lo exists on grids past three axes, the only ones this loop runs on
    return h


def lax_friedrichs(dyn: GridDynamics, left: tuple[np.ndarray, ...], right: tuple[np.ndarray, ...],
                   alpha: tuple[np.ndarray | float, ...]) -> np.ndarray:
    """Numerical Hamiltonian H_LF from one-sided derivatives per axis."""
    avg = [(lft + rgt) * 0.5 for lft, rgt in zip(left, right)]
    h = hamiltonian(dyn, *avg)
    for a, lft, rgt in zip(alpha, left, right):
        h = h + a * (rgt - lft) * 0.5
    return h


@dataclass(frozen=True)
class Postprocess:
    """dV/dtau from H_LF: min(H_LF, cap); cap = 0 is the tube, cap = inf leaves H as it is."""

    name: str
    cap: float

    def __call__(self, h_lf: np.ndarray) -> np.ndarray:
        return np.minimum(h_lf, self.cap)


backwards_reachable_tube = Postprocess("backwards_reachable_tube", 0.0)
identity = Postprocess("identity", math.inf)
