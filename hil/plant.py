"""The simulated ego vehicle: the shared vehicle model driven by CRUISE_CMD.

It uses :func:`fs_ecu.model.vehicle.ego_accel` and :func:`fs_ecu.model.vehicle.integrate_speed`
(the model the ECU's guard tables were computed for), so the plant and the
analysis agree by construction. Position is integrated with the trapezoid
rule. The harness decides which speed it tracks (SPEED_CMD while engaged, the
recorded driver otherwise; see :mod:`hil.harness`); without any command yet it
keeps its initial speed.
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

    def command(self, v_cmd: float) -> None:
        self.v_cmd = v_cmd

    def step(self, dt: float) -> None:
        if self.v_cmd is None:
            a = 0.0
        else:
            a = ego_accel(self.v_cmd, self.v, self.params)
        v_new = integrate_speed(self.v, a, dt)
        self.x += 0.5 * (self.v + v_new) * dt
        self.a = (v_new - self.v) / dt
        self.v = v_new
