"""The RAV4 TSS2's car side: a simulated driver and PCM, ACC_CONTROL through a lagged plant, panda's own code.

``loop.py`` (the closed loop, with panda's Toyota safety code from :mod:`hil.panda_safety` on
every frame), ``carside.py`` (the car's frames on its two buses), ``lag.py`` (the actuator-lag study). Imported by name through
:func:`hil.vehicles.hil_vehicle`; the loop's modules load only when the loop is built.
"""

from __future__ import annotations

import argparse
from typing import Any

from hil.argtypes import time_interval

__all__ = ["make_loop", "add_replay_arguments", "replay_options", "DEFAULT_ORIGINAL", "DEFAULT_LAG_S"]

#: no comparison column: the original controllers' profiles are not this car's closed loop
DEFAULT_ORIGINAL = "none"
_NAME = __name__.rsplit(".", 1)[1]
#: the car's actuator lag (s) a replay gives this car unless told (--lag): the RAV4 does not take
#: ACCEL_CMD instantly (docs/toyota_rav4.md)
DEFAULT_LAG_S = 0.3


def make_loop(base: type) -> type:
    from hil.vehicles.toyota_rav4_tss2.loop import make_toyota_loop
    return make_toyota_loop(base)




def add_replay_arguments(group: Any) -> list[str]:
    """The simulated driver's options (``--vehicle`` this car only)."""
    p = f"{_NAME}: "
    group.add_argument("--driver-gas", type=time_interval, action="append", default=[], metavar="T0:T1",
                       help=p + "the simulated driver presses the gas from T0 to T1 s (repeatable)")
    group.add_argument("--driver-brake", type=float, action="append", default=[], metavar="T",
                       help=p + "the driver brakes at T s (cruise cancelled; re-engages 3 s later)")
    group.add_argument("--driver-cancel", type=float, action="append", default=[], metavar="T",
                       help=p + "the driver switches cruise off at T s (re-engages 3 s later)")
    group.add_argument("--engage-at", type=float, default=None, metavar="S",
                       help=p + "the driver engages cruise S s into the drive (default 3)")
    group.add_argument("--set-speed", type=float, default=None, metavar="KPH",
                       help=p + "the driver's cruise set speed (km/h, PCM_CRUISE_2.SET_SPEED; the ECU never "
                                "commands more; default: the drive's top speed rounded up to 5 km/h)")
    return ["driver_gas", "driver_brake", "driver_cancel", "engage_at", "set_speed"]


def replay_options(args: argparse.Namespace) -> dict[str, Any]:
    """ReplayOptions' driver script from the options above (ValueError on a bad one)."""
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript
    driver = DriverScript(engage_at=3.0 if args.engage_at is None else args.engage_at, gas=tuple(args.driver_gas),
                          brake=tuple(args.driver_brake), cancel=tuple(args.driver_cancel),
                          set_speed_kph=args.set_speed)
    return {"driver": driver}
