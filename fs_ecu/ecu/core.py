"""EcuCore: the core behind our own DBC's signal names, the API of before the typed boundary.

The core proper is :class:`fs_ecu.ecu.controls.Controls` (``CarState -> CarControl``, no DBC).
:class:`EcuCore` pairs it with a :class:`fs_ecu.ecu.vehicles.fs_ecu.FsEcuInterface` for callers
that speak in decoded fs_ecu signals, without a bus: ``feed(name, signals, now)`` for a valid
frame, ``reject(name, now)`` for a rejected one, ``step(now)`` returning the CRUISE_CMD and
ECU_STATUS signals. The HIL, the benchmarks and the supervisor tests drive the core this way;
new code (and any other vehicle) uses Controls and an interface directly, as the node does.
Attributes it does not define (state, stats, guard, limiter, engaged, ...) are the Controls'.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from fs_ecu.ecu.controls import Controls, CoreStats
from fs_ecu.ecu.guard import FROM_CONFIG
from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.ecu.vehicles.fs_ecu import EGO, RADAR, FsEcuInterface
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.table import SafetyTable

__all__ = ["EcuState", "Fault", "Inhibit", "EcuOutputs", "CoreStats", "EcuCore", "RADAR", "EGO"]


@dataclass
class EcuOutputs:
    """One command cycle: the CRUISE_CMD signals and the current ECU_STATUS signals."""

    command: dict[str, Any]
    status: dict[str, Any]


class EcuCore:
    """Controls + the fs_ecu interface's signal mapping, fed decoded signals instead of frames."""

    def __init__(self, config: EcuConfig, table: SafetyTable | None = None, *, allow_unverified: bool = False,
                 fallback_table: SafetyTable | str | None = FROM_CONFIG,
                 interface: FsEcuInterface | None = None, controls: Controls | None = None,
                 use_certificate: bool = True) -> None:
        self.controls = controls or Controls(config, table, allow_unverified=allow_unverified,
                                             fallback_table=fallback_table, use_certificate=use_certificate)
        self.interface = interface or FsEcuInterface(config)

    def __getattr__(self, name: str) -> Any:  # state, stats, guard, limiter, engaged, faults, inhibit, ...
        if name in ("controls", "interface"):
            raise AttributeError(name)
        return getattr(self.controls, name)

    # ------------------------------------------------------------- inputs
    def _state(self, name: str) -> Any:
        iface = self.interface
        return {RADAR: iface.radar_state, EGO: iface.ego_state}.get(name)

    def feed(self, name: str, signals: Mapping[str, float], now: float) -> None:
        """A valid, decoded frame of input `name` received at `now`."""
        state = self._state(name)
        if state is not None:
            self.interface.apply_signals(name, signals)
            state.accept(now)

    def reject(self, name: str | None, now: float) -> None:
        """A frame on input `name` was rejected."""
        state = self._state(name or "")
        if state is not None:
            state.reject()

    def is_fresh(self, name: str, now: float) -> bool:
        state = self._state(name)
        return state is not None and state.fresh(now)

    # --------------------------------------------------------------- step
    def _outputs(self, cc: CarControl) -> EcuOutputs:
        iface = self.interface
        return EcuOutputs(iface.command_signals(cc), iface.status_signals(self.controls.report()))

    def step(self, now: float) -> EcuOutputs:
        """One command cycle at `now`: the interface's CarState through the core."""
        iface = self.interface
        cc = self.controls.step(iface.car_state(now), now)
        # right after the step the cycle's CarControl is the report (nothing latched in between)
        return EcuOutputs(iface.command_signals(cc), iface.status_signals(cc))

    def status(self) -> dict[str, Any]:
        """Current ECU_STATUS signals (latched bits included; see ``clear_latched``)."""
        return self.interface.status_signals(self.controls.report())

    @property
    def command(self) -> dict[str, Any]:
        """The last CRUISE_CMD signals."""
        return self.interface.command_signals(self.controls.last)

    def shutdown(self, now: float | None = None) -> EcuOutputs:
        return self._outputs(self.controls.shutdown(now))
