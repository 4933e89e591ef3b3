"""The closed loop with the car's actuator (offline_reach.sim): the 4-D ground truth of the tables.

* tau_a = dead time = 0 is the loop without the actuator, bit for bit, in both engines;
* the compiled loop agrees with the numpy reference (<= 1e-9 m) for every lag play, the dead time at
  its bound, the command hold, and the grad-V lead read from a 4-D table;
* the lag matters the way the physics says: a slower actuator and a dead time only lower min l
  against a braking lead, and the worst play is never better than the interval's ends;
* the kernel steps the car with the model's own actuator functions (numba's compilation of them).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fs_ecu.model import actuator as model_actuator
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable
from fs_ecu.model.vehicle import ego_accel
from offline_reach.law import command_array
from offline_reach.sim.simulate import (ClosedLoop, ConstantAdversary, LagPlay, default_adversaries,
                                        default_lag_plays, simulate_min_target)

TOL = 1e-9
LAG = ActuatorParams(0.2, 0.6, 0.1)


def _states(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.0, 80.0, n), rng.uniform(-15.0, 10.0, n), rng.uniform(0.0, 32.0, n),
            rng.uniform(-5.3, 3.5, n))


def _wavy_table4(profile: str, act: ActuatorParams) -> SafetyTable:
    """A coarse 4-D table whose dV/d(rel_speed) changes sign along every axis (the grad-V lead plays both ends)."""
    cfg = load_config(profile)
    axes = [np.linspace(0.0, 60.0, 13), np.linspace(-10.0, 10.0, 11), np.linspace(0.0, 30.0, 11),
            np.linspace(cfg.vehicle.u_min, cfg.vehicle.u_max, 5)]
    G, R, E, A = np.meshgrid(*axes, indexing="ij")
    value = cfg.criterion.target(G, E) + 3.0 * np.sin(0.7 * R + 0.1 * G + 0.5 * A)
    return SafetyTable.from_config(cfg, *axes[:3], value, horizon_s=5.0, scheme="test/wavy4",
                                   solver_version="test", created="2026-01-01T00:00:00Z", ego_accel=axes[3],
                                   actuator=act.to_meta())


@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("hold", [0.0, 0.1])
def test_no_lag_no_dead_time_is_the_loop_without_the_actuator_bit_for_bit(engine: str, hold: float) -> None:
    cfg = load_config("paper")
    loop = ClosedLoop.from_config(cfg)
    assert loop.actuator.instant
    g, r, e, a = _states(300, 1)
    advs = default_adversaries(cfg.disturbance, 6.0)
    plain = simulate_min_target(loop, g, r, e, advs, 6.0, dt=0.02, hold_s=hold, engine=engine)
    lagged = simulate_min_target(loop, g, r, e, advs, 6.0, dt=0.02, hold_s=hold, engine=engine, accel0=a)
    assert lagged.adversaries == [f"{n}|tau=0" for n in plain.adversaries]
    assert np.array_equal(lagged.min_target, plain.min_target)
    assert np.ptp(plain.min_target) > 10.0


@pytest.mark.parametrize("profile", ["paper", "paper_literal"])
@pytest.mark.parametrize("hold", [0.0, 0.1])
def test_compiled_loop_with_the_actuator_matches_numpy(profile: str, hold: float) -> None:
    cfg = load_config(profile)
    loop = dataclasses.replace(ClosedLoop.from_config(cfg), actuator=LAG)
    table = _wavy_table4(profile, LAG)
    advs = default_adversaries(cfg.disturbance, 5.0, table)
    g, r, e, a = _states(160, 2)
    ref = simulate_min_target(loop, g, r, e, advs, 5.0, dt=0.02, hold_s=hold, engine="numpy", accel0=a)
    fast = simulate_min_target(loop, g, r, e, advs, 5.0, dt=0.02, hold_s=hold, engine="numba", accel0=a)
    assert fast.adversaries == ref.adversaries and len(ref.adversaries) == len(advs) * 4
    assert np.abs(fast.min_target - ref.min_target).max() <= TOL
    assert np.ptp(ref.min_target) > 10.0


def test_fallback_with_the_actuator_matches_numpy() -> None:
    cfg = load_config("paper")
    loop = dataclasses.replace(ClosedLoop.from_config(cfg), controller=cfg.fallback(), actuator=LAG)
    g, r, e, a = _states(200, 3)
    advs = default_adversaries(cfg.disturbance, 4.0)
    ref = simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02, engine="numpy", accel0=a)
    fast = simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02, engine="numba", accel0=a)
    assert np.abs(fast.min_target - ref.min_target).max() <= TOL


def test_a_slower_actuator_and_a_dead_time_lower_min_l_when_braking_is_due() -> None:
    # from a = 0 with the request at full braking, braking builds up later behind a slower or delayed actuator
    cfg = load_config("paper")
    base = ClosedLoop.from_config(cfg)
    brake = [ConstantAdversary(cfg.disturbance.d_min, name="const_dmin")]
    g, r, e, _ = _states(6000, 4)
    v_cmd, _ = command_array(g, r, e, cfg.controller)
    due = (ego_accel(v_cmd, e, cfg.vehicle) == cfg.vehicle.u_min) & (e > 5.0)
    g, r, e = g[due], r[due], e[due]
    a = np.zeros_like(g)
    assert g.size > 300

    def worst(act: ActuatorParams, plays: list[LagPlay] | None = None) -> np.ndarray:
        loop = dataclasses.replace(base, actuator=act)
        return simulate_min_target(loop, g, r, e, brake, 8.0, dt=0.01, accel0=a, lags=plays).worst

    fast, slow = worst(ActuatorParams(0.2, 0.2, 0.0)), worst(ActuatorParams(0.6, 0.6, 0.0))
    assert (slow <= fast + 1e-9).mean() > 0.95 and (slow < fast - 0.05).mean() > 0.5
    both = worst(LAG)          # the default plays include both ends: never better than either
    assert np.all(both <= np.minimum(worst(LAG, [LagPlay("lo")]), worst(LAG, [LagPlay("hi")])) + 1e-12)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_the_simulated_car_is_the_hil_plants_car(engine: str) -> None:
    # the HIL plant steps the one model (ActuatorState: lag, dead time, standstill); started from a = its
    # request (the delay line's fill is then the plant's), the simulated min l is the plant's own
    from hil.plant import Plant
    from fs_ecu.model.actuator import ActuatorState
    from fs_ecu.model.controller import controller_command
    from fs_ecu.model.vehicle import lead_accel, lead_speed
    cfg = load_config("paper")
    act, dt, steps = ActuatorParams(0.45, 0.45, 0.1), 0.01, 600
    g, r, e, _ = _states(24, 5)
    a = ego_accel(command_array(g, r, e, cfg.controller)[0], e, cfg.vehicle)
    lead = ConstantAdversary(-2.5, name="brake")
    loop = dataclasses.replace(ClosedLoop.from_config(cfg), actuator=act)
    got = simulate_min_target(loop, g, r, e, [lead], steps * dt, dt=dt, engine=engine, accel0=a).worst
    for i in range(g.size):
        plant = Plant(cfg.vehicle, v=float(e[i]), actuator=ActuatorState(act.tau_lo, act.dead_time_max, dt, float(a[i])))
        gap, vl = float(g[i]), float(e[i] + r[i])
        lmin = cfg.criterion.target(gap, plant.v)
        for _ in range(steps):
            v0 = plant.v
            plant.command(controller_command(gap, vl - v0, v0, cfg.controller)[0])
            plant.step(dt)
            vl_new = vl + lead_accel(-2.5, vl) * dt
            vl_new = 0.0 if (vl > 0.0 and vl_new < 0.0) else vl_new
            gap += 0.5 * dt * ((lead_speed(vl) + lead_speed(vl_new)) - (v0 + plant.v))
            vl = vl_new
            lmin = min(lmin, cfg.criterion.target(gap, plant.v))
        assert abs(got[i] - lmin) <= 1e-9, (i, got[i], lmin)


def test_lag_plays_and_their_refusals() -> None:
    assert [p.name for p in default_lag_plays(LAG)] == ["tau_lo", "tau_hi", "slow_brake", "alternate@1"]
    assert [p.name for p in default_lag_plays(ActuatorParams(0.3, 0.3, 0.0))] == ["tau=0.3"]
    codes = LagPlay("alternate", 0.5).codes(np.arange(0.0, 2.0, 0.25))
    assert codes.tolist() == [0, 0, 1, 1, 0, 0, 1, 1]
    with pytest.raises(ValueError, match="kind"):
        LagPlay("sometimes")
    loop = dataclasses.replace(ClosedLoop.from_config(load_config("paper")), actuator=LAG)
    with pytest.raises(ValueError, match="accel0"):
        simulate_min_target(loop, [10.0], [0.0], [5.0], default_adversaries(loop.disturbance, 2.0), 2.0)
    # a dead-time bound between two steps is played rounded up (the stricter check): 0.015 s as 0.02 s
    advs = default_adversaries(loop.disturbance, 2.0)
    odd, up = (simulate_min_target(dataclasses.replace(loop, actuator=ActuatorParams(0.2, 0.6, th)), [10.0], [-3.0],
                                   [15.0], advs, 2.0, accel0=[0.0]).worst for th in (0.015, 0.02))
    assert np.array_equal(odd, up)


def test_the_kernel_steps_the_car_with_the_models_actuator_functions() -> None:
    from offline_reach import law
    from offline_reach.sim import kernels
    assert law.advance_actuator.py_func is model_actuator.advance_actuator
    assert law.hold_at_standstill.py_func is model_actuator.hold_at_standstill
    assert kernels.advance_actuator is law.advance_actuator and kernels.hold_at_standstill is law.hold_at_standstill


def test_branched_columns_are_the_columns_advanced_from_t0_bit_for_bit() -> None:
    # columns sharing a schedule prefix (the lure leads until their switch, the alternating lag for
    # its first second) start from their parent's state: every result is the unbranched one, exactly
    from offline_reach.sim.kernels import (Branches, Feedback4, Plant, branch_plan, cell_signs, command_of,
                                           lagged_min_target_kernel)
    from offline_reach.sim.simulate import GradientAdversary, _actuator_of
    cfg = load_config("paper")
    table = _wavy_table4("paper", LAG)
    advs = default_adversaries(cfg.disturbance, 5.0)
    dt, n_steps = 0.02, 250
    times = np.arange(n_steps) * dt
    d_sched = np.ascontiguousarray(np.stack([a.schedule(times) for a in advs], axis=1))
    plays = default_lag_plays(LAG)
    lag_sched = np.ascontiguousarray(np.stack([p.codes(times) for p in plays], axis=1))
    grad = GradientAdversary(table, cfg.disturbance)
    dv = np.ascontiguousarray(grad.dv_drel)
    ax = [np.ascontiguousarray(x, dtype=np.float64) for x in grad.axes]
    fb = Feedback4(1, ax[0], ax[1], ax[2], ax[3], dv, grad.d_min, grad.d_max, cell_signs(dv))
    law, cmd = command_of(cfg.controller)
    v = cfg.vehicle
    plant = Plant(float(v.tau), float(v.u_min), float(v.u_max), False, float(cfg.criterion.h), dt, 1)
    act = _actuator_of(LAG, dt)
    g, r, e, a = _states(100, 5)
    n_col = (len(advs) + 1) * len(plays)
    plan = branch_plan(d_sched, lag_sched, 1)
    assert sorted(plan.column) == list(range(n_col)) and np.all(np.diff(plan.start) >= 0)
    assert (plan.start > 0).sum() >= n_col // 2          # most columns branch off another
    every = Branches(np.arange(n_col), np.zeros(n_col, np.int64), np.full(n_col, -1, np.int64))
    out_plan, out_every = np.empty((n_col, g.size)), np.empty((n_col, g.size))
    lagged_min_target_kernel(g, r, e, a, d_sched, lag_sched, fb, law, cmd, plant, act, plan, out_plan)
    lagged_min_target_kernel(g, r, e, a, d_sched, lag_sched, fb, law, cmd, plant, act, every, out_every)
    assert np.array_equal(out_plan, out_every)
    assert np.ptp(out_every) > 10.0


def test_a_cells_sign_is_the_sign_of_the_multilinear_dv_anywhere_in_it() -> None:
    # the grad-V lead skips the 16-corner sum in cells whose corners agree in sign: the sum's sign is theirs
    from fs_ecu.model.table import multilinear
    from offline_reach.sim.kernels import SIGN_MIXED, SIGN_NEG, SIGN_NONNEG, cell_signs
    grad = np.gradient(_wavy_table4("paper", LAG).value.astype(np.float64), axis=1).astype(np.float32)
    table = _wavy_table4("paper", LAG)
    signs = cell_signs(grad)
    assert {SIGN_NEG, SIGN_NONNEG, SIGN_MIXED} <= set(np.unique(signs))
    rng = np.random.default_rng(9)
    pts = [rng.uniform(a[0], a[-1], 20_000) for a in table.axes]
    value = multilinear(table.axes, grad, *pts)
    cell = tuple(np.clip(np.searchsorted(a, x, side="right") - 1, 0, a.size - 2) for a, x in zip(table.axes, pts))
    s = signs[cell]
    assert np.all(value[s == SIGN_NEG] < 0) and np.all(value[s == SIGN_NONNEG] >= 0)
    assert (s == SIGN_MIXED).any() and (value[s == SIGN_MIXED] < 0).any() and (value[s == SIGN_MIXED] > 0).any()
