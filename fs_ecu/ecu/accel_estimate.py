"""The ego's measured acceleration: the slope of its speed over a short window of accepted frames.

A 4-D table is read at the ego's actual acceleration. Neither vehicle reports it directly in a
form whose error can be bounded: the RAV4's accelerometer (opendbc's KINEMATICS.ACCEL_X) carries the
road grade and a bias of unknown size, so both vehicles derive it from their speed signal, whose
resolution is known. The estimate is the slope between the newest accepted speed and the oldest one
at least ``window_s`` older: the mean of the true acceleration over that span, so

    |a_est - a(t)| <= 2 q / W + J W / 2

with q the speed's half-resolution (0.005 m/s for EGO_SPEED's 0.01 m/s, 0.0014 m/s for the RAV4's
0.01 km/h), W the span actually used (>= window_s) and J the bound on the acceleration's rate. The
actuator model bounds J by (u_max - u_min) / tau_lo; for the paper vehicle and tau_lo = 0.2 s that
is 44 m/s^3, so W = 0.04 s gives 0.25 + 0.88 = 1.13 m/s^2 (and the speed sensor's own error comes
on top). The bound is a property of the signal; the 4-D table's lookup at the estimate does not
carry it (a decision that does is a 4-D certificate's). Plain floats, no numpy: it runs per cycle.
"""

from __future__ import annotations

from collections import deque

from fs_ecu.model.accel_error import DEFAULT_WINDOW_S, error_bound   # the bound: one definition, in the model

__all__ = ["SpeedSlope", "DEFAULT_WINDOW_S", "error_bound"]


class SpeedSlope:
    """Feed each accepted speed sample (its receive time and value); :attr:`accel` is the slope over at
    least ``window_s`` (None until the samples span it, and again after a gap longer than ``max_gap_s``)."""

    __slots__ = ("window_s", "max_gap_s", "_samples", "_last_t", "accel")

    def __init__(self, window_s: float = DEFAULT_WINDOW_S, max_gap_s: float = 0.25) -> None:
        if not window_s > 0.0 or not max_gap_s > 0.0:
            raise ValueError(f"window_s and max_gap_s must be > 0 s, got {window_s!r}, {max_gap_s!r}")
        self.window_s = float(window_s)
        self.max_gap_s = float(max_gap_s)
        self._samples: deque[tuple[float, float]] = deque()
        self._last_t: float | None = None
        self.accel: float | None = None

    def update(self, t: float, speed: float) -> float | None:
        """A new accepted sample at receive time `t`; the same time again changes nothing."""
        last = self._last_t
        if last is not None and t <= last:
            return self.accel
        samples = self._samples
        if last is not None and t - last > self.max_gap_s:   # a stale stretch: a slope across it says nothing
            samples.clear()
        self._last_t = t
        samples.append((t, speed))
        # drop the oldest while the next one is still at least a window old
        while len(samples) > 2 and t - samples[1][0] >= self.window_s:
            samples.popleft()
        t0, v0 = samples[0]
        self.accel = (speed - v0) / (t - t0) if t - t0 >= self.window_s else None
        return self.accel
