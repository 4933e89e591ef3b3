"""`fs-hil`: closed-loop replay of recorded drives against the ECU, and CAN log playback.

    fs-hil replay [DRIVE]      replay a drive (built-in name, drive CSV or CAN log; default: demo)
    fs-hil play LOG            play a CAN log onto a bus with its original timing
    fs-hil maneuvers           openpilot's longitudinal maneuvers against the emulated car
    fs-hil drives              list the built-in drives

Exit codes (fs_ecu.cli_runner): 0 done, 1 the CAN bus could not be opened, 2 bad
arguments or input (checked before any simulation), 3 a collision occurred and
--fail-on-collision was given, 130 Ctrl-C, 143 SIGTERM; one line on stderr, no traceback. The --out
folder is written as a whole (temp folder + rename) or not at all.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from contextlib import closing
from pathlib import Path
from typing import Sequence

from fs_ecu.cli_runner import RunFailure, UsageError, add_version, run_cli
from fs_ecu.vehicles import DEFAULT_VEHICLE, default_profile, vehicle_names
from hil.argtypes import time_interval
from hil.vehicles import hil_vehicle

__all__ = ["main", "build_parser"]


#: a vehicle's own replay option (its dest) -> that vehicle
_OPTION_OWNER: dict[str, str] = {}


def _info(msg: str) -> None:
    print(f"fs-hil: {msg}", file=sys.stderr, flush=True)




def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fs-hil", description=__doc__.split("\n\n")[0])
    add_version(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    rp = sub.add_parser("replay", help="replay a drive in closed loop against the ECU, write report + plots",
                        description="Replay a recorded drive in closed loop against the fs_ecu ECU (the modified "
                                    "FollowerStopper, and the original for comparison) and report metrics and "
                                    "plots next to the recorded human driver.")
    rp.add_argument("drive", nargs="?", default="demo",
                    help="built-in drive (see `fs-hil drives`), a drive CSV (../shared/data format) or a CAN log "
                         "(fs_ecu DBC); NAME@T0:T1 for an excerpt (default: demo)")
    rp.add_argument("--config", default=None, metavar="PROFILE_OR_YAML",
                    help="the ECU profile under test (default: paper, the modified FollowerStopper; with "
                         "another --vehicle that vehicle's profile)")
    rp.add_argument("--original", default=None, metavar="PROFILE|none",
                    help="profile of the comparison column (default: the vehicle's, original_distance for our "
                         "DBC; see docs/hil.md why)")
    rp.add_argument("--vehicle", choices=vehicle_names(), default=DEFAULT_VEHICLE,
                    help=f"whose bus the HIL plays (fs_ecu/vehicles/NAME, hil/vehicles/NAME; default {DEFAULT_VEHICLE}: "
                         "our DBC)")
    for name in vehicle_names():   # each vehicle's own options, in a group of its name
        group = rp.add_argument_group(f"--vehicle {name}")
        for dest in hil_vehicle(name).add_replay_arguments(group):
            _OPTION_OWNER[dest] = name
    rp.add_argument("--lag", type=float, default=None, metavar="TAU",
                    help="the car's actuator: its acceleration follows the interface's request (our DBC: the "
                         "velocity law; a car taking an acceleration: its command) through a first-order lag of "
                         "TAU s (default: the vehicle's own, docs/hil.md; none for our DBC: the request at once)")
    rp.add_argument("--dead-time", type=float, default=0.0, metavar="S",
                    help="the actuator's dead time before it answers a request, a whole number of --dt (default 0)")
    rp.add_argument("--table", default="default", metavar="PATH|default|none",
                    help="guard table of --config (default: the one shipped for the profile, if any)")
    rp.add_argument("--original-table", default="default", metavar="PATH|default|none",
                    help="guard table of --original (default: the one shipped for it, if any)")
    rp.add_argument("--allow-unverified", action="store_true",
                    help="engage even where no table is loaded (done automatically when no table is shipped, "
                         "unless --require-table)")
    rp.add_argument("--require-table", action="store_true",
                    help="do not engage without a table (the ECU's own default)")
    rp.add_argument("--cmd-rate", type=float, default=None, metavar="HZ", help="CRUISE_CMD rate (1..100 Hz)")
    rp.add_argument("--out", default="hil_out", metavar="DIR",
                    help="output folder (default: ./hil_out), replaced as a whole when the run ends; it may "
                         "only hold an earlier report")
    rp.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    rp.add_argument("--low-excerpt", type=time_interval, default=None, metavar="T0:T1",
                    help="window of the low-speed excerpt plot (default: picked automatically)")
    rp.add_argument("--high-excerpt", type=time_interval, default=None, metavar="T0:T1",
                    help="window of the high-speed excerpt plot (default: picked automatically)")
    rp.add_argument("--dt", type=float, default=0.01, help="simulated clock tick and plant step, s (default 0.01)")
    rp.add_argument("--seed", type=int, default=0, help="seed of the noise and corruption generators")
    rp.add_argument("--radar-quant", type=float, default=0.0, metavar="M",
                    help="quantise the radar gap to M metres (the recorded radar: 1)")
    rp.add_argument("--radar-noise", type=float, default=0.0, metavar="M", help="Gaussian gap noise std (m)")
    rp.add_argument("--rel-noise", type=float, default=0.0, metavar="MPS", help="Gaussian rel. speed noise std")
    rp.add_argument("--speed-noise", type=float, default=0.0, metavar="MPS", help="Gaussian ego speed noise std")
    rp.add_argument("--dropout", type=time_interval, action="append", default=[], metavar="T0:T1",
                    help="radar sends nothing in [T0, T1) (repeatable)")
    rp.add_argument("--corrupt", type=float, default=0.0, metavar="P",
                    help="flip one bit in a share P of the sensor frames (the ECU must reject them)")
    rp.add_argument("--disengaged", choices=("driver", "ramp"), default="driver",
                    help="while the ECU is not engaged: the recorded driver drives (default), or the vehicle "
                         "follows SPEED_CMD's fail-safe ramp (ramp)")
    rp.add_argument("--free-road", choices=("human", "ecu"), default="human",
                    help="without a radar target: cap the speed so the ego drives where the recorded car did "
                         "(human, default) or let the ECU cruise at r (ecu)")
    rp.add_argument("--acquire", choices=("defer", "collide"), default="defer",
                    help="a recorded target that appears at or behind the simulated ego: defer it until it is "
                         "ahead with room to cut in (default) or count it as a collision")
    rp.add_argument("--cut-in-headway", type=float, default=0.5, metavar="S",
                    help="a deferred target cuts in once its gap >= 2 m + S * ego speed (default 0.5)")
    rp.add_argument("--sync", type=float, default=5.0, metavar="S",
                    help="free road: time constant pulling the ego to the recorded car's position (default 5)")
    rp.add_argument("--stop-on-collision", action="store_true", help="end a run at its first collision")
    rp.add_argument("--fail-on-collision", action="store_true", help="exit 3 if the --config run collides")
    rp.add_argument("--realtime", action="store_true", help="pace by the wall clock (default: lockstep)")
    rp.add_argument("--interface", default=None,
                    help="python-can interface; with it the ECU is a separate process (`fs-ecu run`), "
                         "implies --realtime and a single column")
    rp.add_argument("--channel", default=None, help="python-can channel (vcan0, ...)")
    rp.add_argument("--radar-channel", default=None, metavar="CHANNEL",
                    help="a vehicle whose radar has its own bus: that bus's channel (with --interface: the "
                         "channel the ECU's --radar-channel reads)")
    rp.add_argument("--log", default=None, metavar="FILE",
                    help="record the bus of the --config run (python-can Logger; .log .asc .blf .csv ...); an "
                         "existing FILE is refused unless --overwrite")
    rp.add_argument("--overwrite", action="store_true", help="replace an existing --log FILE")
    rp.add_argument("--quiet", "-q", action="store_true", help="no progress messages")
    rp.set_defaults(func=cmd_replay)

    pl = sub.add_parser("play", help="play a CAN log onto a bus (python-can MessageSync)",
                        description="Play a recorded CAN log onto a python-can bus with its original timing, "
                                    "or faster by --speed.")
    pl.add_argument("log", help="CAN log (.asc .blf .csv .log .trc ...)")
    pl.add_argument("--interface", default="virtual", help="python-can interface (default: virtual)")
    pl.add_argument("--channel", default="fs-hil-play", help="channel (default: fs-hil-play)")
    pl.add_argument("--bitrate", type=int, default=None)
    pl.add_argument("--speed", type=float, default=1.0,
                    help="playback speed factor (default 1 = original timing; 0 = as fast as possible)")
    pl.add_argument("--ids", default=None, metavar="HEX,HEX", help="only these arbitration IDs, e.g. 0C0,0D0")
    pl.add_argument("--limit", type=int, default=None, help="stop after N frames")
    pl.add_argument("--max-gap", type=float, default=60.0, help="shorten pauses longer than this (s)")
    pl.set_defaults(func=cmd_play)

    from .maneuvers_cli import add_parser as add_maneuvers
    add_maneuvers(sub)

    dr = sub.add_parser("drives", help="list the built-in drives")
    dr.set_defaults(func=cmd_drives)
    return parser


def cmd_drives(args: argparse.Namespace) -> int:
    from .synthetic import BUILTIN, builtin_drive
    for name, text in BUILTIN.items():
        d = builtin_drive(name)
        print(f"{name:16s} {d.duration:6.0f} s  {text}")
    return 0


def _check_drive_file(spec: str) -> None:
    """A drive given as a file (optionally FILE@T0:T1): not empty, and a CSV of a kind we read."""
    from fs_ecu.logs.decode.frames import LogFormatError
    from fs_ecu.logs.decode.sniff import check_input

    from .synthetic import BUILTIN

    text = spec.rpartition("@")[0] if "@" in spec else spec
    if text in BUILTIN or not Path(text).exists():
        return  # a built-in, or load_drive's "no such file" message
    try:
        check_input(text, accept=("drive", "can"))
    except LogFormatError as exc:
        raise UsageError(str(exc)) from None


def _check_replay_outputs(args: argparse.Namespace) -> None:
    from fs_ecu.cli_paths import check_log_file, check_output_folder

    from .report import report_file

    out = check_output_folder(args.out, "--out", report_file)
    if args.log:
        check_log_file(args.log, overwrite=args.overwrite, can_append=False)
        if out.resolve() in Path(args.log).resolve().parents:
            raise UsageError(f"--log {args.log}: must not be inside --out {args.out} (that folder is replaced "
                             f"as a whole)")
    elif args.overwrite:
        raise UsageError("--overwrite needs --log FILE")


def cmd_replay(args: argparse.Namespace) -> int:
    import can

    from fs_ecu.model.atomic import atomic_folder
    from fs_ecu.model.config import ConfigError
    from fs_ecu.model.controller import ParameterError
    from fs_ecu.model.table import TableError

    from .drives import DriveError, load_drive
    from .harness import HarnessError, ReplayOptions
    from .report import format_table, resolve_columns, run_comparison, write_report
    from .sensors import RadarModel, SpeedSensorModel

    say = (lambda _m: None) if args.quiet else _info
    # everything is checked before the first simulated second
    _check_replay_outputs(args)
    _check_drive_file(args.drive)
    try:
        drive = load_drive(args.drive)
    except (DriveError, KeyError) as exc:
        raise UsageError(str(exc)) from None
    external = args.interface not in (None, "virtual")
    vehicle = hil_vehicle(args.vehicle)
    if args.config is None:
        args.config = default_profile(args.vehicle)
    if args.original is None:
        args.original = vehicle.DEFAULT_ORIGINAL
    for dest, owner in _OPTION_OWNER.items():
        if owner != args.vehicle and getattr(args, dest) not in (None, []):
            raise UsageError(f"--{dest.replace('_', '-')} is an option of --vehicle {owner}")
    try:
        extra = vehicle.replay_options(args)
        radar = RadarModel(gap_quant=args.radar_quant, gap_noise=args.radar_noise, rel_noise=args.rel_noise,
                           dropouts=tuple(args.dropout))
        speed = SpeedSensorModel(noise=args.speed_noise)
        last_print = [0.0]

        def progress(t: float, t_end: float) -> None:
            now = time.monotonic()
            if now - last_print[0] >= 2.0:
                last_print[0] = now
                say(f"  t = {t:7.1f} / {t_end:.0f} s")

        options = ReplayOptions(dt=args.dt, radar=radar, speed=speed, seed=args.seed, corrupt_prob=args.corrupt,
                                realtime=args.realtime or external, interface=args.interface, channel=args.channel,
                                radar_channel=args.radar_channel, external_ecu=external, stop_on_collision=args.stop_on_collision,
                                free_road=args.free_road, acquire=args.acquire, sync_s=args.sync,
                                disengaged=args.disengaged,
                                cut_in_headway_s=args.cut_in_headway,
                                progress=None if args.quiet else progress,
                                vehicle=args.vehicle, lag_s=args.lag, dead_time_s=args.dead_time, **extra)
    except (HarnessError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    allow = True if args.allow_unverified else (False if args.require_table else None)
    original = None if str(args.original).lower() in ("none", "") else args.original
    if external:
        original = None  # the external process runs one profile: compare it with the human only
    try:
        columns = resolve_columns(args.config, original, table=args.table, original_table=args.original_table,
                                  allow_unverified=allow, cmd_rate_hz=args.cmd_rate)
    except (ConfigError, TableError, ParameterError, HarnessError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    say(f"drive {drive.name}: {drive.duration:.0f} s, {drive.t.size} samples ({drive.source})")
    if external:
        say(f"ECU: a separate process on {args.interface}:{args.channel}; it must run --config {args.config}")
    try:
        cmp = run_comparison(drive, columns=columns, options=options, log_path=args.log, say=say)
    except (ConfigError, TableError, ParameterError, HarnessError) as exc:
        raise UsageError(str(exc)) from None
    except (can.CanError, OSError) as exc:
        raise RunFailure(f"CAN bus or I/O error: {exc}") from None
    except ValueError as exc:  # e.g. python-can refusing an interface argument
        raise UsageError(str(exc)) from None
    windows = {k: w for k, w in (("low_speed", args.low_excerpt), ("high_speed", args.high_excerpt)) if w}
    try:
        with atomic_folder(args.out) as tmp:
            paths = write_report(cmp, tmp, plots=not args.no_plots, windows=windows)
    except OSError as exc:
        raise RunFailure(f"cannot write --out {args.out}: {exc}") from None
    print(format_table(cmp))
    say("wrote " + ", ".join(str(Path(args.out) / p.name) for p in paths.values()))
    tested = columns[-1][0]
    if args.fail_on_collision and (cmp.metrics[tested].get("collisions") or 0) > 0:
        print(f"fs-hil replay: error: the {args.config} run collided", file=sys.stderr, flush=True)
        return 3
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    import can

    from fs_ecu.run import check_bitrate
    from fs_ecu.logs.decode.frames import LogFormatError
    from fs_ecu.logs.decode.sniff import check_input
    from fs_ecu.logs.formats import can_log_messages

    from .play import play_log

    ids = None
    if args.ids:
        try:
            ids = {int(x, 16) for x in args.ids.split(",") if x.strip()}
        except ValueError:
            raise UsageError(f"--ids must be hex IDs separated by commas, got {args.ids!r}") from None
    if not Path(args.log).is_file():
        raise UsageError(f"no such CAN log: {args.log}")
    try:
        check_input(args.log, accept=("can",))
    except LogFormatError as exc:
        raise UsageError(str(exc)) from None
    if not (math.isfinite(args.speed) and args.speed >= 0):
        raise UsageError(f"--speed must be a number >= 0, got {args.speed}")
    if not args.max_gap > 0:   # nan fails too; inf: never shorten a pause
        raise UsageError(f"--max-gap must be > 0 s, got {args.max_gap}")
    if args.limit is not None and args.limit < 1:
        raise UsageError(f"--limit must be >= 1, got {args.limit}")
    check_bitrate(args.bitrate)
    try:   # the first frame before the bus opens: a file python-can cannot read is bad input
        with closing(can_log_messages(args.log)) as frames:
            next(frames, None)
    except LogFormatError as exc:
        raise UsageError(str(exc)) from None
    kwargs = {"interface": args.interface, "channel": args.channel}
    if args.bitrate:
        kwargs["bitrate"] = args.bitrate
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise RunFailure(f"cannot open the CAN bus {kwargs}: {exc}") from None
    _info(f"playing {args.log} onto {args.interface}:{args.channel} at speed {args.speed:g}")
    try:
        stats = play_log(args.log, bus, speed=args.speed, ids=ids, limit=args.limit, skip_gaps_s=args.max_gap,
                         on_progress=lambda n: _info(f"  {n} frames"))
    except LogFormatError as exc:
        raise UsageError(str(exc)) from None
    except (ValueError, OSError) as exc:
        raise UsageError(f"cannot play {args.log}: {exc}") from None
    finally:
        bus.shutdown()
    print(json.dumps({"log": args.log, "sent": stats.sent, "errors": stats.errors, "skipped": stats.skipped,
                      "log_span_s": round(stats.log_span_s, 3), "wall_s": round(stats.wall_s, 3)}))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("fs-hil", build_parser(), argv)


if __name__ == "__main__":  # python -m hil.cli
    sys.exit(main())
