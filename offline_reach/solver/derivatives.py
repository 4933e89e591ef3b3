"""One-sided first derivatives on a padded (ghost-celled) array: the upwind schemes.

A scheme is a value, :class:`UpwindScheme`, that :class:`~offline_reach.solver.settings.SolverSettings`
holds (as hj_reachability's ``upwind_scheme``). Called, it takes the padded
array `vp` (GHOST layers per face, see grid.py) and returns the (left, right)
approximations D-V, D+V along `axis` at the interior points:

* ``upwind1``: first-order one-sided differences.
* ``weno5``: fifth-order WENO (Jiang & Peng 2000; Osher & Fedkiw, Level Set
  Methods, sec. 3.4) with epsilon = 1e-6 as in hj_reachability.

The numpy functions are the readable reference. Each value also names its
fused compiled stage (kernels.py, the same formulas in one pass per stage:
`weno5_side` below is shared), so the solver picks the kernel from the value
itself; the tests check both agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from offline_reach.solver.grid import GHOST

__all__ = ["UpwindScheme", "upwind1", "weno5", "WENO_EPS", "weno5_side"]

#: (vp, axis, dx) -> (D-V, D+V) at the interior points
Derivative = Callable[[np.ndarray, int, float], tuple[np.ndarray, np.ndarray]]

WENO_EPS = 1e-6


def _shifted(vp: np.ndarray, axis: int, offset: int) -> np.ndarray:
    """Interior-shaped view of vp shifted by `offset` cells along `axis`."""
    idx = []
    for ax, s in enumerate(vp.shape):
        n = s - 2 * GHOST
        lo = GHOST + (offset if ax == axis else 0)
        idx.append(slice(lo, lo + n))
    return vp[tuple(idx)]


def _upwind1(vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    c, m, p = _shifted(vp, axis, 0), _shifted(vp, axis, -1), _shifted(vp, axis, 1)
    return (c - m) / dx, (p - c) / dx


def weno5_side(v1, v2, v3, v4, v5):
    """WENO5 combination of five consecutive one-sided differences (works on floats and arrays).

    For D-V at i: v1..v5 = D-V at i-2..i+2; for D+V at i: v1..v5 = D+V at i+2..i-2.
    """
    phi1 = v1 / 3.0 - 7.0 * v2 / 6.0 + 11.0 * v3 / 6.0
    phi2 = -v2 / 6.0 + 5.0 * v3 / 6.0 + v4 / 3.0
    phi3 = v3 / 3.0 + 5.0 * v4 / 6.0 - v5 / 6.0
    s1 = 13.0 / 12.0 * (v1 - 2.0 * v2 + v3) ** 2 + 0.25 * (v1 - 4.0 * v2 + 3.0 * v3) ** 2
    s2 = 13.0 / 12.0 * (v2 - 2.0 * v3 + v4) ** 2 + 0.25 * (v2 - v4) ** 2
    s3 = 13.0 / 12.0 * (v3 - 2.0 * v4 + v5) ** 2 + 0.25 * (3.0 * v3 - 4.0 * v4 + v5) ** 2
    a1 = 0.1 / (s1 + WENO_EPS) ** 2
    a2 = 0.6 / (s2 + WENO_EPS) ** 2
    a3 = 0.3 / (s3 + WENO_EPS) ** 2
    return (a1 * phi1 + a2 * phi2 + a3 * phi3) / (a1 + a2 + a3)


def _weno5(vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    # d[k] = (V[i+k-2] - V[i+k-3]) / dx for k = 0..5: differences around point i
    d = [(_shifted(vp, axis, k - 2) - _shifted(vp, axis, k - 3)) / dx for k in range(6)]
    left = weno5_side(d[0], d[1], d[2], d[3], d[4])
    right = weno5_side(d[5], d[4], d[3], d[2], d[1])
    return left, right


@dataclass(frozen=True)
class UpwindScheme:
    """A one-sided derivative scheme: the numpy reference and the loader of its fused stage kernel.

    The loader is called only by the compiled path, so the numpy path never imports numba.
    """

    name: str
    reference: Derivative
    stage_kernel: Callable[[], Callable[..., None]]

    def __call__(self, vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
        return self.reference(vp, axis, dx)


def _weno5_stage() -> Callable[..., None]:
    from offline_reach.solver.kernels import stage_weno5_nb
    return stage_weno5_nb


def _upwind1_stage() -> Callable[..., None]:
    from offline_reach.solver.kernels import stage_upwind1_nb
    return stage_upwind1_nb


upwind1 = UpwindScheme("upwind1", _upwind1, _upwind1_stage)
weno5 = UpwindScheme("weno5", _weno5, _weno5_stage)
