"""The identification of a log as a whole: the fits (all, and per direction), the profile block, the metrics.

Per direction: braking segments (the first action decelerates) and driving segments are fitted
apart as well; where their intervals do not overlap the car answers the two differently, and the
report says so (the profile block is the hull of both: one interval must cover either direction).

The block is rounded outward to 0.01 s (tau_lo down, tau_hi and dead_time_max up), so it still
contains the interval.

Metrics per maneuver run (openpilot's report; ISO 15622-style comfort figures), on the response's
acceleration, the measured speed's derivative smoothed over 0.5 s (a 0.01 m/s speed step
differentiated at 100 Hz is 1 m/s^2 of noise; speed noise of 0.02 m/s still leaves ~0.1 m/s^2 on the
smoothed acceleration, which the overshoot and the jerk carry):

* rise time: from the first action's start to 90 % of its request step (from 10 %);
* overshoot: how far the acceleration goes beyond the step, as a share of it;
* dead time: the run's own fitted theta;
* steady-state error: mean(acceleration - request) over the first action's last second (short of its
  last 0.2 s);
* 2-s average deceleration: the largest speed loss over any 2 s, / 2 s;
* 1-s average jerk: the largest change of the acceleration over any 1 s, / 1 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fs_ecu.logs.identify.fit import FitResult, IdentifyError, fit_actuator
from fs_ecu.logs.identify.log import Cut

__all__ = ["Identification", "actuator_block", "identify_cuts", "run_metrics", "smoothed_accel"]


@dataclass
class Identification:
    fit: FitResult
    by_direction: dict[str, FitResult] = field(default_factory=dict)
    directions_differ: bool = False
    cuts: list[Cut] = field(default_factory=list)

    @property
    def block(self) -> dict[str, float]:
        return actuator_block(self)


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return a[0] <= b[1] and b[0] <= a[1]


def identify_cuts(cuts: list[Cut]) -> Identification:
    if not cuts:
        raise IdentifyError("too little excitation: no maneuver in the log (no request step of >= 0.3 m/s^2 "
                            "from a steady request while engaged)")
    fit = fit_actuator([c.segment for c in cuts])
    by: dict[str, FitResult] = {}
    for name, sign in (("braking", -1.0), ("driving", 1.0)):
        group = [c.segment for c in cuts if math.copysign(1.0, c.maneuver.actions[0].accel) == sign]
        if group:
            try:
                by[name] = fit_actuator(group)
            except IdentifyError:
                pass
    differ = len(by) == 2 and not (_overlap(by["braking"].tau_interval, by["driving"].tau_interval)
                                   and _overlap(by["braking"].theta_interval, by["driving"].theta_interval))
    return Identification(fit, by, differ, cuts)


def actuator_block(ident: Identification) -> dict[str, float]:
    """vehicle.actuator: the interval (the hull of the directions' where they differ), rounded outward."""
    fits = [ident.fit, *ident.by_direction.values()] if ident.directions_differ else [ident.fit]
    lo = min(f.tau_interval[0] for f in fits)
    hi = max(f.tau_interval[1] for f in fits)
    th = max(f.theta_interval[1] for f in fits)
    return {"tau_lo": max(0.0, math.floor(lo * 100 + 1e-9) / 100), "tau_hi": math.ceil(hi * 100 - 1e-9) / 100,
            "dead_time_max": math.ceil(th * 100 - 1e-9) / 100}


def smoothed_accel(v: np.ndarray, dt: float, smooth_s: float = 0.2) -> np.ndarray:
    """The speed's derivative, a centred moving average over `smooth_s` of the difference quotient."""
    a = np.gradient(v, dt)
    n = max(1, int(round(smooth_s / dt)))
    if n > 1 and a.size > n:
        kernel = np.ones(n) / n
        a = np.convolve(np.pad(a, (n // 2, n - 1 - n // 2), mode="edge"), kernel, mode="valid")
    return a


def _window_max(x: np.ndarray, n: int) -> float:
    if x.size <= n:
        return float("nan")
    return float(np.max(x[n:] - x[:-n]))


def run_metrics(cut: Cut, theta: float, pre_s: float = 1.0) -> dict[str, Any]:
    seg = cut.segment
    dt = seg.dt
    k0 = int(round(pre_s / dt))
    a = smoothed_accel(seg.v, dt, 0.5)
    first = cut.maneuver.actions[0]
    n1 = min(seg.v.size, k0 + int(round(first.duration / dt)))
    base = float(seg.a_req[k0 - 1]) if k0 > 0 else 0.0
    level = float(np.median(seg.a_req[k0 + (n1 - k0) // 2:n1])) if n1 > k0 + 2 else base
    step = level - base
    out: dict[str, Any] = {"segment": seg.name, "maneuver": cut.maneuver.name, "t_onset_s": cut.onset,
                           "request_step_mps2": step, "dead_time_s": theta}
    rel = (a[k0:n1] - base) / step if abs(step) > 1e-6 else np.zeros(max(0, n1 - k0))
    i10 = np.nonzero(rel >= 0.1)[0]
    i90 = np.nonzero(rel >= 0.9)[0]
    out["rise_time_s"] = float((i90[0] - (i10[0] if i10.size else 0)) * dt) if i90.size else None
    out["overshoot_pct"] = float(max(0.0, (rel.max() - 1.0) * 100.0)) if rel.size else None
    # the last second of the first action, short of its end (the next action's step is not the steady state)
    stop = n1 - int(round(0.2 / dt))
    last = max(k0, stop - int(round(1.0 / dt)))
    out["steady_state_error_mps2"] = float(np.mean(a[last:stop] - seg.a_req[last:stop])) if stop > last else None
    n2, n1s = int(round(2.0 / dt)), int(round(1.0 / dt))
    out["decel_2s_avg_mps2"] = _window_max(-seg.v, n2) / 2.0
    jerk = max(_window_max(a, n1s), _window_max(-a, n1s))
    out["jerk_1s_avg_mps3"] = jerk
    return out
