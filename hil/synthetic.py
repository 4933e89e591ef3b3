"""Built-in synthetic drives, generated deterministically in code.

Each drive scripts the vehicles ahead of a human driver (speed profiles,
cut-ins, radar losses) and records what a car-following logger would: the
human's speed and the radar gap / relative speed to the nearest vehicle ahead,
at 10 Hz. The "human" is the Intelligent Driver Model (Treiber et al. 2000)
with a 1.5 s desired headway, a common stand-in for a careful driver. No
random numbers: the same name always gives the same arrays.

Built-ins: ``stop_and_go`` (a traffic wave), ``hard_brake`` (a lead braking
at 6 m/s^2 from 30 m/s), ``emergency_brake`` (9 m/s^2, beyond the
disturbance bound d_min = -3.5 m/s^2 the tables assume), ``cut_in``,
``lead_lost`` (the radar loses the lead for 8 s, then finds it slower and
closer), ``demo`` (all of these in one 6-minute drive; the default), and two
supervisor regressions: ``close_brake`` (:func:`close_brake_drive`: a driver
1.2 m behind a lead at 6 m/s when the lead brakes at d_min; engaging there
once crashed) and ``cut_in_close`` (:func:`cut_in_drive`: a car cuts in
outside the safe set and brakes). ``demo_braking`` and ``demo_cut_in`` are the
scenarios of ``fs-ecu demo`` (:func:`demo_drive`, any duration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np

from fs_ecu.logs.drive import Drive

__all__ = ["BUILTIN", "builtin_drive", "Vehicle", "Scenario", "simulate_human", "speed_profile",
           "close_brake_drive", "cut_in_drive", "demo_drive", "DEMO_SCENARIOS"]

SpeedFn = Callable[[float], float]


def speed_profile(points: list[tuple[float, float]], smooth_s: float = 2.0) -> SpeedFn:
    """Piecewise-linear speed through (t, v) points, smoothed by a raised-cosine blend.

    Smoothing keeps the lead's jerk bounded, as a real car's is.
    """
    ts = np.array([p[0] for p in points], dtype=float)
    vs = np.array([p[1] for p in points], dtype=float)
    grid = np.arange(ts[0], ts[-1] + 0.05, 0.05)
    raw = np.interp(grid, ts, vs)
    n = max(1, int(round(smooth_s / 0.05)))
    if n > 1:
        w = 0.5 - 0.5 * np.cos(2 * math.pi * (np.arange(n) + 0.5) / n)
        w /= w.sum()
        pad = np.concatenate([np.full(n, raw[0]), raw, np.full(n, raw[-1])])
        raw = np.convolve(pad, w, mode="same")[n:-n]
    def fn(t: float) -> float:
        return float(np.interp(t, grid, raw))
    return fn


def brake_profile(t_brake: float, v0: float, decel: float, t_end: float, t_start: float = 0.0) -> SpeedFn:
    """Constant speed v0, then braking at `decel` from t_brake down to standstill (jerk-limited entry)."""
    ramp = 0.3  # s to build up the deceleration
    def fn(t: float) -> float:
        if t <= t_brake:
            return v0
        dt = t - t_brake
        if dt < ramp:
            v = v0 - 0.5 * decel * dt * dt / ramp
        else:
            v = v0 - 0.5 * decel * ramp - decel * (dt - ramp)
        return max(v, 0.0)
    return fn


@dataclass(frozen=True)
class Vehicle:
    """A vehicle ahead: enters the lane at t_enter, `entry_gap` m ahead of the human, leaves at t_exit."""

    speed: SpeedFn
    t_enter: float = 0.0
    entry_gap: float = 30.0
    t_exit: float = math.inf


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    vehicles: tuple[Vehicle, ...]
    v0: float                                   # the human's initial speed
    radar_lost: tuple[tuple[float, float], ...] = ()
    description: str = ""


def simulate_human(sc: Scenario, dt: float = 0.01, sample_dt: float = 0.1,
                   T: float = 1.5, s0: float = 2.0, a_max: float = 1.5, b: float = 2.0,
                   v_des: float = 33.0, a_min: float = -8.0) -> Drive:
    """Drive the IDM human through the scenario and record it at `sample_dt`."""
    n = int(round(sc.duration / dt))
    every = int(round(sample_dt / dt))
    x, v = 0.0, sc.v0
    veh_x: list[float | None] = [None] * len(sc.vehicles)
    rec: list[tuple[float, float, float, float, float]] = []
    for k in range(n + 1):
        t = k * dt
        lead_gap, lead_v = math.inf, 0.0
        for i, car in enumerate(sc.vehicles):
            if t < car.t_enter or t >= car.t_exit:
                continue
            xi = veh_x[i]
            if xi is None:
                xi = veh_x[i] = x + car.entry_gap
            g = xi - x
            if 0.0 < g < lead_gap:
                lead_gap, lead_v = g, car.speed(t)
        if math.isfinite(lead_gap):
            dv = v - lead_v
            s_star = s0 + max(0.0, v * T + v * dv / (2.0 * math.sqrt(a_max * b)))
            acc = a_max * (1.0 - (v / v_des) ** 4 - (s_star / max(lead_gap, 0.1)) ** 2)
        else:
            acc = a_max * (1.0 - (v / v_des) ** 4)
        acc = max(acc, a_min)
        if v <= 0.0 and acc < 0.0:
            acc = 0.0
        if k % every == 0:
            seen = math.isfinite(lead_gap) and not any(a <= t < b_ for a, b_ in sc.radar_lost)
            rec.append((t, v, lead_gap if seen else math.nan, (lead_v - v) if seen else math.nan, acc))
        for i, car in enumerate(sc.vehicles):
            xi = veh_x[i]
            if xi is not None and car.t_enter <= t < car.t_exit:
                veh_x[i] = xi + car.speed(t) * dt
        v_new = max(v + acc * dt, 0.0)
        x += 0.5 * (v + v_new) * dt
        v = v_new
    a = np.array(rec)
    return Drive(sc.name, a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], source=f"builtin:{sc.name}",
                 description=sc.description, gap_resolution=0.0)


def _stop_and_go(t0: float = 0.0, cycles: int = 4, period: float = 40.0, v_hi: float = 12.0) -> list[tuple[float, float]]:
    pts = [(t0, v_hi)]
    for c in range(cycles):
        base = t0 + c * period
        pts += [(base + 8, v_hi), (base + 16, 1.0 if c % 2 else 0.0), (base + 22, 1.0 if c % 2 else 0.0),
                (base + 32, v_hi)]
    return pts


def _scenarios() -> dict[str, Scenario]:
    sg = Scenario("stop_and_go", 170.0, (Vehicle(speed_profile(_stop_and_go()), 0.0, 22.0),), 12.0,
                  description="a stop-and-go traffic wave: the lead slows from 12 m/s to a stop and back, 4 times")
    hb = Scenario("hard_brake", 60.0, (Vehicle(brake_profile(30.0, 30.0, 6.0, 60.0), 0.0, 47.0),), 30.0,
                  description="the lead brakes at 6 m/s^2 from 30 m/s to a stop at t = 30 s")
    eb = Scenario("emergency_brake", 50.0, (Vehicle(brake_profile(25.0, 30.0, 9.0, 50.0), 0.0, 47.0),), 30.0,
                  description="the lead brakes at 9 m/s^2 (beyond the tables' d_min = -3.5) from 30 m/s at t = 25 s")
    ci = Scenario("cut_in", 90.0, (
        Vehicle(speed_profile([(0, 25), (90, 25)]), 0.0, 40.0),
        Vehicle(speed_profile([(0, 21), (45, 21), (60, 25), (90, 25)]), 35.0, 30.0),
    ), 25.0, description="a car cuts in 30 m ahead of the recording car at 21 m/s (4 m/s slower) at t = 35 s")
    ll = Scenario("lead_lost", 100.0, (
        Vehicle(speed_profile([(0, 18), (30, 18), (40, 12), (70, 12), (85, 16), (100, 16)]), 0.0, 30.0),
    ), 18.0, radar_lost=((30.0, 38.0),),
        description="the radar loses the lead for 8 s (t = 30-38 s) while it slows from 18 to 12 m/s")
    # The demo: a stop-and-go wave, speeding up to the highway, a cut-in, a lost-and-found lead, a hard brake.
    demo_a = speed_profile(_stop_and_go(0.0, 3, 40.0, 12.0) + [(150, 20), (175, 28), (400, 28)])
    demo_b = speed_profile([(0, 26), (212, 26), (225, 27), (250, 27), (262, 20), (290, 20), (300, 26), (330, 26)])
    demo_b_full = _join(demo_b, brake_profile(330.0, 26.0, 6.0, 400.0), 330.0)
    demo = Scenario("demo", 360.0, (Vehicle(demo_a, 0.0, 22.0), Vehicle(demo_b_full, 200.0, 45.0)), 12.0,
                    radar_lost=((250.0, 258.0),),
                    description="stop-and-go wave (0-120 s), highway (150 s on), cut-in at 200 s, "
                                "radar lost 250-258 s while the lead slows, hard brake (6 m/s^2) at 330 s")
    return {s.name: s for s in (demo, sg, hb, eb, ci, ll)}


def close_brake_drive(gap0: float = 1.2, v_lead: float = 6.0, closing: float = 0.05, t_brake: float = 0.5,
                      d_lead: float = 3.5, gap_end: float = 1.03, duration: float = 20.0) -> Drive:
    """A driver closing slowly on a lead `gap0` m ahead when the lead brakes at `d_lead` to a stop.

    The recorded driver brakes from `t_brake` on at the constant deceleration that stops it
    `gap_end` m behind the stopped lead (the recording the supervisor issue was found with:
    1.03 m). Engaging the ECU here is engaging outside the safe set.
    """
    t = np.arange(0.0, duration + 1e-9, 0.1)
    vl = np.where(t < t_brake, v_lead, np.maximum(v_lead - d_lead * (t - t_brake), 0.0))
    ve0 = v_lead + closing
    stop_room = (gap0 - closing * t_brake) + v_lead ** 2 / (2.0 * d_lead) - gap_end
    if stop_room <= 0:
        raise ValueError(f"close_brake_drive: no room to stop {gap_end} m behind the lead")
    ve = np.where(t < t_brake, ve0, np.maximum(ve0 - ve0 ** 2 / (2.0 * stop_room) * (t - t_brake), 0.0))
    step = lambda v: np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.1)])  # noqa: E731
    gap = gap0 + step(vl) - step(ve)
    return Drive("close_brake", t, ve, gap, vl - ve, np.gradient(ve, t), source="builtin:close_brake",
                 description=f"driver {gap0:g} m behind a lead at {v_lead:g} m/s that brakes at {d_lead:g} m/s^2 "
                             f"at t = {t_brake:g} s (engaging here is engaging outside the safe set)",
                 gap_resolution=0.0)


def cut_in_drive(v: float = 20.0, gap: float = 10.0, rel: float = -2.0, t_cut: float = 10.0,
                 t_brake: float = 1.0, d_lead: float = 3.5, duration: float = 40.0) -> Drive:
    """Free road at `v`, then a car cuts in `gap` m ahead at `v + rel` and brakes at `d_lead` after `t_brake` s."""
    v_cut = max(v + rel, 0.0)
    car = Vehicle(_join(lambda t: v_cut, brake_profile(t_cut + t_brake, v_cut, d_lead, duration), t_cut + t_brake),
                  t_enter=t_cut, entry_gap=gap)
    sc = Scenario("cut_in_close", duration, (car,), v,
                  description=f"a car cuts in {gap:g} m ahead at {v_cut:g} m/s (ego {v:g} m/s) at t = {t_cut:g} s "
                              f"and brakes at {d_lead:g} m/s^2 {t_brake:g} s later")
    return simulate_human(sc, v_des=v)   # the driver cruises at v until the cut-in


def _join(first: SpeedFn, second: SpeedFn, t_switch: float) -> SpeedFn:
    return lambda t: first(t) if t < t_switch else second(t)


DEMO_SCENARIOS: dict[str, str] = {
    "braking": "lead at 20 m/s brakes at 3.5 m/s^2 to 2.5 m/s (3..8 s), accelerates (10..15 s)",
    "cut-in": "no lead, the driver cruises at 25 m/s; at t = 3 s a lead at 22 m/s cuts in 20 m ahead",
}


def demo_drive(scenario: str, seconds: float = 16.0) -> Drive:
    """A scenario of ``fs-ecu demo`` (:data:`DEMO_SCENARIOS`) as a drive of `seconds`."""
    if scenario == "braking":
        lead = speed_profile([(0.0, 20.0), (3.0, 20.0), (8.0, 2.5), (10.0, 2.5), (15.0, 10.0),
                              (max(seconds, 15.0) + 1.0, 10.0)], smooth_s=0.0)
        sc = Scenario("demo_braking", seconds, (Vehicle(lead, 0.0, 35.0),), 20.0,
                      description=DEMO_SCENARIOS["braking"])
        return simulate_human(sc)
    if scenario == "cut-in":
        sc = Scenario("demo_cut_in", seconds, (Vehicle(lambda t: 22.0, 3.0, 20.0),), 25.0,
                      description=DEMO_SCENARIOS["cut-in"])
        return simulate_human(sc, v_des=25.0)   # the driver cruises at 25 m/s until the cut-in
    raise KeyError(f"no demo scenario {scenario!r}; scenarios: {sorted(DEMO_SCENARIOS)}")


_SCENARIOS = _scenarios()
_BUILDERS: dict[str, Callable[[], Drive]] = {
    **{name: partial(simulate_human, sc) for name, sc in _SCENARIOS.items()},
    "close_brake": close_brake_drive,
    "cut_in_close": cut_in_drive,
    "demo_braking": lambda: demo_drive("braking"),
    "demo_cut_in": lambda: demo_drive("cut-in"),
}
BUILTIN: dict[str, str] = {
    **{name: sc.description for name, sc in _SCENARIOS.items()},
    "close_brake": "a driver 1.2 m behind a lead at 6 m/s when the lead brakes at 3.5 m/s^2 (supervisor regression)",
    "cut_in_close": "a car cuts in 10 m ahead at 18 m/s (ego 20 m/s), outside the safe set, then brakes at 3.5 m/s^2",
    "demo_braking": f"fs-ecu demo (16 s): {DEMO_SCENARIOS['braking']}",
    "demo_cut_in": f"fs-ecu demo --scenario cut-in (16 s): {DEMO_SCENARIOS['cut-in']}",
}
_CACHE: dict[str, Drive] = {}


def builtin_drive(name: str) -> Drive:
    """One of :data:`BUILTIN`, generated (once per process) deterministically."""
    if name not in _BUILDERS:
        raise KeyError(f"no built-in drive {name!r}; built-ins: {sorted(BUILTIN)}")
    if name not in _CACHE:
        _CACHE[name] = _BUILDERS[name]()
    return _CACHE[name]
