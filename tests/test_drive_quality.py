"""Drive quality: the limit-cycle detector, jerk per speed band, and the fix (the velocity loop).

The FollowerStopper drove a 1.2-1.4 Hz stop-go sawtooth below 5 m/s with the study's 0.1 s lag
(RMS jerk 9 m/s^3 on the demo); the shipped profiles close the loop through an explicit velocity
loop of gain 1/tau = 1.0 s^-1, modelled as the vehicle block's tau (docs/hil.md, "Drive quality").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from hil.harness import EcuSetup, ReplayOptions, run_replay
from hil.quality import band_power_share, jerk_by_speed_band, limit_cycle_metrics
from hil.synthetic import builtin_drive


def test_detector_sees_a_2hz_oscillation_and_not_smooth_driving() -> None:
    t = np.arange(0.0, 60.0, 0.01)
    smooth = 10.0 + 3.0 * np.sin(2 * np.pi * 0.05 * t)
    cycling = smooth + 0.2 * np.sin(2 * np.pi * 2.0 * t)
    assert band_power_share(t, smooth) < 0.01
    assert band_power_share(t, cycling) > 0.8     # 2.5 m/s^2 of cycling against 0.9 m/s^2 of driving
    with pytest.raises(ValueError, match="cannot show"):
        band_power_share(t[::100], cycling[::100])        # a 1 Hz recording cannot show 2 Hz
    m = limit_cycle_metrics(t[::100], cycling[::100], t[::100])
    assert m["limit_cycle_share_1_5hz"] is None and m["rms_jerk_5-15_mps3"] is not None


def test_jerk_by_speed_band_puts_each_sample_in_its_band() -> None:
    t = np.arange(0.0, 60.0, 0.1)
    ramp = 11.0 - 9.0 * np.cos(np.pi * np.clip(t - 10.0, 0.0, 20.0) / 20.0)   # 2 -> 20 m/s, jerk <= 0.23
    v = np.where(t < 10, 2.0 + 0.1 * np.sin(2 * np.pi * t), ramp)             # wiggles only below 5 m/s
    bands = jerk_by_speed_band(t, v)
    assert bands["0-5"] > 1.0 and bands["5-15"] < 0.25 and bands["15+"] < 0.25


def _stop_and_go(tau: float) -> dict:
    cfg = load_config("paper")
    cfg = replace(cfg, vehicle=replace(cfg.vehicle, tau=tau))
    drive = builtin_drive("stop_and_go")
    res = run_replay(drive, EcuSetup(cfg, None, True, "FS alone"), ReplayOptions())
    t, v = res.trace["t"], res.trace["v"]
    grid = drive.t[(drive.t >= t[0]) & (drive.t <= t[-1])]
    out = limit_cycle_metrics(t, v, grid)
    out["collisions"] = sum(e["event"] == "collision" for e in res.events)
    return out


def test_the_study_lag_drives_a_limit_cycle_and_the_velocity_loop_removes_it() -> None:
    assert load_config("paper").vehicle.tau == 1.0          # the shipped profile's velocity loop
    before, after = _stop_and_go(0.1), _stop_and_go(1.0)
    assert before["limit_cycle_share_1_5hz"] > 0.3 and before["rms_jerk_0-5_mps3"] > 5.0
    assert after["limit_cycle_share_1_5hz"] < 0.1
    for band in ("0-5", "5-15", "15+"):
        value = after[f"rms_jerk_{band}_mps3"]
        assert value is None or value <= 1.5, (band, value)
    assert before["collisions"] == after["collisions"] == 0
