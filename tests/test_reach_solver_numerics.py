"""Building blocks of the solver: ghost cells, derivatives, Hamiltonian, kernels, closed form."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from offline_reach.solver.closed_form import both_brake_value
from offline_reach.solver.derivatives import upwind1, weno5
from offline_reach.solver.dissipation import cfl_time_step, global_lax_friedrichs, local_lax_friedrichs
from offline_reach.solver.grid import GHOST, Grid, pad_extrapolate
from offline_reach.solver.hamiltonian import hamiltonian
from offline_reach.solver.kernels import pad_extrapolate_nb, padded_empty, padded_strides
from offline_reach.tables.config import GridSpec, load_reach_config
from offline_reach.tables.solve import target_values
from offline_reach.solver.stepper import make_stepper

SMALL = GridSpec((0.0, -10.0, 0.0), (60.0, 10.0, 30.0), (13, 11, 12))


def _interior(vp: np.ndarray) -> tuple[slice, ...]:
    return tuple(slice(GHOST, s - GHOST) for s in vp.shape)


def test_linear_extrapolation_is_exact_for_affine_values() -> None:
    grid = Grid.from_spec(SMALL)
    g, r, e = grid.mesh()
    v = 2.0 * g - 3.0 * r + 0.5 * e + 1.0
    vp = pad_extrapolate(v)
    dx = grid.spacing
    # an affine function on the padded lattice
    ax = [np.arange(-GHOST, n + GHOST) * d + lo for n, d, lo in zip(grid.shape, dx, SMALL.lo)]
    G, R, E = np.meshgrid(*ax, indexing="ij")
    np.testing.assert_allclose(vp, 2.0 * G - 3.0 * R + 0.5 * E + 1.0, atol=1e-10)


def _pad_nb(v: np.ndarray, out: np.ndarray, gap_lo: np.ndarray, gap_hi: np.ndarray) -> None:
    """The compiled fill on flat arrays, k = 1..GHOST on every axis but the gap's."""
    k = np.tile(np.arange(1.0, GHOST + 1), (v.ndim, 1))
    w_lo, w_hi = k.copy(), k.copy()
    w_lo[0], w_hi[0] = gap_lo, gap_hi
    pad_extrapolate_nb(v.reshape(-1), out.reshape(-1), w_lo, w_hi, v.shape, padded_strides(v.shape))


@pytest.mark.parametrize("shape", [(9, 8, 10), (7, 8, 6, 9)])
def test_compiled_padding_matches_numpy_on_faces(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(1)
    v = rng.normal(size=shape).astype(np.float32)  # the compiled path runs in float32
    ref = pad_extrapolate(v)
    out = padded_empty(v.shape)
    _pad_nb(v, out, np.arange(1.0, GHOST + 1), np.arange(1.0, GHOST + 1))
    g = GHOST
    for ax in range(v.ndim):  # face ghosts: ghost along one axis, interior along the others
        idx = [slice(g, s - g) for s in ref.shape]
        for side in (slice(0, g), slice(ref.shape[ax] - g, None)):
            idx[ax] = side
            np.testing.assert_allclose(out[tuple(idx)], ref[tuple(idx)], atol=1e-5)
    np.testing.assert_array_equal(out[_interior(out)], v)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_weno5_is_exact_for_cubics_and_upwind1_for_lines(axis: int) -> None:
    grid = Grid.from_spec(SMALL)
    x = grid.mesh()[axis]
    exact = 0.03 * x**2 - 0.4 * x + 1.0  # derivative of _pad_poly's cubic
    left, right = weno5(_pad_poly(grid, axis, "cubic"), axis, grid.spacing[axis])
    np.testing.assert_allclose(left, exact, atol=1e-9)
    np.testing.assert_allclose(right, exact, atol=1e-9)
    lin_l, lin_r = upwind1(_pad_poly(grid, axis, "line"), axis, grid.spacing[axis])
    np.testing.assert_allclose(lin_l, 3.0, atol=1e-12)
    np.testing.assert_allclose(lin_r, 3.0, atol=1e-12)


def _pad_poly(grid: Grid, axis: int, kind: str) -> np.ndarray:
    """The polynomial evaluated on the padded lattice itself (no extrapolation error)."""
    ax = [np.arange(-GHOST, n + GHOST) * d + lo for n, d, lo in zip(grid.shape, grid.spacing, grid.spec.lo)]
    x = np.meshgrid(*ax, indexing="ij")[axis]
    return 0.01 * x**3 - 0.2 * x**2 + x if kind == "cubic" else 3.0 * x - 2.0


def test_weno5_converges_at_high_order_on_smooth_data() -> None:
    errs = []
    for n in (21, 41):
        x = np.linspace(0.0, 1.0, n)
        h = x[1] - x[0]
        xp = np.arange(-GHOST, n + GHOST) * h
        vp = np.sin(2 * np.pi * xp)
        left, right = weno5(vp, 0, h)
        exact = 2 * np.pi * np.cos(2 * np.pi * x)
        errs.append(max(np.max(np.abs(left - exact)), np.max(np.abs(right - exact))))
    order = np.log2(errs[0] / errs[1])
    assert order > 4.0, (errs, order)


def test_hamiltonian_matches_brute_force_over_controls_and_disturbances() -> None:
    cfg = load_reach_config("both_brake").replace(grid=SMALL)
    grid = Grid.from_spec(SMALL)
    dyn = cfg.dynamics.on_grid(grid)
    rng = np.random.default_rng(2)
    p = [rng.normal(size=grid.shape) for _ in range(3)]
    h = hamiltonian(dyn, *p)
    veh, dist = cfg.ecu.vehicle, cfg.ecu.disturbance
    e = np.broadcast_to(grid.axes[2], grid.shape)
    v_lead = np.broadcast_to(grid.axes[1][:, None] + grid.axes[2][None, :], grid.shape)
    best = np.full(grid.shape, -np.inf)
    for u in np.linspace(veh.u_min, veh.u_max, 9):
        a = np.where(e <= 0, max(u, 0.0), u)
        worst = np.full(grid.shape, np.inf)
        for d in np.linspace(dist.d_min, dist.d_max, 9):
            dl = np.where(v_lead > 0, d, max(d, 0.0))
            f = (np.maximum(v_lead, 0) - e, dl - a, a)
            worst = np.minimum(worst, p[0] * f[0] + p[1] * f[1] + p[2] * f[2])
        best = np.maximum(best, worst)
    np.testing.assert_allclose(h, best, atol=1e-9)


def test_local_dissipation_is_smaller_and_allows_no_smaller_step() -> None:
    cfg = load_reach_config("paper").replace(grid=SMALL)
    grid = Grid.from_spec(SMALL)
    dyn = cfg.dynamics.on_grid(grid)
    glob = global_lax_friedrichs(dyn)
    loc = local_lax_friedrichs(dyn)
    for a_g, a_l in zip(glob, loc):
        assert np.all(a_l <= a_g + 1e-12) and np.max(a_l) == pytest.approx(a_g)
    assert cfl_time_step(loc, grid.spacing, 0.75) >= cfl_time_step(glob, grid.spacing, 0.75)
    assert cfl_time_step(glob, grid.spacing, 0.5) == pytest.approx(cfl_time_step(glob, grid.spacing, 0.75) * 2 / 3)


@pytest.mark.parametrize("scheme", ["weno5_rk3", "upwind1_euler"])
@pytest.mark.parametrize("dissipation", ["global", "local"])
@pytest.mark.parametrize("profile", ["paper", "both_brake"])
def test_compiled_step_matches_numpy_reference(scheme: str, dissipation: str, profile: str) -> None:
    base = load_reach_config(profile).replace(grid=SMALL, scheme=scheme, dissipation=dissipation)
    grid = Grid.from_spec(SMALL)
    dyn = base.dynamics.on_grid(grid)
    g, r, e = grid.mesh()
    v = target_values(base, grid) + 3.0 * np.sin(0.3 * r) * np.cos(0.2 * e) - 0.01 * (g - 30.0) ** 2
    fast, dt_fast = make_stepper(base.settings, dyn, grid, compiled=True)
    ref, dt_ref = make_stepper(base.settings, dyn, grid, compiled=False)
    assert dt_fast == dt_ref
    a, b = fast(v, dt_fast), ref(v, dt_ref)
    assert np.max(np.abs(a - v)) > 1e-3  # the step does something
    # the compiled path is float32: |V| <= ~150 here, so agreement to ~1e-4 m is rounding
    np.testing.assert_allclose(a, b, atol=2e-4, rtol=0)
    assert np.all(b <= v + 1e-12)  # the tube only lowers V


def _simulate_both_brake(gap: float, rel: float, ego: float, horizon: float, h: float) -> float:
    """Independent check: fine explicit integration of both braking (distance/headway)."""
    cfg = load_config("original_distance")
    b_e, b_l = -cfg.vehicle.u_min, -cfg.disturbance.d_min
    ve, vl = ego, max(ego + rel, 0.0)
    dt = 1e-4
    best = gap - h * ve
    for _ in range(int(round(horizon / dt))):
        ve_n, vl_n = max(ve - b_e * dt, 0.0), max(vl - b_l * dt, 0.0)
        gap += 0.5 * ((vl + vl_n) - (ve + ve_n)) * dt
        ve, vl = ve_n, vl_n
        best = min(best, gap - h * ve)
    return best


@pytest.mark.parametrize("state", [(30.0, -10.0, 25.0), (10.0, 0.0, 20.0), (50.0, 5.0, 30.0), (5.0, -8.0, 8.0),
                                   (20.0, -15.0, 5.0), (40.0, 12.0, 33.0)])
@pytest.mark.parametrize("profile", ["original_distance", "original_headway"])
def test_closed_form_matches_simulation(state: tuple[float, float, float], profile: str) -> None:
    cfg = load_config(profile)
    got = float(both_brake_value(cfg, *state, horizon_s=4.0))
    want = _simulate_both_brake(*state, horizon=4.0, h=cfg.criterion.h)
    assert got == pytest.approx(want, abs=2e-3)


def test_graded_gap_ghosts_are_affine_in_the_physical_gap() -> None:
    spec = GridSpec(SMALL.lo, SMALL.hi, SMALL.n, gap_grading=0.4)
    grid = Grid.from_spec(spec)
    g, r, e = grid.mesh()
    v = 2.0 * g - r + 0.3 * e
    w_lo, w_hi = grid.gap_ghost_weights()
    vp = pad_extrapolate(v, gap_weights=(w_lo, w_hi))
    fast = padded_empty(v.shape, np.float64)
    _pad_nb(v, fast, w_lo, w_hi)
    s = np.arange(-GHOST, spec.n[0] + GHOST) / (spec.n[0] - 1)
    g_cont = spec.lo[0] + (spec.hi[0] - spec.lo[0]) * (0.4 * s + 0.6 * s * s)  # the continued map
    inner = (slice(GHOST, -GHOST), slice(GHOST, -GHOST))
    for arr in (vp, fast):
        col = arr[(slice(None),) + inner]  # gap ghosts at interior rel/ego
        want = 2.0 * g_cont[:, None, None] - r[0][None] + 0.3 * e[0][None]
        np.testing.assert_allclose(col, want, atol=1e-9)
    assert np.allclose(grid.gap_metric, 0.4 + 1.2 * np.linspace(0.0, 1.0, spec.n[0]))  # d gap / d xi
