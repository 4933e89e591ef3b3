"""Closed loop of the real core (Controls: guard, limiter, state machine) against scripted leads, no bus.

Used by the supervisor property tests: a core is engaged on a free road (no lead), then a lead
appears at a chosen state (a cut-in) and drives a chosen acceleration schedule. The plant is the
shared vehicle model with the ECU's zero-order hold: the core is stepped at its command rate, the
plant integrates every `dt`. Sensors are exact and fresh (inputs fed every command cycle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from fs_ecu.model.config import EcuConfig
from fs_ecu.vehicles.fs_ecu.values import EGO, RADAR
from fs_ecu.model.table import SafetyTable
from fs_ecu.model.vehicle import ego_accel, integrate_speed, lead_accel, lead_speed

from ecu_helpers import SignalBench

LeadAccel = Callable[[float], float]


@dataclass
class Outcome:
    min_gap: float          # m, over the run (<= 0: collision)
    min_target: float       # min_t l(z(t)) of the profile's criterion
    engaged_throughout: bool
    guard_states: frozenset


def run_cut_in(config: EcuConfig, table: SafetyTable | None, gap: float, rel: float, ego: float,
               lead: LeadAccel, horizon_s: float = 10.0, dt: float = 0.01,
               fallback_table: SafetyTable | str | None = "from-config") -> Outcome:
    """Engage on a free road at `ego`, then a lead appears at (gap, ego + rel) and accelerates as `lead(t)`."""
    core = SignalBench.make(config, table, allow_unverified=table is None, fallback_table=fallback_table)
    period = 1.0 / config.ecu.cmd_rate_hz
    now = 0.0
    while not core.controls.engaged:                       # free road: engages with no lead, like a driver would
        core.feed(EGO, {"SPEED": ego}, now)
        core.feed(RADAR, {"LEAD_VALID": 0.0, "LEAD_GAP": 0.0, "LEAD_REL_SPEED": 0.0}, now)
        core.step(now)
        now += period
        if now > 5.0:
            raise AssertionError("the core did not engage on a free road")
    core.controls.limiter.reset(ego)                       # cruising at ego when the lead cuts in
    veh, crit = config.vehicle, config.criterion
    v_ego, v_lead = ego, max(ego + rel, 0.0)
    per_cmd = max(1, int(round(period / dt)))
    min_gap, min_l = gap, crit.target(gap, v_ego)
    engaged_all = True
    states = set()
    v_cmd = v_ego
    for k in range(int(round(horizon_s / dt))):
        t = k * dt
        if k % per_cmd == 0:
            core.feed(EGO, {"SPEED": v_ego}, now + t)
            core.feed(RADAR, {"LEAD_VALID": 1.0, "LEAD_GAP": gap, "LEAD_REL_SPEED": v_lead - v_ego}, now + t)
            out = core.step(now + t)
            v_cmd = float(out.command["SPEED_CMD"])
            engaged_all &= bool(out.command["ENGAGED"])
            states.add(int(out.command["GUARD_STATE"]))
        a_e = ego_accel(v_cmd, v_ego, veh)
        a_l = lead_accel(float(lead(t)), v_lead, veh.model)
        ve_new = integrate_speed(v_ego, a_e, dt)
        vl_new = integrate_speed(v_lead, a_l, dt)
        gap += 0.5 * dt * ((lead_speed(v_lead, veh.model) + lead_speed(vl_new, veh.model)) - (v_ego + ve_new))
        v_ego, v_lead = ve_new, vl_new
        min_gap = min(min_gap, gap)
        min_l = min(min_l, crit.target(gap, v_ego))
        if gap <= 0.0:                            # a collision: the run ends there (min_gap <= 0 records it)
            break
    return Outcome(min_gap, min_l, engaged_all, frozenset(states))


def lead_schedules(d_min: float, d_max: float) -> dict[str, LeadAccel]:
    """The adversaries of the property test: piecewise-constant leads (verify's open-loop set, shortened)."""
    def switch(t1: float, a: float, b: float) -> LeadAccel:
        return lambda t: a if t < t1 else b
    out: dict[str, LeadAccel] = {"const_dmin": lambda t: d_min, "const_zero": lambda t: 0.0}
    for t1 in (0.5, 1.0, 2.0, 4.0):
        out[f"dmax_to_dmin@{t1:g}"] = switch(t1, d_max, d_min)
    out["dmin_dmax_dmin@1+2"] = lambda t: d_min if t < 1.0 or t >= 3.0 else d_max
    out["zero_to_dmin@1"] = switch(1.0, 0.0, d_min)
    return out


