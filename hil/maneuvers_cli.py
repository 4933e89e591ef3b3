"""`fs-hil maneuvers`: openpilot's longitudinal maneuvers against the emulated car, its bus log, its report.

The report (``--out``) is ``fs-ecu identify``'s on the run's own bus log, with the truth (the
emulated actuator) beside the fitted interval. Exit 0 done, 2 bad arguments, 3 the program aborted
(the line says why; the log and the report of the runs before it are still written).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from fs_ecu.cli_runner import RunFailure, UsageError
from fs_ecu.vehicles import DEFAULT_VEHICLE, default_profile, vehicle_names

__all__ = ["add_parser", "cmd_maneuvers"]


def _info(msg: str) -> None:
    print(f"fs-hil: {msg}", file=sys.stderr, flush=True)


def add_parser(sub: Any) -> None:
    from fs_ecu.ecu.maneuvers import MANEUVERS
    p = sub.add_parser("maneuvers", help="drive openpilot's longitudinal maneuvers against the emulated car",
                       description="The ECU drives openpilot's longitudinal maneuvers (each 3 times) against the "
                                   "emulated car in lockstep; every rule of the ECU (guard, limiter, the vehicle's) "
                                   "stays. Writes the bus log (--log) and the identification report (--out).")
    p.add_argument("--vehicle", choices=vehicle_names(), default=DEFAULT_VEHICLE,
                   help=f"whose bus (default {DEFAULT_VEHICLE}: our DBC)")
    p.add_argument("--config", default=None, metavar="PROFILE_OR_YAML", help="the ECU profile (default: the vehicle's)")
    p.add_argument("--table", default="default", metavar="PATH|default|none", help="guard table (default: shipped)")
    p.add_argument("--allow-unverified", action="store_true", help="engage even where no table is loaded")
    p.add_argument("--lag", type=float, default=None, metavar="TAU",
                   help="the emulated car's actuator lag tau_a in s (default: the vehicle's own)")
    p.add_argument("--dead-time", type=float, default=0.0, metavar="S",
                   help="the emulated actuator's dead time, a whole number of --dt (default 0)")
    p.add_argument("--speed-noise", type=float, default=0.0, metavar="MPS", help="Gaussian ego speed noise std")
    p.add_argument("--speed-quant", type=float, default=0.0, metavar="MPS",
                   help="quantise the measured speed to this step (the DBC's resolution is always applied)")
    p.add_argument("--maneuver", action="append", default=[], metavar="NAME", choices=[m.name for m in MANEUVERS],
                   help="only these maneuvers (repeatable; default: all)")
    p.add_argument("--repeat", type=int, default=None, metavar="N", help="repeats of each maneuver (default 3)")
    p.add_argument("--set-speed", type=float, default=None, metavar="KPH",
                   help="the driver's cruise set speed, where the vehicle has one (default 80 km/h)")
    p.add_argument("--dt", type=float, default=0.01, help="simulated clock tick, s (default 0.01)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise generator")
    p.add_argument("--log", default=None, metavar="FILE", help="record the bus (python-can Logger, format by suffix)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --log FILE")
    p.add_argument("--out", default=None, metavar="DIR", help="write the identification report to DIR")
    p.add_argument("--no-plots", action="store_true", help="report without the PNGs")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_maneuvers)


def cmd_maneuvers(args: argparse.Namespace) -> int:
    import can

    from fs_ecu.cli_paths import check_log_file, check_output_folder
    from fs_ecu.ecu.maneuvers import maneuver_set
    from fs_ecu.logs.identify.cli import REPORT_NAMES, block_yaml, identify_log
    from fs_ecu.logs.identify.fit import IdentifyError
    from fs_ecu.model.atomic import atomic_folder
    from fs_ecu.model.config import ConfigError
    from fs_ecu.model.table import TableError

    from .harness import HarnessError, ReplayOptions, resolve_ecu
    from .maneuvers import DEFAULT_SET_SPEED_KPH, run_maneuvers
    from .sensors import SpeedSensorModel

    say = (lambda _m: None) if args.quiet else _info
    if args.log:
        check_log_file(args.log, overwrite=args.overwrite, can_append=False)
    elif args.overwrite:
        raise UsageError("--overwrite needs --log FILE")
    out = check_output_folder(args.out, "--out", REPORT_NAMES) if args.out else None
    try:
        maneuvers = maneuver_set(args.maneuver or None, args.repeat)
        setup = resolve_ecu(args.config or default_profile(args.vehicle), args.table,
                            allow_unverified=True if args.allow_unverified else None)
        speed = SpeedSensorModel(quant=args.speed_quant, noise=args.speed_noise)
    except (ConfigError, TableError, HarnessError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    tmpdir = None
    log = args.log
    if log is None and out is not None:
        tmpdir = tempfile.TemporaryDirectory(prefix="fs-hil-maneuvers-")
        log = str(Path(tmpdir.name) / "maneuvers.asc")
    try:
        try:
            options = ReplayOptions(dt=args.dt, speed=speed, seed=args.seed, vehicle=args.vehicle, lag_s=args.lag,
                                    dead_time_s=args.dead_time, log_path=log)
        except (HarnessError, ValueError) as exc:
            raise UsageError(str(exc)) from None
        try:
            run = run_maneuvers(setup, options, maneuvers, say=say,
                                set_speed_kph=args.set_speed or DEFAULT_SET_SPEED_KPH)
        except (ConfigError, TableError, HarnessError) as exc:
            raise UsageError(str(exc)) from None
        except (can.CanError, OSError) as exc:
            raise RunFailure(f"CAN bus or I/O error: {exc}") from None
        prog, res = run.program, run.result
        act = options.plant_actuator() or (0.0, 0.0)
        notes = [f"emulated actuator (the truth): tau_a {act[0]:g} s, dead time {act[1]:g} s",
                 f"profile {setup.config.name}: requests within [{setup.config.vehicle.u_min:g}, "
                 f"{setup.config.vehicle.u_max:g}] m/s^2 (vehicle.u_min/u_max); the limiter bounds the command's rise"]
        panda = res.frames.get("panda")
        if panda is not None:
            notes.append("the request is clipped to what panda and the profile allow: a -4 or +4 m/s^2 step is "
                         f"the profile's bound; panda blocked {panda.get('blocked_total', 0)} frames")
        if prog.aborted:
            notes.append(f"aborted: {prog.aborted}")
        say(f"{len(prog.runs)} runs in {res.sim_s:.0f} s simulated ({res.wall_s:.1f} s wall)")
        if out is not None:
            try:
                ident, vehicle = identify_log(log, setup.config, args.vehicle)
            except IdentifyError as exc:
                if not prog.aborted:
                    raise UsageError(f"identify: {exc}") from None
                print(f"fs-hil maneuvers: error: aborted: {prog.aborted}; no report ({exc})", file=sys.stderr,
                      flush=True)
                return 3
            from fs_ecu.logs.identify.report import write_report
            f = ident.fit
            inside = f.tau_interval[0] <= act[0] <= f.tau_interval[1] and \
                f.theta_interval[0] <= act[1] <= f.theta_interval[1]
            notes.append(f"the fitted interval {'contains' if inside else 'MISSES'} the truth")
            with atomic_folder(out) as tmp:
                write_report(ident, tmp, source=Path(args.log).name if args.log else "fs-hil maneuvers",
                             vehicle=vehicle, notes=notes, plots=not args.no_plots)
            sys.stdout.write(block_yaml(ident.block, f"fs-hil maneuvers: tau_a {f.tau:.3f} s, theta {f.theta:.3f} s"))
            say(f"wrote {out}")
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()
    if prog.aborted:
        print(f"fs-hil maneuvers: error: aborted: {prog.aborted}", file=sys.stderr, flush=True)
        return 3
    return 0
