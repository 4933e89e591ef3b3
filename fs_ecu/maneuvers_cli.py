"""`fs-ecu maneuvers`: the ECU of `fs-ecu run` driving openpilot's longitudinal maneuvers on a real bus.

Every option and rule of ``fs-ecu run`` (the guard, the limiter, the vehicle's rules: panda's on the
RAV4); the core's target is :class:`fs_ecu.ecu.maneuvers.ManeuverProgram`'s. It acts only once the
ECU is engaged (on the RAV4: the driver engaged cruise) and aborts for good on gas, brake, cruise
off, a stale input or a lead closer than the guard allows, saying so in one line; the ECU then
runs on as ``fs-ecu run`` until Ctrl-C. When every run is done it stops. ``--log`` is required:
the log is what ``fs-ecu identify`` reads. Exit 3: the program aborted (docs/maneuvers.md).
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from fs_ecu.cli_runner import UsageError

__all__ = ["cmd_maneuvers", "register"]


def register(subparsers: Any) -> None:
    from fs_ecu.ecu.maneuvers import MANEUVERS
    from fs_ecu.run import add_run_arguments
    p = subparsers.add_parser(
        "maneuvers", help="drive openpilot's longitudinal maneuvers on a real bus (cruise engaged)",
        description="Run the ECU as `fs-ecu run` does, with openpilot's longitudinal maneuvers (each 3 times) in "
                    "place of the FollowerStopper's target, while the driver has engaged cruise. Read "
                    "docs/maneuvers.md before driving it.")
    add_run_arguments(p)
    p.add_argument("--maneuver", action="append", default=[], metavar="NAME", choices=[m.name for m in MANEUVERS],
                   help="only these maneuvers (repeatable; default: all)")
    p.add_argument("--repeat", type=int, default=None, metavar="N", help="repeats of each maneuver (default 3)")
    p.set_defaults(func=cmd_maneuvers)


def cmd_maneuvers(args: argparse.Namespace) -> int:
    from fs_ecu.ecu.maneuvers import ManeuverProgram, maneuver_set
    from fs_ecu.run import cmd_run, info

    if not args.log:
        raise UsageError("--log FILE is required: the bus log is what `fs-ecu identify` reads")
    try:
        maneuvers = maneuver_set(args.maneuver or None, args.repeat)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    made: list[ManeuverProgram] = []

    def make_target(config: Any, stop: threading.Event) -> ManeuverProgram:
        def say(line: str) -> None:
            info(line)
            if made and made[0].done:
                stop.set()     # every run is done: end as after --duration
        program = ManeuverProgram(tau=config.vehicle.tau, maneuvers=maneuvers, say=say)
        made.append(program)
        return program

    rc = cmd_run(args, make_target)
    if made:
        p = made[0]
        info(f"maneuvers: {len(p.runs)} runs complete" + (f"; aborted: {p.aborted}" if p.aborted else ""))
        if p.aborted and rc == 0:
            return 3
    return rc
