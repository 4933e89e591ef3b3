"""One time step V(tau) -> V(tau + dt) for a :class:`SolverSettings`: compiled or numpy reference.

* compiled (the default): the fused numba stage kernels (kernels.py), in float32, one pass
  per Runge-Kutta stage. The kernel comes from the derivative value, the stage coefficients
  from the integrator, the local/global blend from the dissipation and the cap from the
  postprocessor, so nothing here looks at a scheme's name.
* reference (``compiled=False``): numpy in float64, built from the settings' callables
  (derivative, dissipation, postprocess, integrator) exactly as hj_reachability composes
  them; any callables of the documented shapes work here.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from offline_reach.solver.derivatives import UpwindScheme
from offline_reach.solver.dissipation import Alphas, LaxFriedrichs, cfl_time_step
from offline_reach.solver.dynamics import GridDynamics
from offline_reach.solver.grid import Grid, pad_extrapolate
from offline_reach.solver.hamiltonian import Postprocess, lax_friedrichs
from offline_reach.solver.settings import SolverSettings
from offline_reach.solver.time_integration import Rate, TimeIntegrator

__all__ = ["Stepper", "make_stepper", "reference_rate"]

Stepper = Callable[[np.ndarray, float], np.ndarray]

_F32_MAX = float(np.finfo(np.float32).max)   # 'no cap' for the kernels (fastmath assumes no inf)


def make_stepper(settings: SolverSettings, dyn: GridDynamics, grid: Grid,
                 compiled: bool = True) -> tuple[Stepper, float]:
    """The step function and the CFL step (fixed per solve: f and alpha do not depend on V)."""
    alpha = settings.dissipation(dyn)
    dt = cfl_time_step(alpha, grid.spacing, settings.cfl)
    if compiled:
        return _compiled_stepper(settings, dyn, grid, alpha), dt
    rate = reference_rate(settings, dyn, grid, alpha)
    integrate = settings.integrator
    return (lambda v, h: integrate(v, rate, h)), dt


def reference_rate(settings: SolverSettings, dyn: GridDynamics, grid: Grid, alpha: Alphas) -> Rate:
    """The numpy tube rate V -> postprocess(H_LF(V)) with the settings' derivative."""
    weights = grid.gap_ghost_weights()
    derivative, postprocess = settings.derivative, settings.postprocess

    def rate(v: np.ndarray) -> np.ndarray:
        vp = pad_extrapolate(v, gap_weights=weights)
        left, right = zip(*(derivative(vp, ax, grid.spacing[ax]) for ax in range(grid.ndim)))
        return postprocess(lax_friedrichs(dyn, left, right, alpha))

    return rate


def _require(settings: SolverSettings, field: str, kind: type) -> Any:
    value = getattr(settings, field)
    if not isinstance(value, kind):
        raise TypeError(f"the compiled solver needs an offline_reach {kind.__name__} as {field}, got {value!r}; "
                        f"solve it with compiled=False (the numpy reference path) instead")
    return value


def _compiled_stepper(settings: SolverSettings, dyn: GridDynamics, grid: Grid, alpha: Alphas) -> Stepper:
    """Fused compiled stages in float32 (kernels.py); returns a fresh array per step."""
    derivative = _require(settings, "derivative", UpwindScheme)
    integrator = _require(settings, "integrator", TimeIntegrator)
    dissipation = _require(settings, "dissipation", LaxFriedrichs)
    postprocess = _require(settings, "postprocess", Postprocess)
    from offline_reach.solver.kernels import pad_extrapolate_nb, padded_empty, padded_strides

    stage = derivative.stage_kernel()
    f32 = np.float32
    shape = tuple(int(n) for n in grid.shape)
    pstride = padded_strides(shape)
    vp = padded_empty(shape, f32)
    vp_flat = vp.reshape(-1)
    work = np.empty(grid.size, f32)
    inv_dx = np.array([1.0 / dx for dx in grid.spacing], dtype=f32)
    local = dissipation.local
    alpha_g = np.zeros(grid.ndim, f32) if local else np.array([float(a) for a in alpha], dtype=f32)
    n_extra = grid.ndim - 3
    extra = [np.zeros(0, f32) if x is None else x.reshape(n_extra, -1)
             for x in (dyn.extra_lo, dyn.extra_hi)]
    # the kernel takes flat arrays (C order): it is written once for any number of axes
    arrays = tuple(np.ascontiguousarray(a, dtype=f32).reshape(-1)
                   for a in (dyn.gap_rate, dyn.lead_lo, dyn.lead_hi, dyn.ego_lo, dyn.ego_hi, dyn.gap_scale))
    arrays += tuple(np.ascontiguousarray(x, dtype=f32).reshape(-1) for x in extra)
    args = (*arrays, alpha_g, inv_dx, f32(1.0 if local else 0.0), f32(min(postprocess.cap, _F32_MAX)), shape, pstride)
    coefficients = [(f32(c0), f32(c1)) for c0, c1 in integrator.stages]
    last = len(coefficients) - 1
    w_lo, w_hi = grid.ghost_weights()

    def step(v: np.ndarray, dt: float) -> np.ndarray:
        v = np.ascontiguousarray(v, dtype=f32).reshape(-1)
        h = f32(dt)
        out = np.empty(grid.size, f32)
        src = v
        for k, (c0, c1) in enumerate(coefficients):
            # a stage reads only the padded copy of its input and v, so `work` can be both
            dst = out if k == last else work
            pad_extrapolate_nb(src, vp_flat, w_lo, w_hi, shape, pstride)
            stage(vp_flat, v, dst, c0, c1, h, *args)
            src = dst
        return out.reshape(shape)

    return step
