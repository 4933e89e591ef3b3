"""Vehicle interfaces: one module per vehicle, each a :class:`fs_ecu.ecu.interface.VehicleInterface`.

Adding a vehicle is a new module here and one entry in :data:`VEHICLES`; the core, the guard,
the limiter and the node do not change.
"""

from __future__ import annotations

from typing import Callable

from fs_ecu.ecu.interface import VehicleInterface
from fs_ecu.ecu.vehicles.fs_ecu import FsEcuInterface
from fs_ecu.model.config import EcuConfig

__all__ = ["VEHICLES", "make_interface", "FsEcuInterface"]

#: name -> factory(config)
VEHICLES: dict[str, Callable[[EcuConfig], VehicleInterface]] = {
    FsEcuInterface.name: FsEcuInterface,
}


def make_interface(name: str, config: EcuConfig) -> VehicleInterface:
    try:
        factory = VEHICLES[name]
    except KeyError:
        raise ValueError(f"no vehicle interface {name!r}; known: {sorted(VEHICLES)}") from None
    return factory(config)
