"""`fs-ecu demo`: a scripted lead against the real ECU on python-can's virtual bus (simulated clock).

The vehicle side of a tiny HIL: the lead follows a script, the ego follows the shared vehicle
model, and the ECU is the same EcuNode that `fs-ecu run` uses. It lives here, not in
fs_ecu.ecu, because it plays the car (and plots), which the ECU runtime must not depend on.
"""

from __future__ import annotations

import argparse
import math
import uuid
from dataclasses import dataclass
from typing import Any, Callable

import can

from fs_ecu.cli_paths import check_figure_file
from fs_ecu.cli_runner import UsageError
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.run import _info, add_common, prepare
from fs_ecu.plots import save_figure

__all__ = ["register", "cmd_demo", "SCENARIOS"]


def register(subparsers: Any) -> None:
    demo = subparsers.add_parser(
        "demo", help="scripted lead-braking run on the virtual bus, printing a trace",
        description="A self-contained closed loop on python-can's virtual bus under a simulated clock: a "
                    "scripted lead (cruise, hard braking, recovery) and the vehicle model as the plant; "
                    "the ECU is the same EcuNode that `run` uses.",
    )
    add_common(demo)
    demo.add_argument("--scenario", choices=sorted(SCENARIOS), default="braking",
                      help="scripted lead: braking (default) or cut-in")
    demo.add_argument("--seconds", type=float, default=16.0, help="simulated duration (default 16)")
    demo.add_argument("--every", type=float, default=0.5, help="trace line interval in s (default 0.5)")
    demo.add_argument("--plot", metavar="PNG", default=None, help="also write a matplotlib PNG of the run")
    demo.set_defaults(func=cmd_demo)


@dataclass(frozen=True)
class _Scenario:
    """A scripted lead for the demo: initial state, lead acceleration and presence over time."""

    text: str
    v_ego: float
    v_lead: float
    gap: float
    accel: Callable[[float], float]
    present: Callable[[float], bool] = lambda t: True
    cut_in: tuple[float, float] | None = None   # (time, gap) at which the lead appears


def _braking_accel(t: float) -> float:
    if 3.0 <= t < 8.0:
        return -3.5
    if 10.0 <= t < 15.0:
        return 1.5
    return 0.0


SCENARIOS = {
    "braking": _Scenario("lead at 20 m/s brakes at 3.5 m/s^2 to 2.5 m/s (3..8 s), accelerates (10..15 s)",
                         20.0, 20.0, 35.0, _braking_accel),
    "cut-in": _Scenario("no lead, ego speeds up to r; at t = 3 s a lead at 22 m/s cuts in 20 m ahead",
                        25.0, 22.0, 20.0, lambda t: 0.0, present=lambda t: t >= 3.0, cut_in=(3.0, 20.0)),
}


def cmd_demo(args: argparse.Namespace) -> int:
    """`fs-ecu demo`: closed loop in lockstep on the virtual bus; prints a trace."""
    from fs_ecu.can.codec import FsCodec
    from fs_ecu.ecu.node import EcuNode
    from fs_ecu.model.vehicle import ego_accel, integrate_speed, lead_accel, lead_speed

    if not (math.isfinite(args.seconds) and 0 < args.seconds <= 600):
        raise UsageError(f"--seconds must be in (0, 600], got {args.seconds}")
    if args.plot:
        check_figure_file(args.plot, "--plot")
    config, table = prepare(args)
    allow = args.allow_unverified or table is None
    if table is None and not args.allow_unverified:
        _info("no safety table for this profile yet: demo runs unverified (GUARD_STATE=DISABLED)")
    channel = f"fs-ecu-demo-{uuid.uuid4().hex[:8]}-bus"  # no trailing digits (BLF channel field)
    ecu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    car_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        node = EcuNode(ecu_bus, config, table, allow_unverified=allow)
        car = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
        veh = config.vehicle
        dt = 0.01
        radar_every = max(1, round(config.ecu.radar_period_s / dt))
        ego_every = max(1, round(config.ecu.ego_period_s / dt))
        sc = SCENARIOS[args.scenario]
        v_ego, v_lead, gap = sc.v_ego, sc.v_lead, sc.gap
        cmd = {"SPEED_CMD": 0.0, "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0}
        status = {"STATE": 0, "FAULT": 0, "GUARD_VALUE": 0.0}
        trace: list[tuple[float, ...]] = []
        every = max(1, round(args.every / dt))
        steps = int(round(args.seconds / dt))
        print(f"fs-ecu demo: profile={config.name} table={'none' if table is None else table.source} "
              f"cmd={config.ecu.cmd_rate_hz:g} Hz; scenario {args.scenario}: {sc.text}")
        print(f"{'t[s]':>5} {'lead':>6} {'ego':>6} {'gap':>6} {'cmd':>6} eng reg {'guard':<10} {'V[m]':>7} state")
        min_gap = math.inf
        for k in range(steps + 1):
            t = k * dt
            present = sc.present(t)
            if sc.cut_in is not None and abs(t - sc.cut_in[0]) < dt / 2:
                gap = sc.cut_in[1]
            if k % ego_every == 0:
                car_bus.send(car.encode("EGO_SPEED", {"SPEED": round(min(v_ego, 70.0), 2)}, t))
            if k % radar_every == 0:
                car_bus.send(car.encode("RADAR_LEAD", {"LEAD_GAP": round(min(max(gap, 0.0), 300.0), 2),
                                                       "LEAD_REL_SPEED": round(max(min(v_lead - v_ego, 50.0), -50.0), 2),
                                                       "LEAD_VALID": int(present)}, t))
            node.service(t)
            while (msg := car_bus.recv(timeout=0)) is not None:
                res = car.receive(msg)
                if res is not None:
                    (cmd if res[0] == "CRUISE_CMD" else status).update(res[1])
            if k % every == 0:
                g = GuardState(int(cmd["GUARD_STATE"])).name
                state = ("INIT", "ACTIVE", "FAIL_SAFE", "SHUTDOWN")[int(status["STATE"])]
                lead_txt, gap_txt = (f"{v_lead:6.2f}", f"{gap:6.2f}") if present else (f"{'-':>6}", f"{'-':>6}")
                print(f"{t:5.2f} {lead_txt} {v_ego:6.2f} {gap_txt} {cmd['SPEED_CMD']:6.2f} "
                      f"{int(cmd['ENGAGED']):>3} {int(cmd['REGION']):>3} {g:<10} {status['GUARD_VALUE']:7.2f} {state}")
            nan = math.nan
            trace.append((t, v_lead if present else nan, v_ego, gap if present else nan, float(cmd["SPEED_CMD"]),
                          float(cmd["ENGAGED"]), float(cmd["GUARD_STATE"])))
            # plant: ego tracks SPEED_CMD when engaged, holds its speed otherwise (driver)
            a_ego = ego_accel(float(cmd["SPEED_CMD"]), v_ego, veh) if cmd["ENGAGED"] else 0.0
            a_lead = lead_accel(sc.accel(t), v_lead, veh.model)
            gap += (lead_speed(v_lead, veh.model) - v_ego) * dt
            v_ego = integrate_speed(v_ego, a_ego, dt)
            v_lead = integrate_speed(v_lead, a_lead, dt) if veh.model == "corrected" else v_lead + a_lead * dt
            if present:
                min_gap = min(min_gap, gap)
        node.shutdown(steps * dt + dt)
        st = node.stats
        if min_gap <= 0.0:
            print("COLLISION in the simulation (gap reached 0)")
        print(f"min gap {min_gap:.2f} m; engaged {st.core.engaged_cycles}/{st.core.cycles} command cycles; "
              f"guard overrides {st.overrides}; frames rejected {st.codec.rejected_total}")
        if args.plot:
            _plot_demo(trace, args.plot, f"{config.name}, {args.scenario}")
            print(f"plot: {args.plot}")
    finally:
        ecu_bus.shutdown()
        car_bus.shutdown()
    return 0


def _plot_demo(trace: list[tuple[float, ...]], path: str, name: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    arr = np.array(trace)
    t = arr[:, 0]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax1.plot(t, arr[:, 1], label="lead speed")
    ax1.plot(t, arr[:, 2], label="ego speed")
    ax1.plot(t, arr[:, 4], "--", label="SPEED_CMD")
    ax1.fill_between(t, 0, arr[:, 5] * max(1.0, float(np.nanmax(arr[:, 1:3]))), color="g", alpha=0.08,
                     label="ENGAGED")
    ax1.set_ylabel("m/s")
    ax1.legend(loc="upper right")
    ax1.set_title(f"fs-ecu demo ({name}): ECU on the virtual bus, simulated clock")
    ax2.plot(t, arr[:, 3], color="k", label="gap")
    ax2.set_ylabel("gap [m]")
    ax2.set_xlabel("t [s]")
    ax3 = ax2.twinx()
    ax3.step(t, arr[:, 6], where="post", color="tab:red", alpha=0.6, label="GUARD_STATE")
    ax3.set_yticks(range(len(GuardState)), [g.name for g in GuardState])
    ax2.legend(loc="upper left")
    fig.tight_layout()
    save_figure(fig, path)
