"""`fs-ecu run`: the ECU on a python-can bus (`fs-ecu demo` lives in hil.demo: it plays the vehicle side).

Exit codes (fs_ecu.cli_runner): 0 normal end (`run` also after SIGINT/SIGTERM: that is how
an ECU is stopped), 1 the CAN bus could not be opened, 2 invalid config, table, log file or
arguments, 130 Ctrl-C before `run` is running; one line on stderr, no traceback. Everything
is checked before the bus is opened, and the --log file is opened only after the bus.
"""

from __future__ import annotations

import argparse
import configparser
import gc
import json
import math
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

import can

from fs_ecu.cli_paths import check_log_file
from fs_ecu.cli_runner import RunFailure, UsageError
from fs_ecu.compiled import accelerator as compiled_accelerator
from fs_ecu.model.config import ConfigError, EcuConfig, load_config
from fs_ecu.model.controller import ParameterError
from fs_ecu.ecu.guard import load_guard_table
from fs_ecu.model.certificate import set_aside_note
from fs_ecu.model.table import SafetyTable, TableError
from fs_ecu.vehicles import DEFAULT_VEHICLE, get_vehicle, vehicle_names

__all__ = ["register", "add_common", "add_run_arguments", "bus_config", "check_bitrate", "prepare", "cmd_run", "set_realtime", "info", "UsageError"]


def info(msg: str) -> None:
    """A status line on stderr, prefixed `fs-ecu:` (stdout stays for data; `fs-ecu demo` says its lines the same way)."""
    print(f"fs-ecu: {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ arguments
def add_common(p: argparse.ArgumentParser) -> None:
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
    add_run_arguments(run)
    run.set_defaults(func=cmd_run)



def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The bus, vehicle, profile and log options of `fs-ecu run` (`fs-ecu maneuvers` takes the same)."""
    p.add_argument("--interface", "-i", default=None, help="python-can interface (socketcan, virtual, pcan, ...)")
    p.add_argument("--channel", "-c", default=None, help="channel (can0, vcan0, ...)")
    p.add_argument("--bitrate", type=int, default=None, help="bitrate in bit/s (interfaces that set it)")
    p.add_argument("--can-config", metavar="FILE", default=None, help="python-can config file to read")
    p.add_argument("--can-context", metavar="SECTION", default=None, help="section of the python-can config file")
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE, metavar="NAME",
                     help=f"vehicle interface, one of {', '.join(vehicle_names())} (default {DEFAULT_VEHICLE}: "
                          "our DBC; fs_ecu/vehicles/NAME, docs/architecture.md); its profile is the default --config")
    p.add_argument("--radar-channel", default=None, metavar="CHANNEL",
                     help="a vehicle whose radar has its own bus: the radar's channel on the same "
                          "interface; required for it (or radar_channel in the python-can config)")
    add_common(p)
    p.add_argument("--log", metavar="FILE", default=None,
                     help="record all RX/TX frames with python-can's Logger (format by suffix: .log .asc .blf .csv "
                          "...); an existing FILE is refused unless --log-append or --overwrite")
    p.add_argument("--log-append", action="store_true",
                     help="add to an existing --log (python-can append=True: .log .csv .blf .txt .db)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --log")
    p.add_argument("--duration", type=float, metavar="S", default=None, help="stop after S seconds")
    p.add_argument("--rt-priority", type=int, metavar="N", default=None,
                     help="run the ECU loop under SCHED_FIFO priority N (1..99; Linux, needs root or "
                          "CAP_SYS_NICE): sub-millisecond command jitter on a loaded host")
    p.add_argument("--compiled", choices=("auto", "on", "off"), default="auto",
                   help="the certified decision compiled with numba, the same function (auto: where numba "
                        "is installed, the reach extra; off: plain Python; docs/fs_ecu.md)")


# -------------------------------------------------------------- preparation
def prepare(args: argparse.Namespace) -> tuple[EcuConfig, SafetyTable | None]:
    """Config (+ --cmd-rate) and table from the arguments; UsageError (exit 2) on any problem."""
    spec = args.config
    if spec is None and getattr(args, "vehicle", None):
        try:
            spec = get_vehicle(args.vehicle).default_profile
        except (ValueError, ImportError) as exc:
            raise UsageError(f"--vehicle {args.vehicle}: {exc}") from None
    try:
        config = load_config(spec)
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


def check_bitrate(bitrate: Any, flag: str = "--bitrate") -> None:
    """A bitrate, when given, is a positive number of bit/s (python-can passes a wrong one on unchecked)."""
    if bitrate is not None and not (isinstance(bitrate, (int, float)) and bitrate > 0):
        raise UsageError(f"{flag} must be > 0 bit/s, got {bitrate!r}")


def bus_config(args: argparse.Namespace) -> dict[str, Any]:
    """python-can bus kwargs: the command line, then python-can's env variables and config file."""
    check_bitrate(args.bitrate)
    if args.can_config is not None and not Path(args.can_config).is_file():  # python-can skips it silently
        raise UsageError(f"--can-config {args.can_config}: no such file")
    given = {k: v for k, v in (("interface", args.interface), ("channel", args.channel),
                               ("bitrate", args.bitrate)) if v is not None}
    try:
        cfg = dict(can.util.load_config(path=args.can_config, config=given, context=args.can_context))
    except can.CanInterfaceNotImplementedError as exc:
        if '"None"' in str(exc):  # python-can found no interface anywhere
            cfg = {}
        else:
            raise UsageError(f"CAN interface: {exc}") from None
    except (UnicodeDecodeError, configparser.Error, ValueError) as exc:  # python-can's INI file, or its values
        where = f"--can-config {args.can_config}" if args.can_config else "python-can config"
        raise UsageError(f"{where}: not a python-can config file ({type(exc).__name__}: {exc})") from None
    check_bitrate(cfg.get("bitrate"), "bitrate (python-can config)")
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
def cmd_run(args: argparse.Namespace, make_target: Any = None) -> int:
    """`fs-ecu run`: the ECU on a real (or virtual) bus until SIGINT/SIGTERM or --duration.

    `make_target(config, stop)` gives a target law for the core (`fs-ecu maneuvers`); it may set
    the event `stop` to end the run."""
    from fs_ecu.ecu.node import EcuNode

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.rt_priority is not None and not 1 <= args.rt_priority <= 99:
        raise UsageError(f"--rt-priority must be in 1..99, got {args.rt_priority}")
    config, table = prepare(args)
    try:
        accelerator = compiled_accelerator(args.compiled)
    except ImportError as exc:
        raise UsageError(f"--compiled on: {exc}") from None
    kwargs = bus_config(args)
    log_options = check_log_file(args.log, overwrite=args.overwrite, append=args.log_append) if args.log else {}
    if (args.overwrite or args.log_append) and not args.log:
        raise UsageError("--overwrite / --log-append need --log FILE")
    try:
        vehicle = get_vehicle(args.vehicle)
        interface = vehicle.make(config)
    except (ConfigError, ValueError, ImportError) as exc:
        raise UsageError(f"--vehicle {args.vehicle}: {exc}") from None
    radar_channel = radar_channel_of(args, vehicle, kwargs)
    # Receive filters for the interface's input IDs: in the kernel on SocketCAN.
    try:
        bus = open_buses(kwargs, interface.can_filters(), radar_channel, getattr(interface, "radar_ids", None))
    except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
        raise RunFailure(f"cannot open CAN bus {kwargs}: {exc}") from None
    log = None
    stop = threading.Event()
    try:
        log = _open_log(args.log, log_options, kwargs.get("channel")) if args.log else None
        target = make_target(config, stop) if make_target is not None else None
        node = EcuNode(bus, config, table, allow_unverified=args.allow_unverified, log=log, interface=interface,
                       target=target, accelerator=accelerator)
    except BaseException as exc:
        if log is not None:
            log.stop()
        bus.shutdown()
        if isinstance(exc, ValueError):
            raise UsageError(str(exc)) from None
        raise

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    guard = "table " + (f"{table.source} (TABLE_ID 0x{table.table_id:04X})" if table else "none")
    info(f"running on {kwargs.get('interface')}:{kwargs.get('channel')} vehicle={args.vehicle} profile={config.name} {guard} "
          f"cmd={config.ecu.cmd_rate_hz:g} Hz status={config.ecu.status_rate_hz:g} Hz "
          f"certificate={node.controls.guard.certificate_use.replace(' ', '-')} "
          f"decision={node.controls.guard.decision}")
    if node.controls.guard.certificate_mismatches:
        info("warning: " + set_aside_note(list(node.controls.guard.certificate_mismatches)))
    if table is None:
        info("no safety table: " + ("engaging unverified (GUARD_STATE=DISABLED)" if args.allow_unverified
                                     else "the ECU will not engage (use --allow-unverified)"))
    if args.rt_priority is not None:
        info(set_realtime(args.rt_priority))
    # Everything built so far (DBC layouts, the table, opendbc's generated database) lives as long as
    # the process: frozen, the collector's full passes no longer walk it, so a collection during a
    # command cycle stays short (in bench_ecu.py an opendbc vehicle's cycle p99 swung 130-200 us without it).
    gc.collect()
    gc.freeze()
    try:
        rc = node.run(stop, duration=args.duration)
    finally:
        node.shutdown()  # idempotent; also stops (flushes) the log
        bus.shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    info("stopped; stats " + json.dumps(node.stats.as_dict(), sort_keys=True))
    return rc


def radar_channel_of(args: argparse.Namespace, vehicle: Any, kwargs: dict[str, Any]) -> str | None:
    """The radar bus's channel: --radar-channel, else ``radar_channel`` of the python-can config (taken out
    of `kwargs`); required for a vehicle whose radar has a bus of its own, refused for any other."""
    configured = kwargs.pop("radar_channel", None)
    channel = args.radar_channel if args.radar_channel is not None else configured
    if not vehicle.radar_bus:
        if args.radar_channel is not None:
            raise UsageError(f"--radar-channel is for a vehicle with its radar on its own bus, not {vehicle.name}")
        return None
    if channel is None or not str(channel).strip():
        raise UsageError(f"--vehicle {vehicle.name} reads its radar's tracks on their own bus: give --radar-channel "
                         "CHANNEL (or radar_channel in the python-can config)")
    return str(channel)


def open_buses(kwargs: dict[str, Any], filters: list[dict[str, Any]], radar_channel: str | None,
               radar_ids: Any = None) -> can.BusABC:
    """The car bus with the interface's filters; with `radar_channel`, merged with the radar's bus
    (each of `radar_ids` taken from the radar's bus only, every other ID from the car bus only)."""
    bus = can.Bus(can_filters=filters, **kwargs)
    if radar_channel is None:
        return bus
    from fs_ecu.can.merged_bus import MergedBus
    try:
        radar = can.Bus(can_filters=filters, **{**kwargs, "channel": radar_channel})
    except BaseException:
        bus.shutdown()
        raise
    return MergedBus(bus, radar, channels=(kwargs.get("channel"), radar_channel), secondary_ids=radar_ids)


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
