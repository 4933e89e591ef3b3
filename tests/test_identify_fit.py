"""The actuator fit recovers a known lag and dead time from noisy, quantised speeds, and refuses
data that cannot identify them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fs_ecu.logs.identify.fit import IdentifyError, Segment, fit_actuator, simulate_speed

DT = 0.01
SPEED_STEP = 0.01 / 3.6          # one encoding step of the RAV4's SPEED (0.01 km/h)


def _truth(tau: float, theta: float, a_step: float, rng: np.random.Generator, v0: float = 9.0) -> Segment:
    """A step request held for 4 s, the response simulated 10x finer than sampled, then measured."""
    n, sub = 800, 10
    u = np.zeros(n)
    u[100:500] = a_step
    fine = np.repeat(u, sub)
    lag = int(round(theta / (DT / sub)))
    delayed = np.concatenate([np.full(lag, u[0]), fine[: fine.size - lag]])
    p = math.exp(-(DT / sub) / tau)
    a, v, speeds = 0.0, v0, []
    for k in range(fine.size):
        if k % sub == 0:
            speeds.append(v)
        v += a * DT / sub
        a = p * a + (1 - p) * delayed[k]
    measured = np.round((np.array(speeds) + rng.normal(0, 0.02, n)) / SPEED_STEP) * SPEED_STEP
    return Segment(f"step {a_step:+g}", DT, u, measured)


@pytest.mark.parametrize("tau", [0.2, 0.4, 0.6])
@pytest.mark.parametrize("theta", [0.0, 0.1])
def test_fit_recovers_lag_and_dead_time_with_an_interval_holding_the_truth(tau: float, theta: float) -> None:
    rng = np.random.default_rng(int(tau * 100 + theta * 1000))
    segments = [_truth(tau, theta, a, rng) for a in (-1.0, -4.0, 1.0, 4.0) for _ in range(3)]
    fit = fit_actuator(segments)
    assert abs(fit.tau - tau) <= 0.05 and abs(fit.theta - theta) <= 0.05, fit.to_dict()
    assert fit.tau_interval[0] <= tau <= fit.tau_interval[1], fit.tau_interval
    assert fit.theta_interval[0] <= theta <= fit.theta_interval[1], fit.theta_interval
    assert fit.rms_residual < 0.03            # the noise's 0.02 m/s plus quantisation, nothing systematic
    assert len(fit.per_segment) == len(segments)


def test_forward_model_reproduces_a_first_order_step_response() -> None:
    u = np.r_[np.zeros(50), np.ones(950)]
    v = simulate_speed(u, DT, tau=0.5, theta=0.2, v0=3.0)
    t = np.arange(u.size) * DT
    # v(t) = v0 + (t - t0) - tau (1 - exp(-(t - t0)/tau)) after the delayed step at t0 = 0.5 + 0.2 s
    s = np.clip(t - 0.7, 0, None)
    exact = 3.0 + s - 0.5 * (1 - np.exp(-s / 0.5))
    assert np.max(np.abs(v - exact)) < 0.02    # the held discretisation's half-sample lead


def test_refuses_a_log_without_excitation() -> None:
    flat = Segment("cruise", DT, np.full(500, 0.05), np.full(500, 20.0))
    with pytest.raises(IdentifyError, match="too little excitation"):
        fit_actuator([flat])
    with pytest.raises(IdentifyError, match="no maneuver segment"):
        fit_actuator([])


def test_refuses_malformed_segments() -> None:
    with pytest.raises(IdentifyError, match="one length"):
        Segment("bad", DT, np.zeros(10), np.zeros(11))
    with pytest.raises(IdentifyError, match="non-finite"):
        Segment("bad", DT, np.full(10, np.nan), np.zeros(10))
