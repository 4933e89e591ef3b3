"""The ECU runtime: the pure core step, the supervisor (guard), the limiter and the bus node.

Imports only fs_ecu.model and fs_ecu.can (and python-can, cantools, numpy, PyYAML): no solver,
no plotting, no log tooling (tests/test_layers.py enforces it), so `pip install fs-ecu` without
extras runs `fs-ecu run`.
"""

from fs_ecu.ecu.core import EcuCore, EcuOutputs, EcuState, Fault, Inhibit
from fs_ecu.ecu.guard import Guard, GuardState, load_fallback_table, load_guard_table
from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.ecu.node import EcuNode

__all__ = ["EcuCore", "EcuOutputs", "EcuState", "Fault", "Inhibit", "Guard", "GuardState", "load_fallback_table",
           "load_guard_table", "CommandLimiter", "EcuNode"]
