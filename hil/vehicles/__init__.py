"""The HIL's emulated cars: ``hil.vehicles.<name>`` plays the car side of ``fs_ecu.vehicles.<name>``.

The names are :func:`fs_ecu.vehicles.vehicle_names` (the vehicle folders); each HIL vehicle module
(imported on use) provides:

* ``make_loop(base)``: the :class:`hil.harness.ReplayLoop` to run (``base`` itself where the
  generic fs_ecu car side fits);
* ``add_replay_arguments(group)``: its own ``fs-hil replay`` options (returns their dests);
* ``replay_options(args)``: the :class:`hil.harness.ReplayOptions` fields those options set;
* ``DEFAULT_ORIGINAL``: the comparison profile of ``fs-hil replay`` ("none": no comparison column).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from fs_ecu.vehicles import vehicle_names

__all__ = ["hil_vehicle", "vehicle_names"]


def hil_vehicle(name: str) -> ModuleType:
    """The HIL side of vehicle `name` (ValueError if there is no such vehicle)."""
    if name not in vehicle_names():
        raise ValueError(f"no vehicle {name!r}; known: {list(vehicle_names())}")
    return importlib.import_module(f"{__name__}.{name}")
