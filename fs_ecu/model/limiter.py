"""The rise limit of the speed command: one step of it, the one definition.

The ECU's :class:`fs_ecu.ecu.limiter.CommandLimiter` calls :func:`rise_limited` every command
cycle, and the certificate's closed-loop check (``offline_reach.certify.sim``) compiles this very
function with numba, so the limiter that is checked is the one that runs. Why only the rise is
bounded: fs_ecu/ecu/limiter.py.
"""

from __future__ import annotations

__all__ = ["rise_limited"]


def rise_limited(prev: float, rate: float, target: float, dt: float, max_accel: float,
                 max_jerk: float) -> tuple[float, float]:
    """(command, rise rate) one cycle of `dt` on from the last command `prev` rising at `rate`.

    A fall (target <= prev) passes at once and resets the rate; a rise grows at a rate that itself
    grows by at most max_jerk * dt up to max_accel, and stops at the target (the rate then is the
    one that reached it). dt <= 0 holds the command. Plain floats only (numba compiles it as is).
    """
    if target <= prev or dt <= 0.0:
        return (target if target <= prev else prev), 0.0
    r = rate + max_jerk * dt
    if r > max_accel:
        r = max_accel
    out = prev + r * dt
    if out >= target:
        return target, (target - prev) / dt
    return out, r
