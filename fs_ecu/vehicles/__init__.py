"""The vehicles: one folder per vehicle, found by name; the only place that maps a name to its code.

Each vehicle is a subpackage ``fs_ecu.vehicles.<name>`` laid out as opendbc's ``car/<brand>/``:
``values.py`` (message names, IDs, rates, limits), ``carstate.py`` (receive: frames -> CarState),
``carcontroller.py`` (transmit: CarControl -> frames) and ``interface.py``, whose ``VEHICLE``
(a :class:`Vehicle`) registers it. The HIL's emulated car is ``hil.vehicles.<name>``.

The names are the folders' names, listed without importing them; a vehicle's modules are imported
only when it is asked for by name, so ``fs-ecu run`` loads one vehicle, and a vehicle whose layouts
come from an optional extra (opendbc) costs nothing to an install without it. Adding a vehicle is
its folders and nothing else (and its package in pyproject.toml's explicit list).
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

from fs_ecu.ecu.interface import VehicleInterface
from fs_ecu.model.config import EcuConfig

__all__ = ["Vehicle", "vehicle_names", "get_vehicle", "make_interface", "default_profile", "DEFAULT_VEHICLE"]

#: the vehicle of the bus our own DBC describes (dbc/fs_ecu.dbc): every command's default
DEFAULT_VEHICLE = "fs_ecu"


@dataclass(frozen=True)
class Vehicle:
    """One vehicle's registration (its ``interface.VEHICLE``)."""

    name: str
    make: Callable[[EcuConfig], VehicleInterface]   # config -> the interface (ConfigError: it does not fit)
    default_profile: str                            # the profile it runs when no --config is given
    radar_bus: bool = False                         # its radar may sit on a bus of its own (--radar-channel)
    summary: str = ""                               # one line for --help


@lru_cache(maxsize=None)
def vehicle_names() -> tuple[str, ...]:
    """Every vehicle folder's name, sorted (no vehicle module is imported)."""
    return tuple(sorted(m.name for m in pkgutil.iter_modules(__path__) if m.ispkg))


def get_vehicle(name: str) -> Vehicle:
    """The registration of vehicle `name` (ValueError if there is none; ImportError if its extra is missing)."""
    if name not in vehicle_names():
        raise ValueError(f"no vehicle interface {name!r}; known: {list(vehicle_names())}")
    vehicle = importlib.import_module(f"{__name__}.{name}.interface").VEHICLE
    if vehicle.name != name:   # pragma: no cover - a registration must carry its folder's name
        raise RuntimeError(f"{__name__}.{name} registers itself as {vehicle.name!r}")
    return vehicle


def default_profile(name: str) -> str:
    return get_vehicle(name).default_profile


def make_interface(name: str, config: EcuConfig) -> VehicleInterface:
    return get_vehicle(name).make(config)
