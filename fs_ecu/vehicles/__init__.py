"""The vehicles: one folder per vehicle, found by name; the only place that maps a name to its code.

Each vehicle is a subpackage ``fs_ecu.vehicles.<name>`` laid out as opendbc's ``car/<brand>/``:
``values.py`` (message names, IDs, rates, limits), ``carstate.py`` (receive: frames -> CarState),
``carcontroller.py`` (transmit: CarControl -> frames) and ``interface.py``, whose ``VEHICLE``
(a :class:`Vehicle`) registers it. The HIL's emulated car is ``hil.vehicles.<name>``.

A folder may also declare the log decoder's profiles of its layouts (``logprofiles.py``: a
``LOG_PROFILES`` tuple of :class:`LogProfile`, plain data that ``fs_ecu.logs.decode`` builds its
decoders from; the vehicles never import the log tools).

The names are the folders' names, listed without importing them; a vehicle's modules are imported
only when it is asked for by name, so ``fs-ecu run`` loads one vehicle, and a vehicle whose layouts
come from an optional extra (opendbc) costs nothing to an install without it. This module itself
imports nothing heavy (``fs-ecu decode --help`` lists the profiles through it). Adding a vehicle is
its folders and nothing else (and its package in pyproject.toml's explicit list).
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    from fs_ecu.ecu.interface import VehicleInterface
    from fs_ecu.model.config import EcuConfig

__all__ = ["Vehicle", "vehicle_names", "get_vehicle", "make_interface", "default_profile", "DEFAULT_VEHICLE",
           "LogProfile", "log_profiles", "default_log_profile"]

#: the vehicle of the bus our own DBC describes (dbc/fs_ecu.dbc): every command's default
DEFAULT_VEHICLE = "fs_ecu"


@dataclass(frozen=True)
class Vehicle:
    """One vehicle's registration (its ``interface.VEHICLE``)."""

    name: str
    make: Callable[[EcuConfig], VehicleInterface]   # config -> the interface (ConfigError: it does not fit)
    default_profile: str                            # the profile it runs when no --config is given
    radar_bus: bool = False                         # its radar's tracks are on a bus of their own (--radar-channel)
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


@dataclass(frozen=True)
class LogProfile:
    """A decode profile of ``fs-ecu decode`` over opendbc layouts: what to read, how to check it.

    The tracks are radar track messages (LONG_DIST, LAT_DIST, REL_SPEED, VALID) among which the
    lead is selected (:mod:`fs_ecu.model.lead_selection`); `wheels` a message of four wheel speeds
    (WHEEL_SPEED_FR/FL/RR/RL, the ``wheel_speed`` column), in the ego signal's unit.
    """

    name: str
    opendbc: tuple[str, ...]                 # opendbc DBC names, merged (fs_ecu.can.opendbc_dbc)
    messages: tuple[str, ...]                # every message decoded (tracks included)
    tracks: tuple[str, ...]
    ego: tuple[str, str, float]              # (message, signal, factor to m/s)
    wheels: str
    periods: tuple[float, float]             # nominal (ego, radar) periods, s: the assembly's staleness
    #: vectorized integrity check: (frame_id, data rows uint8 [n, 8], length) -> the checksum byte per row;
    #: applied to every message whose layout has a CHECKSUM signal
    checksum: Callable[[int, Any, int], Any]
    #: the default of ``decode_log`` (one profile in all: the shipped sample logs' car)
    default: bool = False


@lru_cache(maxsize=None)
def log_profiles() -> tuple[LogProfile, ...]:
    """Every vehicle folder's log profiles, folder by folder, each folder's in its order (detection ties: first wins)."""
    out: list[LogProfile] = []
    for name in vehicle_names():
        try:
            mod = importlib.import_module(f"{__name__}.{name}.logprofiles")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}.logprofiles":
                raise
            continue
        out += mod.LOG_PROFILES
    return tuple(out)


def default_log_profile() -> str:
    """The profile ``decode_log`` reads without one (the shipped sample logs')."""
    return next(p.name for p in log_profiles() if p.default)
