"""The solver API in hj_reachability's style: settings made of values, solve() on any dynamics.

* presets reproduce the old string-selected schemes bit for bit (numpy path: digests of the
  values the old code produced; compiled path: a frozen copy of the old string dispatch);
* a custom dynamics object goes through solve() and meets its closed form;
* the compiled path refuses custom callables, the numpy path takes them;
* the package exports the API without importing numba or scipy up front.
"""

from __future__ import annotations

import dataclasses
import hashlib
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

import offline_reach
from offline_reach.solver.derivatives import weno5
from offline_reach.solver.dissipation import cfl_time_step, global_lax_friedrichs, local_lax_friedrichs
from offline_reach.solver.dynamics import BothBrakeDynamics, GridDynamics
from offline_reach.solver.grid import Grid, GridSpec
from offline_reach.solver.hamiltonian import identity
from offline_reach.tables.config import load_reach_config
from offline_reach.tables.solve import solve_config, target_values
from offline_reach.solver.settings import SolverSettings
from offline_reach.solver.solve import solve
from offline_reach.solver.time_integration import tvd_rk3

SMALL = GridSpec((0.0, -10.0, 0.0), (60.0, 10.0, 30.0), (13, 11, 12))

# sha256 of V (float64 bytes) after the old code's `solve(cfg)` with `scheme:` / `dissipation:`
# strings and `backend: numpy`, on SMALL, T = 1 s (12 steps); recorded before the schemes
# became values. The numpy path is IEEE float64 throughout, so these are exact everywhere.
OLD_NUMPY_DIGESTS = {
    ("paper", "weno5_rk3", "local"): "cd6a368ecc69caebb435f304e3db5606b26e1e5ad97e3ca4e46eaa9617563973",
    ("paper", "weno5_rk3", "global"): "8aae649d834bce5052bed738970b744603ad01995f923bd8d0547fcf4bf1ca41",
    ("paper", "upwind1_euler", "local"): "2a3b33575fbd17de94e52682142f8bf3bd0d5b754c14bb098a48f508fb2db9b3",
    ("paper", "upwind1_euler", "global"): "fe53ab18d95e138bdd75bb2139f5ef67a722d69bd618c3b2da28ac46b7d8832f",
    ("both_brake", "weno5_rk3", "local"): "2333be33603c7723ff0bcbbb35c614a0de4f9230868df25cc7d818226ec92124",
    ("both_brake", "weno5_rk3", "global"): "d2a1050548fb7eb2e4abeb253df9bae0f1620d4dd970b26c6fa11fd7ddd76677",
    ("both_brake", "upwind1_euler", "local"): "2678a051f9f684b33101b8f076ac0fb7084e47709ae2c7c8950056e429f3c6d6",
    ("both_brake", "upwind1_euler", "global"): "cf1c479d0f43dc6ebdedb9a93027b3cd5bdd87be9071d9fece25195fc9e06267",
}
PRESETS = {"weno5_rk3": SolverSettings.weno5_rk3, "upwind1_euler": SolverSettings.upwind_euler}
DISSIPATION = {"local": local_lax_friedrichs, "global": global_lax_friedrichs}


def _preset_solve(profile: str, scheme: str, dissipation: str, compiled: bool):
    cfg = load_reach_config(profile).replace(grid=SMALL, horizon_s=1.0, conv_tol=None)
    # the digests were recorded with the study's 0.1 s lag (the paper profile before its velocity loop)
    cfg = cfg.replace(ecu=dataclasses.replace(cfg.ecu, vehicle=dataclasses.replace(cfg.ecu.vehicle, tau=0.1)))
    grid = Grid.from_spec(SMALL)
    settings = PRESETS[scheme](dissipation=DISSIPATION[dissipation])
    return cfg, grid, solve(settings, cfg.dynamics, grid, target_values(cfg, grid), 1.0, compiled=compiled,
                            progress=False)


@pytest.mark.parametrize("key", sorted(OLD_NUMPY_DIGESTS))
def test_presets_reproduce_the_old_string_schemes_on_the_numpy_path(key: tuple[str, str, str]) -> None:
    _cfg, _grid, res = _preset_solve(*key, compiled=False)
    assert res.steps == 12
    assert hashlib.sha256(res.value.tobytes()).hexdigest() == OLD_NUMPY_DIGESTS[key]


def _old_string_stepper(scheme: str, dissipation: str, dyn: GridDynamics, grid: Grid):
    """Frozen copy of the compiled stepper as it picked kernels by name (cap = 0: the tube)."""
    from offline_reach.solver.kernels import (pad_extrapolate_nb, padded_empty, padded_strides, stage_upwind1_nb,
                                              stage_weno5_nb)

    mags = dyn.partial_max_magnitudes()
    local = dissipation == "local"
    alpha = tuple(np.ascontiguousarray(m) for m in mags) if local else tuple(float(np.max(m)) for m in mags)
    f32 = np.float32
    # the kernels take flat arrays, for any number of axes
    vp, v1, v2 = padded_empty(grid.shape, f32).reshape(-1), np.empty(grid.size, f32), np.empty(grid.size, f32)
    inv_dx = np.array([1.0 / dx for dx in grid.spacing], dtype=f32)
    alpha_g = np.zeros(3, f32) if local else np.array(alpha, dtype=f32)
    arrays = tuple(np.ascontiguousarray(a, dtype=f32).reshape(-1) for a in
                   (dyn.gap_rate, dyn.lead_lo, dyn.lead_hi, dyn.ego_lo, dyn.ego_hi, dyn.gap_scale))
    none = np.zeros(0, f32)   # no axis past the third
    shape, pstride = grid.shape, padded_strides(grid.shape)
    args = (*arrays, none, none, alpha_g, inv_dx, f32(1.0 if local else 0.0), f32(0.0), shape, pstride)
    stage = stage_weno5_nb if scheme.startswith("weno5") else stage_upwind1_nb
    w_lo, w_hi = grid.ghost_weights()

    def pad(src: np.ndarray) -> None:
        pad_extrapolate_nb(src, vp, w_lo, w_hi, shape, pstride)

    def step(v: np.ndarray, dt: float) -> np.ndarray:
        v, h, out = np.ascontiguousarray(v, dtype=f32).reshape(-1), f32(dt), np.empty(grid.size, f32)
        pad(v)
        if not scheme.endswith("rk3"):
            stage(vp, v, out, f32(0.0), f32(1.0), h, *args)
            return out.reshape(shape)
        stage(vp, v, v1, f32(0.0), f32(1.0), h, *args)
        pad(v1)
        stage(vp, v, v2, f32(0.75), f32(0.25), h, *args)
        pad(v2)
        stage(vp, v, out, f32(1.0 / 3.0), f32(2.0 / 3.0), h, *args)
        return out.reshape(shape)

    return step, cfl_time_step(alpha, grid.spacing, 0.75)


@pytest.mark.parametrize("scheme", ["weno5_rk3", "upwind1_euler"])
@pytest.mark.parametrize("dissipation", ["local", "global"])
@pytest.mark.parametrize("profile", ["paper", "both_brake"])
def test_presets_reproduce_the_old_string_schemes_on_the_compiled_path(profile: str, scheme: str,
                                                                       dissipation: str) -> None:
    cfg, grid, res = _preset_solve(profile, scheme, dissipation, compiled=True)
    step, dt_cfl = _old_string_stepper(scheme, dissipation, cfg.dynamics.on_grid(grid), grid)
    assert dt_cfl == res.dt
    v, t = target_values(cfg, grid), 0.0
    while t < 1.0 * (1 - 1e-12):
        dt = min(dt_cfl, 1.0 - t)
        v, t = step(v, dt), t + dt
    np.testing.assert_array_equal(res.value, np.asarray(v, dtype=np.float64))


def test_solve_config_is_solve_with_the_configs_values() -> None:
    cfg = load_reach_config("both_brake").replace(grid=SMALL, horizon_s=0.5, scheme="upwind1_euler",
                                                  dissipation="global")
    assert cfg.settings == SolverSettings.upwind_euler(dissipation=global_lax_friedrichs)
    assert cfg.dynamics == BothBrakeDynamics(cfg.ecu) and cfg.compiled
    grid = Grid.from_spec(SMALL)
    direct = solve(cfg.settings, cfg.dynamics, grid, target_values(cfg, grid), 0.5, progress=False)
    np.testing.assert_array_equal(solve_config(cfg, progress=False).value, direct.value)


@dataclass(frozen=True)
class CruisingPair:
    """A custom model: both cars hold their speeds, so gap' = rel and nothing else moves.

    V(z) = min over t in [0, T] of gap + rel t = gap + min(0, rel) T exactly (distance target),
    and the backward reachable *set* (no tube restriction) is gap + rel T.
    """

    def on_grid(self, grid: Grid) -> GridDynamics:
        rel = np.broadcast_to(grid.axes[1][:, None], grid.shape[1:])
        zero2, zero3 = np.zeros(grid.shape[1:]), np.zeros(grid.shape)
        return GridDynamics(np.ascontiguousarray(rel, dtype=np.float64), zero2, zero2.copy(), zero3, zero3.copy(),
                            np.ones(grid.shape[0]))


@pytest.mark.parametrize("compiled", [True, False])
def test_a_custom_dynamics_object_meets_its_closed_form(compiled: bool) -> None:
    grid = Grid.from_spec(GridSpec((0.0, -5.0, 0.0), (60.0, 5.0, 10.0), (31, 21, 7)))
    g, r, _e = grid.mesh()
    tol = 2e-4 if compiled else 1e-9   # float32 rounding on the compiled path
    tube = solve(SolverSettings.weno5_rk3(), CruisingPair(), grid, g, 2.0, compiled=compiled, progress=False)
    np.testing.assert_allclose(tube.value, g + np.minimum(r, 0.0) * 2.0, atol=tol, rtol=0)
    brs = solve(SolverSettings.weno5_rk3(postprocess=identity), CruisingPair(), grid, g, 2.0, compiled=compiled,
                progress=False)
    np.testing.assert_allclose(brs.value, g + r * 2.0, atol=tol, rtol=0)
    assert tube.t_reached == pytest.approx(2.0) and tube.dt == pytest.approx(0.75 * 2.0 / 5.0)


def test_custom_callables_run_on_the_numpy_path_and_are_refused_compiled() -> None:
    cfg = load_reach_config("both_brake").replace(grid=SMALL, horizon_s=0.5)
    grid = Grid.from_spec(SMALL)
    calls: list[int] = []

    def my_weno(vp: np.ndarray, axis: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
        calls.append(axis)
        return weno5(vp, axis, dx)

    def my_rk3(v: np.ndarray, rate, dt: float) -> np.ndarray:
        return tvd_rk3(v, rate, dt)

    custom = SolverSettings(derivative=my_weno, integrator=my_rk3)
    values = target_values(cfg, grid)
    got = solve(custom, cfg.dynamics, grid, values, 0.5, compiled=False, progress=False)
    want = solve(SolverSettings.weno5_rk3(), cfg.dynamics, grid, values, 0.5, compiled=False, progress=False)
    np.testing.assert_array_equal(got.value, want.value)
    assert len(calls) == 3 * 3 * got.steps   # 3 axes x 3 RK stages per step
    with pytest.raises(TypeError, match="compiled=False"):
        solve(custom, cfg.dynamics, grid, values, 0.5, progress=False)


def test_settings_and_solve_check_their_arguments() -> None:
    with pytest.raises(ValueError, match="cfl"):
        SolverSettings(cfl=0.9)
    with pytest.raises(TypeError, match="derivative"):
        SolverSettings(derivative="weno5")  # type: ignore[arg-type]  # the test passes the wrong type on purpose
    assert SolverSettings() == SolverSettings.weno5_rk3()
    assert SolverSettings.weno5_rk3().describe() == "weno5_rk3/local_lax_friedrichs/cfl=0.75"
    assert SolverSettings.upwind_euler(dissipation=global_lax_friedrichs, cfl=0.5).describe() == \
        "upwind1_euler/global_lax_friedrichs/cfl=0.5"
    grid = Grid.from_spec(SMALL)
    dyn = BothBrakeDynamics(load_reach_config("both_brake").ecu)
    with pytest.raises(ValueError, match="shape"):
        solve(SolverSettings(), dyn, grid, np.zeros((3, 3, 3)), 1.0, progress=False)
    with pytest.raises(ValueError, match="horizon"):
        solve(SolverSettings(), dyn, grid, np.zeros(grid.shape), 0.0, progress=False)
    with pytest.raises(ValueError, match="GridDynamics.gap_rate has shape"):
        solve(SolverSettings(), dyn.on_grid(Grid.from_spec(GridSpec(SMALL.lo, SMALL.hi, (13, 11, 9)))), grid,
              np.zeros(grid.shape), 1.0, progress=False)


def test_ctrl_c_in_a_progress_callback_stops_the_solve() -> None:
    cfg = load_reach_config("both_brake").replace(grid=SMALL, horizon_s=2.0)
    seen: list[float] = []

    def interrupt(frac: float, label: str) -> None:
        seen.append(frac)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        solve_config(cfg, progress=interrupt)
    assert len(seen) == 3


def test_the_package_exports_the_api_lazily() -> None:
    assert offline_reach.SolverSettings is SolverSettings and offline_reach.solve is solve
    for name in offline_reach.__all__:
        assert getattr(offline_reach, name) is not None, name
    with pytest.raises(AttributeError):
        offline_reach.no_such_name  # noqa: B018
    code = "import sys, offline_reach, offline_reach.cli; print(sorted({'numba', 'scipy'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
