"""The real ECU core (Controls) in the modelled loop: an exact plant for tests of the certified guard.

The plant is the certificate's model (docs/certify.md, assumptions): a = clip((v_cmd - v)/tau, u_min,
u_max), the command held for one period, the lead's acceleration any d(t) (here a function of time,
switching anywhere inside a period), its speed clamped at 0; integrated exactly on fine steps (the
offline ground truth's own steps). Inputs reach the ECU fresh and exact (no age, no noise: inside
the assumptions). A disengaged ECU leaves the car coasting (ACCEL_CMD 0, no driver).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.interface import CarState
from fs_ecu.ecu.states import Fault
from fs_ecu.model.config import EcuConfig
from offline_reach.certify.sim import _ego_step_s, _lead_step_s


@dataclass
class Run:
    t: list[float] = field(default_factory=list)
    gap: list[float] = field(default_factory=list)
    rel: list[float] = field(default_factory=list)
    ego: list[float] = field(default_factory=list)
    engaged: list[bool] = field(default_factory=list)
    outside_certified: list[bool] = field(default_factory=list)
    guard_state: list[int] = field(default_factory=list)
    min_l: float = np.inf
    min_gap: float = np.inf


def _cs(gap: float, rel: float, ego: float) -> CarState:
    return CarState(ego_speed=ego, lead_gap=gap, lead_rel_speed=rel, lead_valid=True, radar_fresh=True,
                    ego_fresh=True, radar_valid=True, ego_valid=True, frames_rejected=0)


def drive(ctl: Controls, cfg: EcuConfig, z0: tuple[float, float, float], lead_accel: Callable[[float], float],
          seconds: float, n_sub: int = 10) -> Run | None:
    """Engage at z0 (the plant held until the core is ACTIVE), then run `seconds` of the loop;
    None when the core does not engage there (its entry test refuses the state)."""
    T = 1.0 / cfg.ecu.cmd_rate_hz
    veh = cfg.vehicle
    h = cfg.criterion.h
    g, e = float(z0[0]), float(z0[2])
    L = float(z0[1]) + e
    t = 0.0
    for _ in range(cfg.ecu.reengage_cycles + 5):
        ctl.step(_cs(g, L - e, e), t)
        t += T
    if not ctl.engaged:
        return None
    run = Run()
    dt = T / n_sub
    for k in range(int(round(seconds / T))):
        cc = ctl.step(_cs(g, L - e, e), t)
        run.t.append(k * T)
        run.gap.append(g)
        run.rel.append(L - e)
        run.ego.append(e)
        run.engaged.append(bool(cc.engaged))
        run.outside_certified.append(bool(cc.faults & Fault.OUTSIDE_CERTIFIED))
        run.guard_state.append(int(cc.guard_state))
        for s in range(n_sub):
            v = cc.speed_cmd if cc.engaged else e          # disengaged: the car coasts
            L1, dl = _lead_step_s(L, lead_accel(k * T + s * dt), dt)
            e1, de = _ego_step_s(e, v, dt, veh.tau, veh.u_min, veh.u_max)
            g = g + dl - de
            L, e = L1, e1
            run.min_l = min(run.min_l, g - h * e)
            run.min_gap = min(run.min_gap, g)
        t += T
    return run
