"""The 4-D solve (gap, rel_speed, ego_speed, ego_accel): the generic kernel, the actuator model, its tables.

Coarse grids and short horizons: each solve takes seconds once the kernels are compiled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from fs_ecu.model.config import ConfigError, load_config
from fs_ecu.model.controller import controller_command
from fs_ecu.model.table import SafetyTable, TableError
from fs_ecu.model.vehicle import ego_accel
from offline_reach.solver.dynamics import (
    ActuatorDynamics,
    ActuatorInterval,
    GridDynamics,
)
from offline_reach.solver.grid import Grid, GridSpec
from offline_reach.solver.settings import SolverSettings
from offline_reach.solver.solve import solve
from offline_reach.tables.config import (
    ReachConfig,
    load_reach_config,
    reach_config_from_mapping,
)
from offline_reach.tables.solve import solve_config, target_values, to_table

PAPER = load_config("paper")
LO3, HI3 = (0.0, -20.0, 0.0), (160.0, 15.0, 35.0)
ACCEL = (PAPER.vehicle.u_min, PAPER.vehicle.u_max)


def _cfg(n: tuple[int, ...], tau: tuple[float, float], dead: float = 0.0, horizon: float = 2.0) -> ReachConfig:
    spec = GridSpec((*LO3, ACCEL[0]), (*HI3, ACCEL[1]), n)
    return ReachConfig(ecu=PAPER, grid=spec, horizon_s=horizon, conv_tol=None,
                       actuator=ActuatorInterval(tau[0], tau[1], dead))


@dataclass(frozen=True)
class DriftingTarget:
    """gap' = rel, and a fourth axis w pushed by the adversary at a rate in [-1, 1].

    With l = gap + w: V(z) = min over t in [0, T] of gap + w + (rel - 1) t = gap + w + min(0, rel - 1) T,
    exactly (affine in every axis, so WENO5 and the linear ghosts are exact).
    """

    def on_grid(self, grid: Grid) -> GridDynamics:
        rel = np.ascontiguousarray(np.broadcast_to(grid.axes[1][:, None, None], grid.shape[1:]))
        zeros = np.zeros(grid.shape)
        return GridDynamics(rel, np.zeros(grid.shape[1:]), np.zeros(grid.shape[1:]), zeros, zeros.copy(),
                            np.ones(grid.shape[0]), np.full((1, *grid.shape), -1.0), np.full((1, *grid.shape), 1.0))


@pytest.mark.parametrize("compiled", [True, False])
def test_the_fourth_axis_adversary_meets_its_closed_form(compiled: bool) -> None:
    grid = Grid.from_spec(GridSpec((0.0, -5.0, 0.0, -2.0), (60.0, 5.0, 10.0, 2.0), (21, 11, 7, 9)))
    g, r, _e, w = grid.mesh()
    res = solve(SolverSettings.weno5_rk3(), DriftingTarget(), grid, g + w, 2.0, compiled=compiled, progress=False)
    np.testing.assert_allclose(res.value, g + w + np.minimum(r - 1.0, 0.0) * 2.0,
                               atol=3e-4 if compiled else 1e-9, rtol=0)


def test_compiled_4d_solve_agrees_with_the_numpy_reference() -> None:
    cfg = _cfg((13, 9, 9, 7), (0.2, 0.6), dead=0.1, horizon=0.5)
    fast = solve_config(cfg, progress=False)
    ref = solve_config(cfg.replace(backend="numpy"), progress=False)
    assert fast.steps == ref.steps > 0
    np.testing.assert_allclose(fast.value, ref.value, atol=2e-3, rtol=0)


def _value_at_request(cfg: ReachConfig, value4: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """V4 read at a = a_req(gap, rel, ego) (the actuator settled on the request), on the 3-D nodes."""
    grid = Grid.from_spec(cfg.grid)
    g, r, e = np.meshgrid(*grid.axes[:3], indexing="ij")
    a_req = ego_accel(controller_command(g, r, e, PAPER.controller)[0], e, PAPER.vehicle)
    table = to_table(cfg, type("R", (), {"axes": grid.axes, "value": value4, "t_reached": cfg.horizon_s,
                                         "converged": False, "steps": 0, "wall_s": 0.0, "max_rate": 0.0})())
    return table.interpolate(g, r, e, a_req), e


def test_a_fast_actuator_approaches_the_3d_value_and_a_slower_one_is_less_safe() -> None:
    n3 = (21, 15, 15)
    three = ReachConfig(ecu=PAPER, grid=GridSpec(LO3, HI3, n3), horizon_s=2.0, conv_tol=None)
    v3 = solve_config(three, progress=False).value
    errors, shares = [], []   # mean |V4 - V3|, mean V4 - V3
    for tau in (0.05, 0.4):
        cfg = _cfg((*n3, 9), (tau, tau))
        v4, e = _value_at_request(cfg, solve_config(cfg, progress=False).value)
        inside = e > 1.0   # away from the standstill face, where the request jumps
        errors.append(float(np.mean(np.abs(v4 - v3)[inside])))
        shares.append(float(np.mean(v4 - v3)))
    assert errors[0] < 0.5 * errors[1], errors
    assert errors[0] < 0.6, errors
    assert shares[1] < shares[0] < 0.05, shares   # the slower car keeps less margin than the 3-D model's


def test_a_wider_lag_interval_and_a_dead_time_only_lower_the_value() -> None:
    n = (17, 11, 11, 9)
    narrow = solve_config(_cfg(n, (0.2, 0.3)), progress=False).value
    wide = solve_config(_cfg(n, (0.2, 0.6)), progress=False).value
    delayed = solve_config(_cfg(n, (0.2, 0.6), dead=0.2), progress=False).value
    # up to the scheme's error on cells of 10 m x 3.5 m/s (measured: +0.07 m and +0.18 m at most)
    assert np.max(wide - narrow) < 0.15 and np.mean(wide < narrow - 0.01) > 0.3
    assert np.max(delayed - wide) < 0.3 and np.mean(delayed < wide - 0.01) > 0.3


def test_the_4d_value_grows_with_the_gap() -> None:
    value = solve_config(_cfg((21, 11, 11, 9), (0.2, 0.6), dead=0.1), progress=False).value
    assert np.all(np.diff(value, axis=0) >= -1e-3)


def test_a_4d_table_round_trips_and_reads_multilinearly(tmp_path) -> None:
    cfg = _cfg((9, 7, 7, 7), (0.2, 0.6), dead=0.1, horizon=0.2)
    grid = Grid.from_spec(cfg.grid)
    g, r, e, a = grid.mesh()
    linear = g - 2.0 * e + 0.5 * r + 3.0 * a
    fake = type("R", (), {"axes": grid.axes, "value": linear, "t_reached": 0.2, "converged": False,
                          "steps": 1, "wall_s": 0.0, "max_rate": 0.0})()
    table = SafetyTable.load(to_table(cfg, fake).save(tmp_path / "t4.npz"))
    assert table.ndim == 4 and table.meta["actuator"] == {"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1}
    rng = np.random.default_rng(3)
    pts = [rng.uniform(lo, hi, 50) for lo, hi in zip(cfg.grid.lo, cfg.grid.hi)]
    exact = pts[0] - 2.0 * pts[2] + 0.5 * pts[1] + 3.0 * pts[3]
    np.testing.assert_allclose(table.interpolate(*pts), exact, atol=1e-4)
    scalar = [table.value_at(*(float(x[i]) for x in pts)) for i in range(50)]
    np.testing.assert_allclose(scalar, exact, atol=1e-4)
    assert np.isnan(table.value_at(10.0, 0.0, 10.0, 9.0))   # beyond the accel axis
    with pytest.raises(ValueError, match="4-D table"):
        table.value_at(10.0, 0.0, 10.0)
    meta = {k: v for k, v in table.meta.items() if k != "actuator"}
    with pytest.raises(TableError, match="needs meta.actuator"):
        SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, ego_accel=table.ego_accel)


def test_4d_reach_configs_refuse_what_they_cannot_hold() -> None:
    base = {"profile": "paper", "horizon_s": 1.0,
            "grid": {"gap": [0, 160, 11], "rel_speed": [-20, 15, 11], "ego_speed": [0, 35, 11],
                     "ego_accel": [-5.3, 3.5, 9]},
            "actuator": {"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1}}
    cfg = reach_config_from_mapping(base, "x.yaml")
    assert isinstance(cfg.dynamics, ActuatorDynamics) and cfg.to_meta()["actuator"]["tau_hi"] == 0.6
    cases = [
        ({"grid": {**base["grid"], "ego_accel": [-3.0, 3.5, 9]}}, "grid.ego_accel", "u_min, u_max"),
        ({"actuator": {"tau_lo": 0.6, "tau_hi": 0.2, "dead_time_max": 0.0}}, "actuator", "above tau_hi"),
        ({"actuator": {"tau_lo": 0.0, "tau_hi": 0.2, "dead_time_max": 0.0}}, "actuator.tau_lo", "> 0"),
        ({"actuator": {"tau_lo": 0.1, "tau_hi": 0.2, "dead_time_max": -0.1}}, "actuator", "dead_time_max"),
        ({"actuator": None}, "actuator", "mapping"),
        ({"grid": {k: v for k, v in base["grid"].items() if k != "ego_accel"}}, "grid.ego_accel", "missing"),
    ]
    for change, key, words in cases:
        with pytest.raises(ConfigError) as err:
            reach_config_from_mapping({**base, **change}, "x.yaml")
        assert err.value.key == key and words in str(err.value), (change, str(err.value))
    no_act = {k: v for k, v in base.items() if k != "actuator"}
    with pytest.raises(ConfigError, match="actuator interval"):
        reach_config_from_mapping(no_act, "x.yaml")


def test_the_shipped_lagged_config_is_4d() -> None:
    cfg = load_reach_config("paper_lagged")
    assert cfg.grid.ndim == 4 and cfg.actuator_interval == ActuatorInterval(0.2, 0.6, 0.1)
    grid = Grid.from_spec(cfg.grid.__class__(cfg.grid.lo, cfg.grid.hi, (7, 7, 7, 7)))
    assert target_values(cfg, grid).shape == (7, 7, 7, 7)


def test_the_rav4_lagged_config_takes_its_interval_from_the_profile() -> None:
    from offline_reach.tables.build import _load
    cfg = load_reach_config("toyota_rav4_tss2_lag")
    assert cfg.grid.ndim == 4 and cfg.ecu.vehicle.actuator is not None
    assert cfg.actuator_interval == ActuatorInterval(0.2, 0.6, 0.1)
    assert (cfg.grid.lo[3], cfg.grid.hi[3]) == (cfg.ecu.vehicle.u_min, cfg.ecu.vehicle.u_max)
    assert _load(cfg) is cfg      # a lagged profile on a 4-D grid is buildable (on a 3-D one it is refused)


TINY_4D = """name: tiny4d
profile: paper
grid:
  gap: [0.0, 160.0, 13]
  rel_speed: [-20.0, 15.0, 9]
  ego_speed: [0.0, 35.0, 9]
  ego_accel: [-5.3, 3.5, 7]
actuator: {tau_lo: 0.2, tau_hi: 0.6, dead_time_max: 0.1}
horizon_s: 1.0
"""


def test_fs_reach_builds_verifies_and_exports_a_4d_table(tmp_path, capsys) -> None:
    # solve + tighten + far edges + verify on the loop with the actuator (offline_reach.sim's lagged loop)
    from offline_reach.cli import main
    cfg = tmp_path / "tiny4d.yaml"
    cfg.write_text(TINY_4D)
    out = tmp_path / "t4.npz"
    assert main(["build", str(cfg), "-o", str(out), "--verify-samples", "1500",
                 "--samples-per-round", "1500"]) == 0
    said = "".join(capsys.readouterr())
    assert "RESULT       PASS" in said and "actuator     tau_a in [0.2, 0.6] s, dead time <= 0.1 s" in said
    table = SafetyTable.load(out)
    assert table.ndim == 4 and table.value.shape == (13, 9, 9, 7) and "build" in table.meta
    assert table.meta["actuator"] == {"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1}
    rec = table.meta["soundness"]
    assert rec["nodes_lowered"] > 0 and any("|slow_brake" in n for n in rec["node_adversaries"])
    ver = table.meta["verification"]
    assert ver["passed"] and ver["n_false_safe"] == 0 and len(ver["adversaries"]) == 3 * 4   # T = 1 s: 3 leads
    assert set(table.meta["edges"]) == {"gap", "rel_speed"}
    assert main(["verify", str(out), "--samples", "600", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["certify", str(out), "--data"]) == 0                  # the certificate behind the actuator
    assert "behind the actuator (tau_a in [0.2, 0.6] s, dead time <= 0.1 s)" in capsys.readouterr().out
    header = tmp_path / "t4.h"
    assert main(["export", str(out), "-o", str(header)]) == 0 and "FS_TABLE_N_ACC 7" in header.read_text()
