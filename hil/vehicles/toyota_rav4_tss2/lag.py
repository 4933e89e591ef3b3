"""How the RAV4's actuator lag changes the closed loop's minimum headway margin (docs/toyota_rav4.md).

    python -m hil.vehicles.toyota_rav4_tss2.lag ../shared/data/rav4_drive_2020-07-08_1hz.csv ../shared/data/rav4_drive_2020-07-26_1hz.csv
    python -m hil.vehicles.toyota_rav4_tss2.lag DRIVES --profile toyota_rav4_tss2_lag --dead-time 0.1 --lags 0.2,0.4,0.6,1

The 3-D table certifies the loop a = clip((v_cmd - v)/tau, u_min, u_max) applied instantly; the
4-D table of toyota_rav4_tss2_lag (and its certificate) the loop behind a lag in [0.2, 0.6] s and a
dead time <= 0.1 s. The car applies ACCEL_CMD through a first-order lag behind the dead time. Each
drive is replayed (lockstep, the profile's shipped table guarding) with each lag; the margin is the
criterion l = gap - h * v_ego (h = 0.4 s) at its smallest while the ECU drove with a lead ahead.
OUTSIDE_CERTIFIED episodes while engaged are split by what came before: an entry (the guard had no
lead, unusable inputs or no engagement in the cycle before: a new start) or a certified state.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.states import Fault
from hil.drives import load_drive
from hil.harness import ReplayOptions, actuator_note, resolve_ecu, run_replay

__all__ = ["lag_row", "main", "LAGS"]

LAGS = (0.0, 0.2, 0.5, 1.0)
MIN_SPEED = 5.0     # m/s


def outside_episodes(tr: Any) -> tuple[int, int]:
    """(entries, from certified): OUTSIDE_CERTIFIED episodes while engaged, by the ECU cycle before
    (within 50 ms: the 30 ms ACC_CONTROL cycle on the 10 ms trace)."""
    oc = ((tr["fault"].astype(int) & int(Fault.OUTSIDE_CERTIFIED)) > 0) & (tr["engaged"] == 1)
    certified = np.isin(tr["guard_state"].astype(int), (int(GuardState.NOMINAL), int(GuardState.OVERRIDE)))
    ok_before = certified & (tr["engaged"] == 1) & ~oc
    entries = from_cert = 0
    for i in np.flatnonzero(oc[1:] & ~oc[:-1]) + 1:
        if ok_before[max(0, i - 5):i].all():
            from_cert += 1
        else:
            entries += 1
    return entries, from_cert


def lag_row(drive_spec: str, lag_s: float, profile: str = "toyota_rav4_tss2", dead_time_s: float = 0.0,
            say: Any = None) -> dict[str, Any]:
    """One drive with one lag; `say` gets the replay's actuator note (a car outside the profile's interval)
    before the run starts."""
    drive = load_drive(drive_spec)
    setup = resolve_ecu(profile, "default")
    opt = ReplayOptions(vehicle="toyota_rav4_tss2", lag_s=lag_s, dead_time_s=dead_time_s)
    note = actuator_note(opt, setup.config)
    if note is not None and say is not None:
        say(f"{drive.name}, lag {lag_s:g} s: note: {note}")
    res = run_replay(drive, setup, opt)
    tr = res.trace
    flagged = (tr["fault"].astype(int) & int(Fault.OUTSIDE_CERTIFIED)) > 0
    status = tr["ecu_state"].astype(int) >= 0      # every cycle the ECU ran (the trace holds its status)
    entries, from_cert = outside_episodes(tr)
    h = float(setup.config.criterion.h)
    on = np.isfinite(tr["gap"]) & (tr["engaged"] == 1)
    margin = tr["gap"][on] - h * tr["v"][on]
    k = int(np.argmin(margin)) if margin.size else -1
    moving = on & (tr["v"] > MIN_SPEED)          # as the headway metrics: at a crawl a margin means little
    m_mov = tr["gap"][moving] - h * tr["v"][moving]
    j = int(np.argmin(m_mov)) if m_mov.size else -1
    return {"drive": drive.name, "lag_s": lag_s, "min_margin_m": float(margin[k]) if k >= 0 else math.nan,
            "at_t_s": float(tr["t"][on][k]) if k >= 0 else math.nan,
            "min_margin_moving_m": float(m_mov[j]) if j >= 0 else math.nan,
            "moving_at_t_s": float(tr["t"][moving][j]) if j >= 0 else math.nan,
            "min_headway_moving_s": float(np.min(tr["gap"][moving] / tr["v"][moving])) if j >= 0 else math.nan,
            "min_gap_m": float(np.min(tr["gap"][on])) if margin.size else math.nan,
            "collisions": sum(e["event"] == "collision" for e in res.events),
            "overrides": int(res.ecu_stats["core"]["overrides"]),
            "panda_blocked": res.frames["panda"].get("blocked_total"), "engaged_share": float(np.mean(tr["engaged"])),
            "certificate": res.setup["certificate"], "actuator_note": note,
            "outside_share": float(np.mean(flagged[status])) if status.any() else math.nan,
            "outside_entries": entries, "outside_from_certified": from_cert}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("drives", nargs="+")
    ap.add_argument("--lags", default=",".join(str(x) for x in LAGS))
    ap.add_argument("--profile", default="toyota_rav4_tss2", help="the ECU's profile (its shipped table guards)")
    ap.add_argument("--dead-time", type=float, default=0.0, help="the car's dead time (s, a whole number of 10 ms)")
    a = ap.parse_args(argv)
    print("| drive | lag (s) | min l (m) | at t (s) | min l above 5 m/s (m) | at t (s) | min headway above 5 m/s (s) "
          "| min gap (m) | collisions | guard overrides | panda blocked | engaged | certificate | cycles OUTSIDE_CERTIFIED "
          "| OUTSIDE_CERTIFIED: entries / from certified |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for spec in a.drives:
        for lag in (float(x) for x in a.lags.split(",")):
            r = lag_row(spec, lag, a.profile, a.dead_time, say=lambda m: print(m, file=sys.stderr, flush=True))
            print(f"| {r['drive']} | {lag:g} | {r['min_margin_m']:.2f} | {r['at_t_s']:.1f} | "
                  f"{r['min_margin_moving_m']:.2f} | {r['moving_at_t_s']:.1f} | {r['min_headway_moving_s']:.2f} | "
                  f"{r['min_gap_m']:.2f} | "
                  f"{r['collisions']} | {r['overrides']} | {r['panda_blocked']} | {r['engaged_share']:.2f} | "
                  f"{r['certificate']} | {r['outside_share']:.1%} | "
                  f"{r['outside_entries']} / {r['outside_from_certified']} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
