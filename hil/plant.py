"""The simulated ego vehicle: the shared vehicle model driven by CRUISE_CMD.

It uses :func:`fs_ecu.model.vehicle.ego_accel` and :func:`fs_ecu.model.vehicle.integrate_speed`
(the model the ECU's guard tables were computed for), so the plant and the
analysis agree by construction. Position is integrated with the trapezoid
rule. The harness decides which speed it tracks (SPEED_CMD while engaged, the
recorded driver otherwise; see :mod:`hil.harness`); without any command yet it
keeps its initial speed. While the driver drives, the car responds with the driver's own lag
(`driver`), not with the profile's tau: that is the ECU's velocity loop, which the driver's
pedals bypass.
"""

from __future__ import annotations

from dataclasses import dataclass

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

    def command(self, v_cmd: float, by_driver: bool = False) -> None:
        self.v_cmd = v_cmd
        self.by_driver = by_driver

    def step(self, dt: float) -> None:
        if self.v_cmd is None:
            a = 0.0
        else:
            params = self.driver if (self.by_driver and self.driver is not None) else self.params
            a = ego_accel(self.v_cmd, self.v, params)
        v_new = integrate_speed(self.v, a, dt)
        self.x += 0.5 * (self.v + v_new) * dt
        self.a = (v_new - self.v) / dt
        self.v = v_new
