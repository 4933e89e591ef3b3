"""`fs-ecu run` (the ECU on a python-can bus) and `fs-ecu demo` (a scripted run on the virtual bus).

Exit codes (fs_ecu.cli_runner): 0 normal end (`run` also after SIGINT/SIGTERM: that is how
an ECU is stopped), 1 the CAN bus could not be opened, 2 invalid config, table, log file or
arguments, 130 Ctrl-C before `run` is running; one line on stderr, no traceback. Everything
is checked before the bus is opened, and the --log file is opened only after the bus.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import uuid
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import can

from .cli_paths import check_figure_file, check_log_file
from .cli_runner import RunFailure, UsageError
from .config import ConfigError, EcuConfig, load_config
from .controller import ParameterError
from .figures import save_figure
from .guard import GuardState, load_guard_table
from .table import SafetyTable, TableError

__all__ = ["register", "bus_config", "prepare", "cmd_run", "cmd_demo", "set_realtime", "UsageError"]


def _info(msg: str) -> None:
    print(f"fs-ecu: {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ arguments
def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="PROFILE_OR_YAML", default=None,
                   help="profile name (paper, original_distance, original_headway, paper_literal) "
                        "or a YAML file (default: paper)")
    p.add_argument("--table", metavar="PATH|default|none", default=None,
                   help="safety table for the guard (default: the config's guard.table)")
    p.add_argument("--allow-unverified", action="store_true",
                   help="engage even without a safety table (GUARD_STATE=DISABLED)")
    p.add_argument("--cmd-rate", type=float, metavar="HZ", default=None,
                   help="CRUISE_CMD rate in Hz (default: the config's ecu.cmd_rate_hz; 1..100)")


def register(subparsers: Any) -> None:
    run = subparsers.add_parser(
        "run", help="run the ECU on a CAN bus until SIGINT/SIGTERM",
        description="Run the ECU on any python-can interface. Omitted --interface/--channel/--bitrate "
                    "fall back to python-can's config file (~/.canrc, ~/.can, /etc/can.conf, or "
                    "--can-config) and the CAN_INTERFACE / CAN_CHANNEL / CAN_BITRATE environment variables.",
    )
    run.add_argument("--interface", "-i", default=None, help="python-can interface (socketcan, virtual, pcan, ...)")
    run.add_argument("--channel", "-c", default=None, help="channel (can0, vcan0, ...)")
    run.add_argument("--bitrate", type=int, default=None, help="bitrate in bit/s (interfaces that set it)")
    run.add_argument("--can-config", metavar="FILE", default=None, help="python-can config file to read")
    run.add_argument("--can-context", metavar="SECTION", default=None, help="section of the python-can config file")
    _add_common(run)
    run.add_argument("--log", metavar="FILE", default=None,
                     help="record all RX/TX frames with python-can's Logger (format by suffix: .log .asc .blf .csv "
                          "...); an existing FILE is refused unless --log-append or --overwrite")
    run.add_argument("--log-append", action="store_true",
                     help="add to an existing --log (python-can append=True: .log .csv .blf .txt .db)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing --log")
    run.add_argument("--duration", type=float, metavar="S", default=None, help="stop after S seconds")
    run.add_argument("--rt-priority", type=int, metavar="N", default=None,
                     help="run the ECU loop under SCHED_FIFO priority N (1..99; Linux, needs root or "
                          "CAP_SYS_NICE): sub-millisecond command jitter on a loaded host")
    run.set_defaults(func=cmd_run)

    demo = subparsers.add_parser(
        "demo", help="scripted lead-braking run on the virtual bus, printing a trace",
        description="A self-contained closed loop on python-can's virtual bus under a simulated clock: a "
                    "scripted lead (cruise, hard braking, recovery) and the vehicle model as the plant; "
                    "the ECU is the same EcuNode that `run` uses.",
    )
    _add_common(demo)
    demo.add_argument("--scenario", choices=sorted(SCENARIOS), default="braking",
                      help="scripted lead: braking (default) or cut-in")
    demo.add_argument("--seconds", type=float, default=16.0, help="simulated duration (default 16)")
    demo.add_argument("--every", type=float, default=0.5, help="trace line interval in s (default 0.5)")
    demo.add_argument("--plot", metavar="PNG", default=None, help="also write a matplotlib PNG of the run")
    demo.set_defaults(func=cmd_demo)


# -------------------------------------------------------------- preparation
def prepare(args: argparse.Namespace) -> tuple[EcuConfig, SafetyTable | None]:
    """Config (+ --cmd-rate) and table from the arguments; UsageError (exit 2) on any problem."""
    try:
        config = load_config(args.config)
    except ConfigError as exc:
        raise UsageError(f"invalid config: {exc}") from None
    if args.cmd_rate is not None:
        try:
            config = replace(config, ecu=replace(config.ecu, cmd_rate_hz=args.cmd_rate))
        except ParameterError as exc:
            raise UsageError(f"--cmd-rate: {exc}") from None
    spec = args.table if args.table is not None else config.guard.table
    relative_to = None
    if args.table is None and config.source.endswith((".yaml", ".yml")):
        relative_to = Path(config.source).parent
    try:
        table = load_guard_table(config, spec, relative_to=relative_to)
    except TableError as exc:
        raise UsageError(f"invalid safety table: {exc}") from None
    return config, table


def bus_config(args: argparse.Namespace) -> dict[str, Any]:
    """python-can bus kwargs: the command line, then python-can's env variables and config file."""
    given = {k: v for k, v in (("interface", args.interface), ("channel", args.channel),
                               ("bitrate", args.bitrate)) if v is not None}
    try:
        cfg = dict(can.util.load_config(path=args.can_config, config=given, context=args.can_context))
    except can.CanInterfaceNotImplementedError as exc:
        if '"None"' in str(exc):  # python-can found no interface anywhere
            cfg = {}
        else:
            raise UsageError(f"CAN interface: {exc}") from None
    if not cfg.get("interface"):
        raise UsageError("no CAN interface: give --interface, set CAN_INTERFACE, or configure python-can's "
                         "config file (~/.canrc)")
    return cfg


def _open_log(path: str, options: dict[str, Any], channel: Any) -> can.Listener:
    """The recording, opened only once the bus is open (a failed start must not touch FILE)."""
    if Path(path).name.lower().endswith((".log", ".log.gz")) and channel is not None:
        options = {**options, "channel": str(channel)}  # candump names TX frames by this channel
    try:
        return can.Logger(path, **options)
    except (ValueError, OSError, ImportError) as exc:
        raise RunFailure(f"--log {path}: {exc}") from None


# --------------------------------------------------------------------- run
def cmd_run(args: argparse.Namespace) -> int:
    """`fs-ecu run`: the ECU on a real (or virtual) bus until SIGINT/SIGTERM or --duration."""
    from .node import EcuNode

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.rt_priority is not None and not 1 <= args.rt_priority <= 99:
        raise UsageError(f"--rt-priority must be in 1..99, got {args.rt_priority}")
    config, table = prepare(args)
    kwargs = bus_config(args)
    log_options = check_log_file(args.log, overwrite=args.overwrite, append=args.log_append) if args.log else {}
    if (args.overwrite or args.log_append) and not args.log:
        raise UsageError("--overwrite / --log-append need --log FILE")
    # Receive filters for our two input IDs: in the kernel on SocketCAN.
    from .node import rx_filters
    try:
        bus = can.Bus(can_filters=rx_filters(), **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
        raise RunFailure(f"cannot open CAN bus {kwargs}: {exc}") from None
    log = None
    try:
        log = _open_log(args.log, log_options, kwargs.get("channel")) if args.log else None
        node = EcuNode(bus, config, table, allow_unverified=args.allow_unverified, log=log)
    except BaseException as exc:
        if log is not None:
            log.stop()
        bus.shutdown()
        if isinstance(exc, ValueError):
            raise UsageError(str(exc)) from None
        raise

    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    guard = "table " + (f"{table.source} (TABLE_ID 0x{table.table_id:04X})" if table else "none")
    _info(f"running on {kwargs.get('interface')}:{kwargs.get('channel')} profile={config.name} {guard} "
          f"cmd={config.ecu.cmd_rate_hz:g} Hz status={config.ecu.status_rate_hz:g} Hz")
    if table is None:
        _info("no safety table: " + ("engaging unverified (GUARD_STATE=DISABLED)" if args.allow_unverified
                                     else "the ECU will not engage (use --allow-unverified)"))
    if args.rt_priority is not None:
        _info(set_realtime(args.rt_priority))
    try:
        rc = node.run(stop, duration=args.duration)
    finally:
        node.shutdown()  # idempotent; also stops (flushes) the log
        bus.shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    _info("stopped; stats " + json.dumps(node.stats.as_dict(), sort_keys=True))
    return rc


def set_realtime(priority: int) -> str:
    """Put the calling thread under SCHED_FIFO; returns a line saying what happened."""
    import os
    if not hasattr(os, "sched_setscheduler"):
        return "--rt-priority: SCHED_FIFO is not available on this platform; default scheduling"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return f"--rt-priority: cannot set SCHED_FIFO ({exc.strerror or exc}); default scheduling"
    return f"SCHED_FIFO priority {priority}"


# -------------------------------------------------------------------- demo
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
    from .codec import FsCodec
    from .node import EcuNode
    from .vehicle import ego_accel, integrate_speed, lead_accel, lead_speed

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
