"""Car-following metrics of a replay, and the same for the recorded human driver.

Definitions (the same for every column, so they compare):

* gap metrics use the time a vehicle is ahead: physically ahead for the
  simulated egos (including where the radar had lost it), recorded for the
  human; time headway = gap / ego speed, taken only where the ego drives
  faster than 5 m/s (as the data's README does: at a crawl it is meaningless);
  the shares below 0.4 s and 1.0 s are of that time;
* time to collision = gap / closing speed, where closing faster than 0.5 m/s;
* acceleration and jerk of the ego come from its speed differenced on the
  recording's own sample grid (1 Hz for the real drives, 10 Hz for the
  synthetic ones), for all columns alike;
* collisions: a vehicle ahead at or behind the front bumper (gap <= 0);
  counted once per contact;
* guard overrides / fail-safe events: entries into GUARD_STATE OVERRIDE and
  ECU STATE FAIL_SAFE as seen on the bus (CRUISE_CMD / ECU_STATUS).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fs_ecu.logs.drive import Drive

from .harness import ReplayResult
from .quality import limit_cycle_metrics

__all__ = ["replay_metrics", "human_metrics", "headway_by_speed", "panda_metrics", "PANDA_KEYS", "SPEED_BINS",
           "MIN_HEADWAY_SPEED"]

MIN_HEADWAY_SPEED = 5.0
SPEED_BINS = (5.0, 10.0, 15.0, 20.0, 25.0, 35.0)


def _entries(flag: np.ndarray) -> int:
    f = np.asarray(flag, bool)
    if f.size == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))


def _f(x: float | None, nd: int = 3) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


def headway_by_speed(v: np.ndarray, gap: np.ndarray) -> dict[str, float | None]:
    """Median time headway (s) per ego speed bin: the headway-vs-speed finding in numbers."""
    out: dict[str, float | None] = {}
    ok = np.isfinite(gap) & (v > MIN_HEADWAY_SPEED)
    for lo, hi in zip(SPEED_BINS[:-1], SPEED_BINS[1:]):
        m = ok & (v >= lo) & (v < hi)
        out[f"{lo:g}-{hi:g} m/s"] = _f(float(np.median(gap[m] / v[m])), 2) if m.sum() >= 5 else None
    return out


def _gap_metrics(v: np.ndarray, gap: np.ndarray, closing: np.ndarray, w: np.ndarray) -> dict[str, Any]:
    has = np.isfinite(gap)
    out: dict[str, Any] = {"time_with_lead_s": _f(float(w[has].sum()), 1)}
    out["min_gap_m"] = _f(float(gap[has].min())) if has.any() else None
    hw_mask = has & (v > MIN_HEADWAY_SPEED)
    if hw_mask.any():
        hw = gap[hw_mask] / v[hw_mask]
        ww = w[hw_mask]
        out["min_time_headway_s"] = _f(float(hw.min()))
        out["share_headway_below_0.4s"] = _f(float(ww[hw < 0.4].sum() / ww.sum()), 4)
        out["share_headway_below_1.0s"] = _f(float(ww[hw < 1.0].sum() / ww.sum()), 4)
    else:
        out["min_time_headway_s"] = None
        out["share_headway_below_0.4s"] = None
        out["share_headway_below_1.0s"] = None
    close = has & (closing > 0.5) & (gap > 0)
    out["min_ttc_s"] = _f(float((gap[close] / closing[close]).min())) if close.any() else None
    out["median_headway_by_speed_s"] = headway_by_speed(v, gap)
    return out


def _motion_metrics(t_grid: np.ndarray, v_grid: np.ndarray) -> dict[str, Any]:
    dt = np.diff(t_grid)
    a = np.diff(v_grid) / dt
    jerk = np.diff(a) / (0.5 * (dt[1:] + dt[:-1])) if a.size > 1 else np.zeros(0)
    return {
        "rms_accel_mps2": _f(float(np.sqrt(np.mean(a * a)))) if a.size else None,
        "rms_jerk_mps3": _f(float(np.sqrt(np.mean(jerk * jerk)))) if jerk.size else None,
        "max_decel_mps2": _f(float(-a.min())) if a.size else None,
        "mean_speed_mps": _f(float(np.mean(v_grid)), 2),
    }


def replay_metrics(res: ReplayResult, drive: Drive) -> dict[str, Any]:
    tr = res.trace
    t, v, gap = tr["t"], tr["v"], tr["gap"]
    dt = float(res.setup["dt"])
    w = np.full(t.shape, dt)
    closing = v - tr["lead_v"]
    out: dict[str, Any] = {"label": res.label, "profile": res.setup["profile"],
                           "controller": res.setup["controller"]["name"],
                           "table": res.setup["table"], "guard": res.setup["table_note"]}
    out.update(_gap_metrics(v, gap, closing, w))
    coll = [e for e in res.events if e["event"] == "collision"]
    out["collisions"] = len(coll)
    out["collisions_at_acquisition"] = sum(1 for e in coll if e.get("at_acquisition"))
    out["collision_time_s"] = _f(float(np.count_nonzero(tr["collision"]) * dt), 2)
    out["targets_behind_deferred"] = sum(1 for e in res.events if e["event"] == "target_behind_deferred")
    g = tr["guard_state"]
    out["guard_overrides"] = _entries(g == 1)
    out["guard_override_time_s"] = _f(float(np.count_nonzero(g == 1) * dt), 2)
    st = tr["ecu_state"]
    out["failsafe_events"] = _entries(st == 2)
    out["failsafe_time_s"] = _f(float(np.count_nonzero(st == 2) * dt), 2)
    out["engaged_share"] = _f(float(np.mean(tr["engaged"] == 1)), 4)
    grid = drive.t[(drive.t >= t[0]) & (drive.t <= t[-1])]
    out.update(_motion_metrics(grid, np.interp(grid, t, v)))
    out.update(limit_cycle_metrics(t, v, grid))
    out["distance_m"] = _f(float(tr["x"][-1] - tr["x"][0]), 1)
    fr = res.frames
    out["frames_sent"] = fr["sent"]
    out["frames_received"] = fr["received"]
    out["frames_rejected"] = fr["rejected"]
    out["frames_lost"] = fr["lost"]
    out.update(panda_metrics(fr))
    out["wall_s"] = _f(res.wall_s, 2)
    out["sim_per_wall"] = _f(res.sim_s / res.wall_s, 1) if res.wall_s > 0 else None
    return out


#: panda's figures of a vehicle behind a panda (its HIL loop's ``frames['panda']``: panda's own code)
PANDA_KEYS = ("panda_blocked", "panda_invalid_rx", "panda_relay_malfunction", "panda_rx_checks_valid_from_s",
              "panda_rx_checks_invalid_ticks", "panda_controls_allowed_share",
              "panda_controls_allowed_while_cruise_share", "acc_control_rate_hz", "acc_control_max_gap_ms")


def panda_metrics(frames: dict[str, Any]) -> dict[str, Any]:
    """panda's blocked TX, invalid RX, relay, RX checks and controls allowed; ACC_CONTROL's timing (or nothing)."""
    p = frames.get("panda")
    if not p or not p.get("available"):
        return {}
    acc = frames.get("acc_control", {})
    t0 = p["rx_checks_valid_from"]
    return {"panda_blocked": p["blocked_total"], "panda_invalid_rx": p["invalid_rx_total"],
            "panda_relay_malfunction": p["relay_malfunction"],
            "panda_rx_checks_valid_from_s": None if t0 is None else _f(t0 - p.get("t_first", 0.0), 3),
            "panda_rx_checks_invalid_ticks": p["rx_checks_invalid_ticks"],
            "panda_controls_allowed_share": _f(p["controls_allowed_share"], 4),
            "panda_controls_allowed_while_cruise_share": _f(p["controls_allowed_while_cruise_share"], 4),
            "acc_control_rate_hz": acc.get("rate_hz"), "acc_control_max_gap_ms": acc.get("max_gap_ms")}


def human_metrics(drive: Drive) -> dict[str, Any]:
    """The recorded driver, on the recording's samples (each stands for its interval)."""
    t, v, gap = drive.t, drive.ego_speed, drive.gap
    edges = np.concatenate([[t[0]], 0.5 * (t[1:] + t[:-1]), [t[-1]]])
    w = np.diff(edges)
    closing = -drive.rel_speed
    out: dict[str, Any] = {"label": "human", "profile": None, "controller": "recorded human driver",
                           "table": None, "guard": None}
    out.update(_gap_metrics(v, gap, closing, w))
    has = np.isfinite(gap)
    out["collisions"] = int(np.count_nonzero(has & (gap <= 0)))
    out["collisions_at_acquisition"] = 0
    out["collision_time_s"] = 0.0
    out["targets_behind_deferred"] = 0
    for key in ("guard_overrides", "guard_override_time_s", "failsafe_events", "failsafe_time_s", "engaged_share",
                "frames_sent", "frames_received", "frames_rejected", "frames_lost", "wall_s", "sim_per_wall"):
        out[key] = None
    out.update(_motion_metrics(t, v))
    out.update(limit_cycle_metrics(t, v, t))
    out["distance_m"] = _f(float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))), 1)
    return out
