"""Whole solves: accuracy vs the closed form, options, stopping, boundaries, fs_ecu wiring, tables.

Tolerances come from the grid-refinement study in docs/offline_reach_solver.md
(both-brake, T = 4 s, WENO5/RK3 local LF: mean |err| 0.096 / 0.056 / 0.028 /
0.016 m at 31^3 / 41^3 / 61^3 / 81^3; upwind1/Euler 0.87 / 0.69 / 0.53 / 0.42 m).
Each bound leaves ~20-40 % headroom over the measured figure, so a regression
of the scheme (say a lost order of accuracy) fails them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from fs_ecu.model.controller import FallbackParams, controller_command
from fs_ecu.model.table import SafetyTable, TableError
from fs_ecu.model.vehicle import ego_accel
from offline_reach.solver.closed_form import both_brake_value
from offline_reach.solver.grid import Grid
from offline_reach.tables.config import GridSpec, load_reach_config
from offline_reach.tables.solve import solve_config, to_table

from reach_solver_helpers import both_brake_cfg, closed_form_errors, quiet_solve


def test_both_brake_61_meets_the_accuracy_target() -> None:
    cfg = both_brake_cfg(61)
    res = quiet_solve(cfg)
    mean, wrong, err = closed_form_errors(cfg, res)
    assert mean <= 0.05, mean          # the accuracy target (measured 0.028 m)
    assert wrong <= 0.002, wrong       # the accuracy target (measured 0.011 %)
    assert np.max(np.abs(err)) < 0.3   # measured 0.19 m, at the lead-stop kink
    assert res.t_reached == pytest.approx(4.0) and not res.converged
    assert res.value.dtype == np.float64 and res.value.shape == (61, 61, 61)


def test_both_brake_headway_criterion_41() -> None:
    cfg = both_brake_cfg(41, ecu=load_config("original_headway"))
    mean, wrong, _ = closed_form_errors(cfg, quiet_solve(cfg))
    assert mean <= 0.07 and wrong <= 0.002, (mean, wrong)


def test_refinement_lowers_the_error_at_high_order() -> None:
    coarse, fine = both_brake_cfg(21), both_brake_cfg(41)
    e_coarse = closed_form_errors(coarse, quiet_solve(coarse))[0]
    e_fine = closed_form_errors(fine, quiet_solve(fine))[0]
    assert e_fine < e_coarse / 2.5, (e_coarse, e_fine)  # observed order ~1.8 (kinks limit it)


def test_scheme_and_dissipation_options() -> None:
    weno = both_brake_cfg(41)
    e_weno = closed_form_errors(weno, quiet_solve(weno))[0]
    up = both_brake_cfg(41, scheme="upwind1_euler")
    res_up = quiet_solve(up)
    e_up = closed_form_errors(up, res_up)[0]
    assert e_weno < e_up <= 0.85, (e_weno, e_up)       # measured 0.056 vs 0.69 m
    glob = both_brake_cfg(41, dissipation="global")
    res_g = quiet_solve(glob)
    e_glob = closed_form_errors(glob, res_g)[0]
    assert e_glob <= 0.09, e_glob
    assert res_g.dt <= res_up.dt  # global LF: no larger step than local


def test_numpy_reference_backend_agrees() -> None:
    cfg = both_brake_cfg(15, horizon_s=1.0)
    fast = quiet_solve(cfg)
    ref = quiet_solve(cfg.replace(backend="numpy"))
    assert fast.steps == ref.steps
    np.testing.assert_allclose(fast.value, ref.value, atol=2e-3)


def test_convergence_stops_early_at_the_infinite_horizon_value() -> None:
    cfg = both_brake_cfg(21, horizon_s=60.0, conv_tol=1e-3)
    res = quiet_solve(cfg)
    assert res.converged and res.t_reached < 30.0 and res.max_rate < 1e-3
    # once everyone has stopped (< 15 s here) V no longer changes: compare with T = 60 s
    g, r, e = np.meshgrid(*res.axes, indexing="ij")
    ref = both_brake_value(cfg.ecu, g, r, e, 60.0)
    assert np.mean(np.abs(res.value - ref)) < 0.3
    full = quiet_solve(cfg.replace(horizon_s=5.0, conv_tol=None))
    assert not full.converged and full.t_reached == pytest.approx(5.0)


def test_progress_callable_and_tqdm_bar(capsys: pytest.CaptureFixture[str]) -> None:
    seen: list[tuple[float, str]] = []
    cfg = both_brake_cfg(11, horizon_s=0.5)
    res = solve_config(cfg, progress=lambda *a: seen.append(a))
    assert len(seen) == res.steps and seen[-1][0] == pytest.approx(1.0)
    assert f"steps={res.steps:5d}" in seen[-1][1] and "t=  0.50/0.50 s" in seen[-1][1]
    assert all(b[0] > a[0] for a, b in zip(seen, seen[1:]))
    solve_config(cfg, progress=True)
    err = capsys.readouterr().err
    assert "t=  0.50/0.50 s" in err and "max|dV/dt|" in err and "100.0%" in err
    solve_config(cfg, progress=False)
    assert capsys.readouterr().err == ""


def _fallback_cfg(decel: float, n: int = 41):
    base = load_reach_config("fallback_headway")
    # the fallback brakes at the vehicle's full braking: vary it through u_min; on the study's 0.1 s
    # lag the exponential tail near standstill (v < decel * (tau + hold_s)) is short enough for the
    # both-brake closed form, which brakes at u_min to the stop
    ecu = dataclasses.replace(base.ecu, vehicle=dataclasses.replace(base.ecu.vehicle, u_min=-decel, tau=0.1))
    grid = GridSpec((0.0, -20.0, 0.0), (100.0, 15.0, 35.0), (n, n, n))
    return base.replace(ecu=ecu, grid=grid, horizon_s=4.0, conv_tol=None)


def test_solver_uses_the_fs_ecu_fallback_controller_as_predicted() -> None:
    """The fallback command brakes at `decel` = -u_min (fs_ecu lag model): V = the both-brake closed form."""
    values = {}
    for decel in (3.0, 4.5):
        cfg = _fallback_cfg(decel)
        assert cfg.closed_loop_controller == FallbackParams(decel=decel, tau=0.1, r=30.0, hold_s=0.05)
        res = quiet_solve(cfg)
        braking = dataclasses.replace(cfg.ecu, vehicle=dataclasses.replace(cfg.ecu.vehicle, u_min=-decel))
        g, r, e = np.meshgrid(*res.axes, indexing="ij")
        ref = both_brake_value(braking, g, r, e, 4.0)
        assert np.mean(np.abs(res.value - ref)) < 0.1, decel
        values[decel] = (res.value, ref)
    # harder braking raises V exactly as the closed form says
    got = values[4.5][0] - values[3.0][0]
    want = values[4.5][1] - values[3.0][1]
    assert np.max(want) > 10.0
    assert np.mean(np.abs(got - want)) < 0.1


def test_closed_loop_acceleration_is_the_fs_ecu_controller() -> None:
    cfg = load_reach_config("paper").replace(grid=GridSpec((0, -20, 0), (160, 15, 35), (9, 8, 8)))
    grid = Grid.from_spec(cfg.grid)
    dyn = cfg.dynamics.on_grid(grid)
    rng = np.random.default_rng(3)
    for _ in range(20):
        i, j, k = (int(rng.integers(n)) for n in grid.shape)
        g, r, e = (float(ax[x]) for ax, x in zip(grid.axes, (i, j, k)))
        v_cmd, _ = controller_command(g, r, e, cfg.ecu.controller)  # scalar path of fs_ecu
        assert dyn.ego_lo[i, j, k] == dyn.ego_hi[i, j, k] == pytest.approx(ego_accel(v_cmd, e, cfg.ecu.vehicle))


def test_enlarging_the_domain_does_not_change_the_result_inside() -> None:
    """Linear-extrapolation boundaries: a domain grown by 6 cells per face (same spacing) agrees inside."""
    ext = 6
    inner = GridSpec((0.0, -20.0, 0.0), (160.0, 15.0, 35.0), (41, 36, 36))
    outer = GridSpec((-4.0 * ext, -20.0 - ext, 0.0), (160.0 + 4.0 * ext, 15.0 + ext, 35.0 + ext),
                     (41 + 2 * ext, 36 + 2 * ext, 36 + ext))
    # the solver's numerics, on the study's 0.1 s lag (measured 0.062 m; both_brake 0.003 m). With the
    # velocity loop (tau = 1.0 s) the largest change is 0.106 m and a few near-zero nodes change sign
    # (docs/offline_reach_solver.md, Known limitations): the tightening and verify cover it.
    for name, tau, horizon, bound in (("paper", 0.1, 10.0, 0.1), ("both_brake", None, 4.0, 0.01)):
        cfg = load_reach_config(name).replace(horizon_s=horizon, conv_tol=None)
        if tau is not None:
            cfg = cfg.replace(ecu=dataclasses.replace(cfg.ecu, vehicle=dataclasses.replace(cfg.ecu.vehicle, tau=tau)))
        a = quiet_solve(cfg.replace(grid=inner))
        b = quiet_solve(cfg.replace(grid=outer))
        sub = b.value[ext:ext + 41, ext:ext + 36, :36]
        np.testing.assert_allclose(b.axes[0][ext:ext + 41], a.axes[0])
        g, r, e = np.meshgrid(*a.axes, indexing="ij")
        op = (g <= 150.0) & (r >= -15.0) & (r <= 10.0) & (e <= 31.0)   # the guard's operating envelope
        diff = np.abs(sub - a.value)
        assert diff[op].max() <= bound, (name, tau, diff[op].max())
        assert np.all((sub > 0)[op] == (a.value > 0)[op]), name
        assert diff.mean() < 0.02, (name, diff.mean())                   # whole domain incl. faces


def test_to_table_and_back(tmp_path: Path) -> None:
    small = GridSpec((0.0, -20.0, 0.0), (160.0, 15.0, 35.0), (11, 9, 9))
    for name in ("paper", "fallback_headway"):
        cfg = load_reach_config(name).replace(grid=small, horizon_s=1.0)
        res = quiet_solve(cfg)
        table = to_table(cfg, res)
        table.check_matches(cfg.ecu, controller=cfg.ecu.fallback() if name == "fallback_headway" else None)
        path = table.save(tmp_path / f"{name}.npz")
        back = SafetyTable.load(path)
        np.testing.assert_allclose(back.value, res.value.astype(np.float32))
        assert back.meta["reach"]["grid"]["gap"] == [0.0, 160.0, 11]
        assert back.meta["horizon_s"] == pytest.approx(1.0)
        g, r, e = (float(ax[3]) for ax in res.axes)
        assert back.value_at(g, r, e) == pytest.approx(res.value[3, 3, 3], abs=1e-5)
    fb = to_table(load_reach_config("fallback_headway").replace(grid=small, horizon_s=1.0), res)
    with pytest.raises(TableError):
        fb.check_matches(cfg.ecu)  # a fallback table is not the FollowerStopper's
    bb = both_brake_cfg(11, horizon_s=0.5)
    with pytest.raises(ValueError, match="closed_loop"):
        to_table(bb, quiet_solve(bb))


def test_literal_vehicle_model_stays_selectable() -> None:
    lit = both_brake_cfg(31, ecu=load_config("paper_literal"), horizon_s=3.0)
    cor = both_brake_cfg(31, ecu=load_config("paper"), horizon_s=3.0)
    res_l, res_c = quiet_solve(lit), quiet_solve(cor)
    assert closed_form_errors(lit, res_l)[0] < 0.3   # measured 0.25 m: the kink at v_lead = 0 (hj: 0.32 m)
    assert closed_form_errors(cor, res_c)[0] < 0.2
    # a reversing lead (v_lead < 0 in the literal model) makes those states worse
    assert np.max(res_c.value - res_l.value) > 5.0


def test_graded_gap_axis_option() -> None:
    """gap_grading < 1: finer gap cells near 0, same accuracy on the both-brake game (V affine in gap)."""
    base = both_brake_cfg(31)
    graded = base.replace(grid=GridSpec(base.grid.lo, base.grid.hi, base.grid.n, gap_grading=0.5))
    res_u, res_g = quiet_solve(base), quiet_solve(graded)
    gaps = res_g.axes[0]
    assert np.all(np.diff(gaps) > 0) and gaps[0] == 0.0 and gaps[-1] == 100.0
    uniform_dx = 100.0 / 30
    assert np.diff(gaps)[0] == pytest.approx(0.5 * uniform_dx, rel=0.05)
    assert np.diff(gaps)[-1] == pytest.approx(1.5 * uniform_dx, rel=0.05)
    e_u = closed_form_errors(base, res_u)[0]
    e_g = closed_form_errors(graded, res_g)[0]
    assert e_g <= 1.05 * e_u, (e_u, e_g)
    assert res_g.steps > res_u.steps  # smaller cells near gap 0 -> smaller CFL step
    assert to_table(load_reach_config("paper").replace(grid=graded.grid, horizon_s=0.2),
                    quiet_solve(load_reach_config("paper").replace(grid=graded.grid, horizon_s=0.2))
                    ).meta["reach"]["grid"]["gap_grading"] == 0.5
