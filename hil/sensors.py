"""Emulated sensors: what the radar and the speed sensor put on the bus.

The harness asks each sensor what it measures at its DBC rate (RADAR_LEAD
20 Hz, EGO_SPEED 50 Hz; the periods come from the ECU profile, which mirrors
the DBC) and the vehicle side (:mod:`hil.vehicle_side`) encodes it (counter, CRC). Options model
real sensors: quantisation (the recorded radar reports whole metres), Gaussian
noise from a seeded generator (so lockstep runs stay bit-identical), a radar
range beyond which there is no target, and dropouts (intervals in which the
radar sends nothing at all, which the ECU must detect as stale input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RadarModel", "SpeedSensorModel", "quantise"]


def quantise(x: float, step: float) -> float:
    return x if step <= 0.0 else round(x / step) * step


@dataclass(frozen=True)
class RadarModel:
    gap_quant: float = 0.0          # m; 0: the DBC resolution only (0.01 m)
    rel_quant: float = 0.0          # m/s
    gap_noise: float = 0.0          # m, std of Gaussian noise
    rel_noise: float = 0.0          # m/s
    max_range: float = 250.0        # m; beyond: no target (the recorded radar's 252 m means none)
    dropouts: tuple[tuple[float, float], ...] = field(default=())   # [t0, t1) with no RADAR_LEAD frames

    def __post_init__(self) -> None:
        for key in ("gap_quant", "rel_quant", "gap_noise", "rel_noise"):
            val = getattr(self, key)
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"radar.{key} must be >= 0, got {val!r}")
        if not self.max_range > 0:
            raise ValueError(f"radar.max_range must be > 0, got {self.max_range!r}")
        for a, b in self.dropouts:
            if not (math.isfinite(a) and math.isfinite(b) and a < b):
                raise ValueError(f"radar dropout must be T0 < T1, got {a}:{b}")

    def silent(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.dropouts)

    def measure(self, present: bool, gap: float, rel: float,
                rng: np.random.Generator | None = None) -> tuple[float, float, int]:
        """(gap, rel, valid) the radar reports for a true gap / relative speed (gap <= 0 in a collision)."""
        if not present or gap > self.max_range:
            return 0.0, 0.0, 0
        if rng is not None and (self.gap_noise or self.rel_noise):
            gap += self.gap_noise * float(rng.standard_normal())
            rel += self.rel_noise * float(rng.standard_normal())
        gap = quantise(gap, self.gap_quant)
        rel = quantise(rel, self.rel_quant)
        # the signal range is 0..300 m / -50..50 m/s: a target at or behind the bumper reads 0
        gap = min(max(gap, 0.0), 300.0)
        rel = min(max(rel, -50.0), 50.0)
        return round(gap, 2), round(rel, 2), 1


@dataclass(frozen=True)
class SpeedSensorModel:
    quant: float = 0.0
    noise: float = 0.0

    def measure(self, v: float, rng: np.random.Generator | None = None) -> float:
        """The speed the sensor reports (0.01 m/s steps, 0..70 m/s) for a true speed."""
        if rng is not None and self.noise:
            v += self.noise * float(rng.standard_normal())
        v = quantise(v, self.quant)
        return round(min(max(v, 0.0), 70.0), 2)
