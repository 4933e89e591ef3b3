"""One-sided first derivatives on a padded (ghost-celled) array.

Both functions take the padded array `vp` (GHOST layers per face, see grid.py)
and return (left, right) derivative approximations D-V, D+V along `axis` at
the interior points.

* ``upwind1``: first-order one-sided differences.
* ``weno5``: fifth-order WENO (Jiang & Peng 2000; Osher & Fedkiw, Level Set
  Methods, sec. 3.4) with epsilon = 1e-6 as in hj_reachability.

These numpy versions are the readable reference; kernels.py fuses the same
formulas (`weno5_side` below is shared) into one compiled pass per stage and
the tests check both agree.
"""

from __future__ import annotations

import numpy as np

from .grid import GHOST

__all__ = ["upwind1", "weno5", "WENO_EPS", "weno5_side"]

WENO_EPS = 1e-6


def _shifted(vp: np.ndarray, axis: int, offset: int) -> np.ndarray:
    """Interior-shaped view of vp shifted by `offset` cells along `axis`."""
    idx = []
    for ax, s in enumerate(vp.shape):
        n = s - 2 * GHOST
        lo = GHOST + (offset if ax == axis else 0)
        idx.append(slice(lo, lo + n))
    return vp[tuple(idx)]


def upwind1(vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    c, m, p = _shifted(vp, axis, 0), _shifted(vp, axis, -1), _shifted(vp, axis, 1)
    return (c - m) / dx, (p - c) / dx


def weno5_side(v1, v2, v3, v4, v5):  # type: ignore[no-untyped-def]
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


def weno5(vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    # d[k] = (V[i+k-2] - V[i+k-3]) / dx for k = 0..5: differences around point i
    d = [(_shifted(vp, axis, k - 2) - _shifted(vp, axis, k - 3)) / dx for k in range(6)]
    left = weno5_side(d[0], d[1], d[2], d[3], d[4])
    right = weno5_side(d[5], d[4], d[3], d[2], d[1])
    return left, right
