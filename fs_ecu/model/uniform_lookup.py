"""The guard's O(1) read of a 4-D table on uniform axes: one definition for plain Python and numba.

``SafetyTable.value_at`` finds each cell by bisection; a solver's grid is uniform, so the guard finds
it by one multiplication and a one-step correction (:func:`uniform_cell`), which rounds exactly as the
bisection does, and blends the 16 corners as ``value_at`` does (:func:`fs_ecu.model.table.blend_corners4`):
the value is ``value_at``'s to the bit. The ECU calls :func:`lookup4_uniform` with tuples and a list
(:func:`as_python`); :mod:`fs_ecu.compiled` compiles the same function and calls it with the arrays.

The read's numbers (:func:`lookup4_spec`): ``geo`` the floats (each axis' first and last point and
1 / spacing, then the two far-edge clamps as 1.0 / 0.0), ``ints`` each axis' last cell and the first
three strides of the C-ordered values, then each axis' points and the values, flat.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.table import blend_corners4

__all__ = ["uniform_cell", "lookup4_uniform", "lookup4_spec", "as_python"]

#: tuples and lists on the ECU, arrays in compiled code
Floats = Sequence[float] | np.ndarray
Ints = Sequence[int] | np.ndarray


def uniform_cell(x: float, x0: float, inv: float, last: int, pts: Floats) -> int:
    """Index of the cell holding x on a uniform axis: one multiplication, then a one-step correction
    so that rounding gives exactly the bisection's index (the result is identical to value_at's)."""
    i = int((x - x0) * inv)
    i = last if i > last else i
    if x < pts[i]:
        return i - 1
    if i < last and x >= pts[i + 1]:
        return i + 1
    return i


def lookup4_uniform(gap: float, rel: float, ego: float, acc: float, geo: Floats, ints: Ints, gp: Floats,
                    rp: Floats, ep: Floats, ap: Floats, flat: Floats) -> float:
    """V(gap, rel, ego, acc) of a 4-D table on uniform axes (NaN off the grid or with NaN acc); states
    beyond a clamped far edge (geo[12], geo[13]) are read at it."""
    g1, r1 = geo[1], geo[4]
    if geo[12] > 0.0 and gap > g1:
        gap = g1
    if geo[13] > 0.0 and rel > r1:
        rel = r1
    if not (geo[0] <= gap <= g1 and geo[3] <= rel <= r1 and geo[6] <= ego <= geo[7]
            and geo[9] <= acc <= geo[10]):  # also NaN
        return math.nan
    i = uniform_cell(gap, geo[0], geo[2], ints[0], gp)
    j = uniform_cell(rel, geo[3], geo[5], ints[1], rp)
    k = uniform_cell(ego, geo[6], geo[8], ints[2], ep)
    m = uniform_cell(acc, geo[9], geo[11], ints[3], ap)
    s0, s1, s2 = ints[4], ints[5], ints[6]
    return blend_corners4(flat, i * s0 + j * s1 + k * s2 + m, s0, s1, s2,
                          (gap - gp[i]) / (gp[i + 1] - gp[i]),
                          (rel - rp[j]) / (rp[j + 1] - rp[j]),
                          (ego - ep[k]) / (ep[k + 1] - ep[k]),
                          (acc - ap[m]) / (ap[m + 1] - ap[m]))


def lookup4_spec(axes: Sequence[Any], clamps: tuple[bool, bool], values: Any) -> tuple[np.ndarray, ...]:
    """(geo, ints, gp, rp, ep, ap, flat) of a 4-D table on uniform axes, as arrays (what compiled code
    takes; :func:`as_python` gives the ECU's tuples and list)."""
    pts = tuple(np.asarray(a, dtype=np.float64) for a in axes)
    geo: list[float] = []
    for p in pts:
        geo += [float(p[0]), float(p[-1]), (p.size - 1) / float(p[-1] - p[0])]
    geo += [1.0 if clamps[0] else 0.0, 1.0 if clamps[1] else 0.0]
    n = [p.size for p in pts]
    ints = (n[0] - 2, n[1] - 2, n[2] - 2, n[3] - 2, n[1] * n[2] * n[3], n[2] * n[3], n[3])
    flat = np.ascontiguousarray(values, dtype=np.float64).ravel()
    return (np.array(geo), np.array(ints)) + pts + (flat,)   # Python floats and ints: float64, int64


def as_python(spec: tuple[np.ndarray, ...]) -> tuple:
    """The spec as plain Python numbers (tuples, the values a list): what an interpreted read indexes fastest."""
    *head, flat = spec
    return tuple(tuple(a.tolist()) for a in head) + (flat.tolist(),)
