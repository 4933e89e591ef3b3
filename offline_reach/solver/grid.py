"""The grid over (gap, rel_speed, ego_speed[, ego_accel]): its spec, its axes and its ghost cells.

Three axes are the model without an actuator; a fourth, ``ego_accel``, is the ego's actual
acceleration when the car's actuator lag is a state (the 4-D model, dynamics.py). Everything
here works for either: the axes are a tuple, the ghost fill runs axis after axis.

Boundary handling: every face gets ``GHOST`` ghost layers filled by *linear
extrapolation* of the two outermost grid values (``V[-k] = V[0] - k (V[1] -
V[0])``). Why linear: the value function is affine in the gap far from the
lead (V = gap - g(rel, ego) for the both-brake game, exactly), so at the large
gap face linear extrapolation is exact, and at the other faces it adds no
artificial zero crossing that a constant pad would. Where characteristics
leave the domain (information flows outward) the ghost values do not matter;
where they enter, extrapolation is an assumption whose effect a test bounds
by enlarging the domain (``test_enlarging_the_domain_does_not_change_the_result_inside``
in tests/test_reach_solver_solve.py).

This module imports nothing else from offline_reach, so every other module
(the schemes, the dynamics, the config layer) can build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Grid", "GridSpec", "GHOST", "AXIS_NAMES", "CORE_AXES", "pad_extrapolate"]

AXIS_NAMES = ("gap", "rel_speed", "ego_speed", "ego_accel")
CORE_AXES = 3   # gap, rel_speed, ego_speed: every grid has them; ego_accel is the optional fourth
GHOST = 3  # WENO5 needs 3 values each side; first-order upwind uses 1 of them


@dataclass(frozen=True)
class GridSpec:
    """Uniform grid over (gap m, rel_speed m/s, ego_speed m/s[, ego_accel m/s^2]): bounds and counts per axis."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    n: tuple[int, ...]
    # Gap-axis grading beta in (0, 1]: the gap spacing at lo is beta x the uniform spacing and
    # grows linearly to (2 - beta) x at hi (1.0 = uniform). The solver works on a uniform
    # computational coordinate and maps it (grid.py), so small gaps, where the controller
    # switches within ~1.5 m at standstill, get finer cells without more points.
    gap_grading: float = 1.0

    def __post_init__(self) -> None:
        lo = tuple(float(x) for x in self.lo)
        hi = tuple(float(x) for x in self.hi)
        n = tuple(int(x) for x in self.n)
        if not (len(lo) == len(hi) == len(n)) or len(n) not in (CORE_AXES, len(AXIS_NAMES)):
            raise ValueError(f"grid needs the axes {AXIS_NAMES[:CORE_AXES]} or {AXIS_NAMES}, "
                             f"got lo={self.lo}, hi={self.hi}, n={self.n}")
        for name, a, b, m, raw in zip(AXIS_NAMES, lo, hi, n, self.n):
            if not (math.isfinite(a) and math.isfinite(b) and a < b):
                raise ValueError(f"grid.{name}: need finite lo < hi, got [{a}, {b}]")
            if m != raw or m < 7:
                raise ValueError(f"grid.{name}: n must be an integer >= 7 (WENO5 stencil), got {raw!r}")
        beta = self.gap_grading
        if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not (0.0 < beta <= 1.0):
            raise ValueError(f"grid.gap_grading must be a number in (0, 1], got {beta!r}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "gap_grading", float(beta))

    @property
    def ndim(self) -> int:
        """3 (gap, rel_speed, ego_speed) or 4 (+ ego_accel)."""
        return len(self.n)

    @property
    def names(self) -> tuple[str, ...]:
        return AXIS_NAMES[:self.ndim]

    @property
    def spacing(self) -> tuple[float, ...]:
        """Computational spacing per axis (the gap's is the uniform one even when graded)."""
        return tuple((b - a) / (m - 1) for a, b, m in zip(self.lo, self.hi, self.n))

    @property
    def size(self) -> int:
        return math.prod(self.n)

    def to_meta(self) -> dict[str, Any]:
        meta: dict[str, Any] = {name: [a, b, m] for name, a, b, m in zip(AXIS_NAMES, self.lo, self.hi, self.n)}
        if self.gap_grading != 1.0:
            meta["gap_grading"] = self.gap_grading
        return meta


@dataclass(frozen=True)
class Grid:
    """Physical axes plus the uniform computational spacing the derivatives use.

    With ``gap_grading`` beta < 1 the gap axis is the image of a uniform coordinate
    xi in [lo, hi] under gap(xi) = lo + L (beta s + (1 - beta) s^2), s = (xi - lo) / L:
    derivatives are taken in xi and the gap rate is divided by gap'(xi)
    (``gap_metric``), the usual change of variables; beta = 1 is the identity.
    """

    spec: GridSpec
    axes: tuple[np.ndarray, ...]
    spacing: tuple[float, ...]
    gap_metric: np.ndarray  # d gap / d xi at each gap grid point (ones when uniform)

    @classmethod
    def from_spec(cls, spec: GridSpec) -> "Grid":
        axes = [np.linspace(a, b, m) for a, b, m in zip(spec.lo, spec.hi, spec.n)]
        beta = spec.gap_grading
        lo, hi = spec.lo[0], spec.hi[0]
        s = (axes[0] - lo) / (hi - lo)
        metric = beta + 2.0 * (1.0 - beta) * s
        if beta != 1.0:
            axes[0] = _graded(s, lo, hi, beta)
            axes[0][-1] = hi
        return cls(spec, tuple(axes), spec.spacing, metric)

    def gap_ghost_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Extrapolation weights of the gap ghosts, *linear in the physical gap*.

        V[-k] = V[0] - w_lo[k-1] (V[1] - V[0]) and V[n-1+k] = V[n-1] + w_hi[k-1] (V[n-1] - V[n-2]),
        with the ghost positions on the continued map gap(xi). Uniform: w = k. Keeping the
        extrapolation affine in the gap (not in xi) keeps V = gap - c exact at both faces.
        """
        n, beta, lo, hi = self.spec.n[0], self.spec.gap_grading, self.spec.lo[0], self.spec.hi[0]
        k = np.arange(1, GHOST + 1, dtype=np.float64)
        if beta == 1.0:
            return k.copy(), k.copy()
        ds = 1.0 / (n - 1)
        g = lambda s: _graded(np.asarray(s, dtype=np.float64), lo, hi, beta)  # noqa: E731
        g0, g1 = g(0.0), g(ds)
        gn, gm = g(1.0), g(1.0 - ds)
        w_lo = (g0 - g(-k * ds)) / (g1 - g0)
        w_hi = (g(1.0 + k * ds) - gn) / (gn - gm)
        return w_lo, w_hi

    @property
    def shape(self) -> tuple[int, ...]:
        return self.spec.n

    @property
    def ndim(self) -> int:
        return self.spec.ndim

    @property
    def size(self) -> int:
        return self.spec.size

    def mesh(self) -> tuple[np.ndarray, ...]:
        """Full coordinate arrays (gap, rel_speed, ego_speed[, ego_accel]), indexing 'ij'."""
        return tuple(np.meshgrid(*self.axes, indexing="ij"))

    def ghost_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis ghost weights, shape (ndim, GHOST) each: the gap's from gap_ghost_weights, k elsewhere."""
        k = np.arange(1, GHOST + 1, dtype=np.float64)
        w_lo, w_hi = np.tile(k, (self.ndim, 1)), np.tile(k, (self.ndim, 1))
        w_lo[0], w_hi[0] = self.gap_ghost_weights()
        return w_lo, w_hi


def pad_extrapolate(v: np.ndarray, ghost: int = GHOST, out: np.ndarray | None = None,
                    gap_weights: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Copy `v` into an array with `ghost` extra layers per face, filled by linear extrapolation.

    Faces are filled axis after axis, so edges and corners extrapolate the already
    extrapolated layers (consistent with a tensor-product linear extension).
    `gap_weights` (Grid.gap_ghost_weights) replaces the weights k = 1..ghost on axis 0.
    """
    shape = tuple(s + 2 * ghost for s in v.shape)
    if out is None:
        out = np.zeros(shape, dtype=np.float64)  # zeros: ghost slabs are read before all are set
    elif out.shape != shape:
        raise ValueError(f"out has shape {out.shape}, need {shape}")
    g = ghost
    inner = tuple(slice(g, g + s) for s in v.shape)
    out[inner] = v
    for ax, n in enumerate(v.shape):
        def sl(i: int) -> tuple:
            idx: list[slice | int] = [slice(None)] * v.ndim
            idx[ax] = i
            return tuple(idx)
        first, second = out[sl(g)], out[sl(g + 1)]
        last, before = out[sl(g + n - 1)], out[sl(g + n - 2)]
        lo_slope = second - first
        hi_slope = last - before
        for k in range(1, g + 1):
            w_lo = gap_weights[0][k - 1] if (ax == 0 and gap_weights is not None) else k
            w_hi = gap_weights[1][k - 1] if (ax == 0 and gap_weights is not None) else k
            out[sl(g - k)] = first - w_lo * lo_slope
            out[sl(g + n - 1 + k)] = last + w_hi * hi_slope
    return out


def _graded(s: np.ndarray, lo: float, hi: float, beta: float) -> np.ndarray:
    """gap(s) = lo + L (beta s + (1 - beta) s^2), s in [0, 1] (continued smoothly for the ghosts)."""
    return lo + (hi - lo) * (beta * s + (1.0 - beta) * s * s)
