"""The ECU runtime: the pure core, the typed boundary, the guard, the limiter, the node.

frames --VehicleInterface--> CarState --Controls (core)--> CarControl --VehicleInterface--> frames

Imports only fs_ecu.model and fs_ecu.can (and python-can, cantools, numpy, PyYAML): no solver,
no plotting, no log tooling, and no vehicle (the interfaces live in fs_ecu.vehicles, above this
package; tests/test_layers.py enforces it), so `pip install fs-ecu` without extras runs `fs-ecu run`.
"""

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import Guard, GuardState, load_fallback_table, load_guard_table
from fs_ecu.ecu.interface import CarControl, CarState, Output, VehicleInterface
from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.ecu.node import EcuNode
from fs_ecu.ecu.states import EcuState, Fault, Inhibit

__all__ = ["Controls", "EcuState", "Fault", "Inhibit", "Guard", "GuardState",
           "load_fallback_table", "load_guard_table", "CarControl", "CarState", "Output", "VehicleInterface",
           "CommandLimiter", "EcuNode"]
