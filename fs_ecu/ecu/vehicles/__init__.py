"""Vehicle interfaces: one module per vehicle, each a :class:`fs_ecu.ecu.interface.VehicleInterface`.

Adding a vehicle is a new module here and one entry in :data:`VEHICLES`; the core, the guard,
the limiter and the node do not change.
"""

from __future__ import annotations

from typing import Callable

from fs_ecu.ecu.interface import VehicleInterface
from fs_ecu.ecu.vehicles.fs_ecu import FsEcuInterface
from fs_ecu.model.config import EcuConfig

__all__ = ["VEHICLES", "make_interface", "FsEcuInterface", "default_profile"]


def _toyota_rav4_tss2(config: EcuConfig) -> VehicleInterface:
    # imported on use: it needs opendbc (the `toyota` extra), which the lean install lacks
    from fs_ecu.ecu.vehicles.toyota_rav4_tss2 import ToyotaRav4Tss2Interface
    return ToyotaRav4Tss2Interface(config)


#: name -> factory(config)
VEHICLES: dict[str, Callable[[EcuConfig], VehicleInterface]] = {
    FsEcuInterface.name: FsEcuInterface,
    "toyota_rav4_tss2": _toyota_rav4_tss2,
}

#: the profile a vehicle runs when no --config is given (its closed loop, its table)
DEFAULT_PROFILES: dict[str, str] = {"fs_ecu": "paper", "toyota_rav4_tss2": "toyota_rav4_tss2"}


def default_profile(vehicle: str) -> str:
    return DEFAULT_PROFILES.get(vehicle, "paper")


def make_interface(name: str, config: EcuConfig) -> VehicleInterface:
    try:
        factory = VEHICLES[name]
    except KeyError:
        raise ValueError(f"no vehicle interface {name!r}; known: {sorted(VEHICLES)}") from None
    return factory(config)
