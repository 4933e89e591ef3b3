"""Assumptions of the certificate: one frozen record, every default read from the profile's ``ecu`` block.

The profile is the one the table was built for (``certify.config_of_table`` finds it by the table's
build record and its hash), so a vehicle's certificate rests on its own bus, not on the fs_ecu DBC's:

* T: the command period, 1 / ecu.cmd_rate_hz (fs_ecu 20 Hz: 0.05 s; the RAV4's ACC_CONTROL
  33.3 Hz: 0.03 s).
* latency_radar_s: oldest radar frame the ECU still uses, ecu.stale_periods x
  ecu.radar_period_s (3 x 50 ms = 0.15 s, the freshness limit, on both vehicles: RADAR_LEAD and the
  RAV4's TRACK_A are 20 Hz). It moves the FollowerStopper's inputs only: the fallback reads the ego
  speed alone.
* latency_ego_s: the same for the ego speed, stale_periods x ego_period_s (3 x 20 ms = 0.06 s:
  EGO_SPEED, the RAV4's SPEED 0x0B4). Kept apart from the radar's because the fallback's
  braking rests on it: with a 0.15 s old ego speed the held fallback command
  v_ego_meas - decel (tau + hold) may equal the current speed (no braking at all
  for a period), which no certificate can hide.
* e_gap, e_rel, e_ego: measurement error bounds, one encoding step of each input
  (ecu.gap_resolution_m, rel_speed_resolution_mps, ego_speed_resolution_mps: the fs_ecu DBC's
  0.01 m, 0.01 m/s, 0.01 m/s; the RAV4's TRACK_A 0.04 m, 0.025 m/s and SPEED 0.01 km/h: twice the
  rounding error of the quantisation). Real radars are noisier; pass larger bounds (docs/certify.md
  reports the effect).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import FollowerStopperParams
from offline_reach.certify.flow import (P_CRIT_H, P_DMAX, P_DMIN, P_EPS, P_FB_OFFSET, P_LAT_E, P_LAT_R, P_LAW,
                                        P_N_E, P_N_G, P_N_R, P_SIZE, P_SUBSTEPS, P_T, P_TAU, P_UMAX, P_UMIN)

__all__ = ["CertifyParams", "pack"]


@dataclass(frozen=True)
class CertifyParams:
    T: float = 0.05
    latency_radar_s: float = 0.15
    latency_ego_s: float = 0.06
    e_gap: float = 0.01
    e_rel: float = 0.01
    e_ego: float = 0.01
    substeps: int = 10          # sub-intervals per period for the gap integral and the criterion
    eps: float = 1e-7           # outward widening of every bound (float64 rounding of ~50 operations)
    lattice: float = 0.125      # F's lattice step (m/s); a power of 2 keeps grid sums exact
    f_split: int = 4            # ego sub-ranges per cell for the F-cell test

    def __post_init__(self) -> None:
        for key in ("T", "latency_radar_s", "latency_ego_s", "e_gap", "e_rel", "e_ego", "eps", "lattice"):
            val = getattr(self, key)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= 0):
                raise ValueError(f"{key} must be a finite number >= 0, got {val!r}")
        if self.T <= 0 or self.lattice <= 0:
            raise ValueError("T and lattice must be > 0")
        if int(self.substeps) < 1 or int(self.f_split) < 1:
            raise ValueError("substeps and f_split must be >= 1")

    @classmethod
    def from_config(cls, config: EcuConfig, **overrides: Any) -> "CertifyParams":
        ecu = config.ecu
        base: dict[str, Any]
        base = dict(T=1.0 / ecu.cmd_rate_hz,
                    latency_radar_s=ecu.stale_periods * ecu.radar_period_s,
                    latency_ego_s=ecu.stale_periods * ecu.ego_period_s,
                    e_gap=ecu.gap_resolution_m, e_rel=ecu.rel_speed_resolution_mps,
                    e_ego=ecu.ego_speed_resolution_mps)
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)

    def to_meta(self) -> dict[str, Any]:
        return asdict(self)


def pack(config: EcuConfig, cp: CertifyParams) -> np.ndarray:
    """The packed parameter vector of offline_reach.certify.flow for this closed loop."""
    ctrl = config.controller
    if not isinstance(ctrl, FollowerStopperParams):
        raise ValueError("certify needs a FollowerStopper closed loop (the fallback is the second action)")
    fb = config.fallback()
    p = np.zeros(P_SIZE)
    v = config.vehicle
    p[P_TAU], p[P_UMIN], p[P_UMAX] = v.tau, v.u_min, v.u_max
    p[P_DMIN], p[P_DMAX] = config.disturbance.d_min, config.disturbance.d_max
    p[P_T] = cp.T
    p[P_LAT_R], p[P_LAT_E] = cp.latency_radar_s, cp.latency_ego_s
    p[P_N_G], p[P_N_R], p[P_N_E] = cp.e_gap, cp.e_rel, cp.e_ego
    p[P_FB_OFFSET] = fb.offset
    p[P_CRIT_H] = config.criterion.h
    p[P_EPS] = cp.eps
    p[P_LAW:P_SUBSTEPS] = ctrl.law          # the model's FsLaw, in its field order
    p[P_SUBSTEPS] = int(cp.substeps)
    return p
