"""The simulated ego vehicle: the shared vehicle model driven by the ECU's commands.

It uses :func:`fs_ecu.model.vehicle.ego_accel`, :func:`fs_ecu.model.vehicle.integrate_speed`
and the actuator of :mod:`fs_ecu.model.actuator` (the model the ECU's guard tables were computed
for), so the plant and the analysis agree by construction. Position is integrated with the
trapezoid rule. The harness decides what it tracks (SPEED_CMD while engaged, the RAV4's ACCEL_CMD
through :meth:`Plant.command_accel`, the recorded driver otherwise; see :mod:`hil.harness`);
without any command yet it keeps its initial speed.

What the interface requests (the velocity law on the car's speed, or ACCEL_CMD) reaches the
motion through the car's actuator, :class:`fs_ecu.model.actuator.ActuatorState` (a lag and a
dead time, exact over each step); without one (``actuator=None``) the acceleration is the request,
the model without an actuator. While the driver drives, the car responds with the driver's own lag
(`driver`), not through the actuator and not with the profile's tau: the driver's pedals bypass the
ECU's velocity loop; the actuator's state follows what the car does, so a hand-over starts from it.
"""

from __future__ import annotations

from dataclasses import dataclass

from fs_ecu.model.actuator import ActuatorState
from fs_ecu.model.vehicle import VehicleParams, ego_accel, integrate_speed

__all__ = ["Plant"]


@dataclass
class Plant:
    params: VehicleParams
    x: float = 0.0          # m, same frame as the recorded ego position
    v: float = 0.0          # m/s
    a: float = 0.0          # m/s^2 applied over the last step
    v_cmd: float | None = None   # None: no command yet, hold the initial speed
    #: the car's response while the driver drives: the driver works the pedals, not the ECU's
    #: velocity loop (params.tau); None: the same as params
    driver: VehicleParams | None = None
    by_driver: bool = False
    #: the car's actuator between the interface's request and the motion; None: a is the request
    actuator: ActuatorState | None = None
    #: an acceleration request (the RAV4's ACCEL_CMD) instead of a speed command; None: speed mode
    a_cmd: float | None = None

    def command(self, v_cmd: float, by_driver: bool = False) -> None:
        self.v_cmd = v_cmd
        self.by_driver = by_driver
        self.a_cmd = None

    def command_accel(self, a: float) -> None:
        """The interface requests the acceleration `a` (held until the next command)."""
        self.a_cmd = a

    def step(self, dt: float) -> None:
        act = self.actuator
        requested = True        # the interface's request moves the car (not the driver, not "no command")
        if self.a_cmd is not None:
            a = self.a_cmd
        elif self.v_cmd is None:
            a, requested = 0.0, False
        elif self.by_driver and self.driver is not None:
            a, requested = ego_accel(self.v_cmd, self.v, self.driver), False
        else:
            a = ego_accel(self.v_cmd, self.v, self.params)
        if act is not None and requested:
            if dt != act.dt:
                raise ValueError(f"the actuator steps dt = {act.dt:g} s, the plant was stepped with {dt:g} s")
            a = act.step(a)
        v_new = integrate_speed(self.v, a, dt)
        self.x += 0.5 * (self.v + v_new) * dt
        self.a = (v_new - self.v) / dt
        self.v = v_new
        if act is not None:
            if requested:
                act.settle(v_new)
            else:
                act.bypass(self.a)
