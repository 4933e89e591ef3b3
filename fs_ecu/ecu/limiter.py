"""Rate limiter of SPEED_CMD: bounded rise (accel + jerk), unlimited fall, fail-safe ramp.

Why only the rise is bounded
----------------------------
The closed loop that the HJ table certifies applies the controller's command
instantly. Under the speed-lag model a = clip((v_cmd - v_ego)/tau, u_min,
u_max) the ego acceleration is non-decreasing in v_cmd, so any command at or
below the controller's gives an acceleration at or below the analysed one over
the next cycle: the ego ends the cycle no faster and the gap no smaller, and
both criteria (gap, and gap - h * v_ego) are at least as large. Bounding how
fast SPEED_CMD may *rise* therefore only ever moves the ego towards the safe
side; bounding how fast it may *fall* would hold a braking command back and
break the analysis, so decreases pass through unlimited (the vehicle itself
saturates at u_min). The guard re-checks V at the actual state every cycle,
which covers the closed-loop effect of the (slower) limited trajectory.

The driver's set speed (``cap``)
--------------------------------
A vehicle whose driver sets a cruise speed (the RAV4's PCM_CRUISE_2.SET_SPEED) must never be
driven faster than that: :meth:`CommandLimiter.engaged` takes it as ``cap`` and lowers the target
to it, here, beside the clamp to r, because this is the one place where a command is only ever
lowered. Lowering is free for the same reason as above: a command at or below the controller's
gives an acceleration at or below the analysed one. For the certificate (docs/certify.md,
assumption 4) the FS action's command range is [0, max(v_fs, v_fb)]: the capped command lies in
it, so the certified guard's claim is kept. The guard decides from the state (gap, rel, ego),
never from the command, so a cap changes nothing it reads. A cap that rises again (the driver
raises the set speed) is a rise of the target and goes through the rise limit like any other.

When disengaged the command ramps down from its last value at
``failsafe_decel`` (the vehicle does not track it; it tells a gateway that
keeps following SPEED_CMD what to do). On (re-)engagement the limiter starts
from the ego's current speed, so engaging never commands a step.

The rise step itself is :func:`fs_ecu.model.limiter.rise_limited`, the one definition that the
certificate's closed-loop check compiles too; this class adds the clamp, the cap and the ramp.
"""

from __future__ import annotations

import math

from fs_ecu.model.limiter import rise_limited

__all__ = ["CommandLimiter"]


class CommandLimiter:
    """Stateful per-cycle limiter; plain floats only (it runs every command cycle)."""

    __slots__ = ("r", "max_accel", "max_jerk", "failsafe_decel", "value", "rate")

    def __init__(self, r: float, max_accel: float, max_jerk: float, failsafe_decel: float) -> None:
        for key, val in (("r", r), ("max_accel", max_accel), ("max_jerk", max_jerk), ("failsafe_decel", failsafe_decel)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"limiter {key} must be a finite number > 0, got {val!r}")
        self.r = float(r)
        self.max_accel = float(max_accel)
        self.max_jerk = float(max_jerk)
        self.failsafe_decel = float(failsafe_decel)
        self.value = 0.0   # last SPEED_CMD (m/s), always in [0, r]
        self.rate = 0.0    # last rise rate (m/s^2), >= 0

    def reset(self, value: float) -> None:
        """Start from `value` (clamped to [0, r], NaN -> 0) with zero rise rate."""
        self.value = self._clamp(value)
        self.rate = 0.0

    def _clamp(self, v: float) -> float:
        if not (v > 0.0):  # also NaN
            return 0.0
        return v if v < self.r else self.r

    def engaged(self, target: float, dt: float, cap: float | None = None) -> float:
        """Next command towards `target` (lowered to `cap` if given): rise limited by accel and jerk,
        fall unlimited. `cap` is the driver's set speed (m/s); None or NaN: none."""
        r = self.r   # the clamp to [0, r] of _clamp, written out: this runs every cycle
        target = (target if target < r else r) if target > 0.0 else 0.0
        if cap is not None and cap < target:   # only lowers (a NaN cap compares False: no cap)
            target = cap if cap > 0.0 else 0.0
        self.value, self.rate = rise_limited(self.value, self.rate, target, dt, self.max_accel, self.max_jerk)
        return self.value

    def disengaged(self, dt: float) -> float:
        """Fail-safe ramp: down from the last value at failsafe_decel, to 0."""
        out = self.value - self.failsafe_decel * (dt if dt > 0.0 else 0.0)
        self.value = out if out > 0.0 else 0.0
        self.rate = 0.0
        return self.value
