"""The maneuvers against the emulated car: the real ECU with :class:`fs_ecu.ecu.maneuvers.ManeuverProgram`
as its target law, in lockstep, on either vehicle's bus.

The run is a replay of an empty road (no lead; the car stands at first, and whoever has authority
while the ECU is not engaged keeps it standing): the ECU, its guard, its limiter and the vehicle's
rules (panda's on the RAV4) are those of ``fs-hil replay``; only the target is the program's. The
run ends when the program is done or aborted. Each vehicle's car side may set its own options
(``hil/vehicles/NAME/maneuvers.py``: ``maneuver_options(set_speed_kph)``, e.g. the RAV4 driver's set
speed).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fs_ecu.ecu.maneuvers import MANEUVERS, Maneuver, ManeuverProgram
from fs_ecu.logs.drive import Drive
from hil.harness import EcuSetup, ReplayLoop, ReplayOptions, ReplayResult, run_replay

__all__ = ["DEFAULT_SET_SPEED_KPH", "ManeuverRun", "empty_road", "run_maneuvers"]

#: the driver's cruise set speed of a maneuver run (above the gas steps' end speed from 20 mph)
DEFAULT_SET_SPEED_KPH = 80.0


@dataclass
class ManeuverRun:
    program: ManeuverProgram
    result: ReplayResult


def empty_road(maneuvers: tuple[Maneuver, ...], engage_s: float = 5.0, reach_s: float = 30.0) -> Drive:
    """A drive with no lead and a standing driver, long enough for every run (the run ends earlier)."""
    total = engage_s + sum(m.repeat * (reach_s + 2.0 + m.duration) for m in maneuvers)
    t = np.arange(0.0, total + 0.1, 0.1)
    nan = np.full(t.size, math.nan)
    return Drive("maneuvers", t, np.zeros(t.size), nan, nan, source="builtin:maneuvers",
                 description="openpilot's longitudinal maneuvers on an empty road")


def _vehicle_options(vehicle: str, set_speed_kph: float) -> dict[str, Any]:
    try:
        mod = importlib.import_module(f"hil.vehicles.{vehicle}.maneuvers")
    except ModuleNotFoundError as exc:
        if exc.name != f"hil.vehicles.{vehicle}.maneuvers":
            raise
        return {}
    return dict(mod.maneuver_options(set_speed_kph))


def run_maneuvers(setup: EcuSetup, options: ReplayOptions, maneuvers: tuple[Maneuver, ...] = MANEUVERS, *,
                  set_speed_kph: float = DEFAULT_SET_SPEED_KPH,
                  say: Callable[[str], None] | None = None) -> ManeuverRun:
    """Drive `maneuvers` against the emulated car of ``options.vehicle`` (its lag, noise, log path...)."""
    program = ManeuverProgram(tau=setup.config.vehicle.tau, maneuvers=maneuvers, say=say)

    class _Loop(ReplayLoop):
        def record(self, *args: Any) -> bool:
            # the run is over once the program is: ending it is what stop_on_collision does
            return super().record(*args) or program.finished

    # the vehicle's own options, unless the caller set them (e.g. a driver script that presses the gas)
    own = {k: v for k, v in _vehicle_options(options.vehicle, set_speed_kph).items() if getattr(options, k) is None}
    opt = replace(options, free_road="ecu", stop_on_collision=True, **own)
    result = run_replay(empty_road(maneuvers), setup, opt, target=program, loop_base=_Loop, label="maneuvers")
    return ManeuverRun(program, result)
