"""How far the ECU's measured acceleration may be from the actual one: one bound for the ECU and offline.

The measurement is the slope of the speed signal over a span of at least ``DEFAULT_WINDOW_S``
(:class:`fs_ecu.ecu.accel_estimate.SpeedSlope`, whose doc has the argument): the mean of the true
acceleration over that span, so |a_est - a| <= 2 q / W + J W / 2 with q the speed's half-resolution
and J the bound on the acceleration's rate. Behind an actuator with the lag's fast end tau_lo, J is
(u_max - u_min) / tau_lo. The guard adds this bound to the estimate before the certificate behind
the actuator reads it, and the critical-lag sweep does the same with recorded accelerations.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fs_ecu.model.config import EcuConfig

__all__ = ["DEFAULT_WINDOW_S", "error_bound", "accel_error_bound"]

#: s; the span of the slope: near the minimiser sqrt(4 q / J) of the bound for the paper vehicle
DEFAULT_WINDOW_S = 0.04


def error_bound(half_resolution: float, window_s: float, jerk_max: float) -> float:
    """The bound 2 q / W + J W / 2 on |a_est - a| (m/s^2) for a span W, speed half-resolution q, jerk bound J."""
    return 2.0 * half_resolution / window_s + 0.5 * jerk_max * window_s


def accel_error_bound(config: "EcuConfig") -> float:
    """The bound for a profile: its speed signal's resolution and its actuator's fastest change
    (inf without a lag: an instant actuator's acceleration can jump)."""
    v, act = config.vehicle, config.vehicle.actuator_interval
    jerk = (v.u_max - v.u_min) / act.tau_lo if act.tau_lo > 0.0 else math.inf
    return error_bound(0.5 * config.ecu.ego_speed_resolution_mps, DEFAULT_WINDOW_S, jerk)
