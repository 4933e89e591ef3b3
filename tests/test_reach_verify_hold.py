"""`--hold`: the ECU's sampled (zero-order hold) command in the verification simulation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from fs_ecu.model.controller import controller_command
from fs_ecu.model.vehicle import ego_accel
from offline_reach.cli import main
from offline_reach.sim.simulate import ClosedLoop, ConstantAdversary, default_adversaries, hold_steps, simulate_min_target
from offline_reach.tables.verify import VerifySettings, verify_table
from reach_b2_helpers import target_table


def _loop() -> ClosedLoop:
    return ClosedLoop.from_config(load_config("paper"))


def _states(n: int = 300, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.uniform(5, 60, n), rng.uniform(-10, 10, n), rng.uniform(0, 30, n)


def test_hold_steps_rounds_to_whole_steps():
    assert hold_steps(0.0, 0.01) == 1
    assert hold_steps(0.004, 0.01) == 1          # below one step: every step
    assert hold_steps(0.05, 0.01) == 5           # 0.05 / 0.01 = 5.000000000000001
    assert hold_steps(0.012, 0.01) == 1 and hold_steps(0.016, 0.01) == 2
    assert hold_steps(0.5, 0.02) == 25
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            hold_steps(bad, 0.01)


def test_hold_zero_and_one_step_are_bit_identical_to_the_default():
    loop, (g, r, e) = _loop(), _states()
    advs = default_adversaries(loop.disturbance, 4.0)
    base = simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02).min_target
    for h in (0.0, 0.02, 0.005):
        assert np.array_equal(simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02, hold_s=h).min_target, base)


def test_verify_hold_zero_is_identical_and_reported():
    table = target_table(offset=2.0)
    a = verify_table(table, VerifySettings(n_samples=600, seed=3, dt=0.02)).to_dict()
    b = verify_table(table, VerifySettings(n_samples=600, seed=3, dt=0.02, hold_s=0.0)).to_dict()
    for rep in (a, b):
        rep.pop("wall_s")
    assert a == b and a["hold_s"] == 0.0 and not a["notes"]
    c = verify_table(table, VerifySettings(n_samples=600, seed=3, dt=0.02, hold_s=0.05))   # 2.5 steps -> 2 (round half even)
    assert c.hold_s == pytest.approx(0.04) and c.notes and "rounded" in c.notes[0]


def test_large_hold_changes_the_outcome():
    loop, (g, r, e) = _loop(), _states()
    advs = default_adversaries(loop.disturbance, 4.0)
    base = simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02).worst
    held = simulate_min_target(loop, g, r, e, advs, 4.0, dt=0.02, hold_s=0.5).worst
    assert np.abs(held - base).max() > 0.1


def test_cruise_far_behind_is_unaffected_by_the_hold():
    # v_cmd = r = ego speed far behind: a = 0 whether or not the command is held (closed form as in
    # test_reach_verify_sim): gap(T) = g0 - |d_min| T^2 / 2.
    res = simulate_min_target(_loop(), [200.0], [0.0], [30.0], [ConstantAdversary(-3.5)], horizon_s=2.0, dt=0.01,
                              hold_s=0.5)
    assert res.worst[0] == pytest.approx(200.0 - 3.5 * 2.0**2 / 2 - 0.4 * 30.0, abs=1e-9)


def _reference(loop: ClosedLoop, g: float, r: float, e: float, T: float, dt: float, k: int) -> float:
    """Scalar ZOH loop, constant-speed lead (d = 0): command sampled at steps 0, k, 2k, ..."""
    vl, gap, ve = e + r, g, e
    lmin = loop.target(gap, ve)
    for s in range(int(round(T / dt))):
        if s % k == 0:
            v_cmd = float(controller_command(gap, vl - ve, ve, loop.controller)[0])
        ve_new = max(ve + ego_accel(v_cmd, ve, loop.vehicle) * dt, 0.0)
        gap += 0.5 * dt * (2 * vl - (ve + ve_new))
        ve = ve_new
        lmin = min(lmin, loop.target(gap, ve))
    return lmin


@pytest.mark.parametrize("hold", [0.0, 0.1, 0.5, 10.0])
def test_constant_lead_matches_a_hand_written_zoh_loop(hold):
    loop = _loop()
    g, r, e, T, dt = 25.0, -6.0, 20.0, 6.0, 0.01     # closing on a 14 m/s lead
    res = simulate_min_target(loop, [g], [r], [e], [ConstantAdversary(0.0)], horizon_s=T, dt=dt, hold_s=hold)
    assert res.worst[0] == pytest.approx(_reference(loop, g, r, e, T, dt, hold_steps(hold, dt)), abs=1e-9)


def test_frozen_fallback_command_is_a_first_order_lag():
    # The old, hold-unaware fallback v_cmd = v_ego - decel * tau (hold_s = 0), i.e. a = -decel while
    # re-evaluated. Held for the whole horizon, v_cmd = c = v0 - decel * tau and the ego follows the
    # Euler-discretised lag v_k = c + (v0 - c) (1 - dt/tau)^k: it sheds only decel * tau of speed (why the
    # hold matters, and why the fallback is now period-aware).
    from fs_ecu.model.controller import FallbackParams
    cfg = load_config("paper")
    vehicle = replace(cfg.vehicle, tau=0.1)          # the study's lag, whose fast tail shows the effect
    loop = ClosedLoop(FallbackParams(decel=3.0, tau=0.1, hold_s=0.0), vehicle, cfg.disturbance, cfg.criterion)
    g, r, e, T, dt = 40.0, -2.0, 10.0, 3.0, 0.01     # lead at 8 m/s
    c = float(controller_command(g, r, e, loop.controller)[0])
    tau = loop.vehicle.tau
    assert c == pytest.approx(e - loop.controller.decel * tau)
    assert abs(c - e) / tau <= min(loop.vehicle.u_max, -loop.vehicle.u_min)   # no saturation
    k = np.arange(int(round(T / dt)) + 1)
    v = c + (e - c) * (1 - dt / tau) ** k
    gap = g + np.concatenate([[0.0], np.cumsum(0.5 * dt * (2 * (e + r) - (v[:-1] + v[1:])))])
    expected = loop.target(gap, v).min()
    res = simulate_min_target(loop, [g], [r], [e], [ConstantAdversary(0.0)], horizon_s=T, dt=dt, hold_s=T)
    assert res.worst[0] == pytest.approx(expected, abs=1e-9)
    # held: the ego stays near 9.7 m/s and keeps closing on the 8 m/s lead (about 1.7 m/s for 3 s);
    # re-evaluated every step it brakes at decel and opens the gap again after 2/3 s
    unheld = simulate_min_target(loop, [g], [r], [e], [ConstantAdversary(0.0)], horizon_s=T, dt=dt)
    assert expected == pytest.approx(g - 1.7 * T - 0.4 * c, abs=0.4)
    assert expected < unheld.worst[0] - 3.0


@pytest.mark.parametrize("hold", [0.01, 0.03, 0.05])
def test_period_aware_fallback_brakes_at_u_min_held_or_not(hold):
    # v_cmd = v_ego + u_min * (tau + hold_s): saturated through any period <= hold_s, so the held loop
    # IS the continuous one (the fallback table is then sound under the hold) and the ego sheds
    # -u_min * T per period T.
    cfg = load_config("paper")
    fb = cfg.fallback()
    assert fb.decel == -cfg.vehicle.u_min and fb.hold_s == 0.05
    loop = ClosedLoop(fb, cfg.vehicle, cfg.disturbance, cfg.criterion)
    rng = np.random.default_rng(4)
    g, r, e = rng.uniform(5, 100, 300), rng.uniform(-10, 5, 300), rng.uniform(0, 35, 300)
    advs = [ConstantAdversary(cfg.disturbance.d_min), ConstantAdversary(0.0)]
    held = simulate_min_target(loop, g, r, e, advs, horizon_s=6.0, dt=0.005, hold_s=hold)
    unheld = simulate_min_target(loop, g, r, e, advs, horizon_s=6.0, dt=0.005)
    np.testing.assert_allclose(held.min_target, unheld.min_target, atol=1e-9)
    # braking from 20 m/s: after one held period the speed is 20 + u_min * T exactly (saturated)
    c = float(controller_command(10.0, 0.0, 20.0, fb)[0])
    v, t = 20.0, 0.0
    while t < hold - 1e-12:
        a = max((c - v) / fb.tau, cfg.vehicle.u_min)
        v, t = v + a * 0.001, t + 0.001
    assert v == pytest.approx(20.0 + cfg.vehicle.u_min * hold, abs=1e-9)


def test_cli_hold_option(capsys, tmp_path):
    path = tmp_path / "t.npz"
    target_table(offset=-50.0).save(path)
    assert main(["verify", str(path), "--samples", "200", "--dt", "0.02", "--hold", "0.05", "-q"]) == 0
    out = capsys.readouterr().out
    assert "command hold 0.04 s" in out and "rounded" in out
    assert main(["verify", str(path), "--samples", "200", "--dt", "0.02", "--hold", "-1", "-q"]) == 2
