"""Helpers for the fs_ecu tests: a lockstep harness on python-can's real virtual bus.

The harness plays the vehicle side (radar + ego speed transmitter, command
receiver) with its own FsCodec, so every frame the ECU sees is a real encoded
CAN frame and every output is decoded from the bus.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import can
import numpy as np

from fs_ecu.can.codec import FsCodec
from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.node import EcuNode
from fs_ecu.model.table import SafetyTable
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from hil.vehicle_side import FsVehicleSide


DT = 0.01  # harness tick (s)


class Cycle(NamedTuple):
    """One command cycle's CRUISE_CMD and ECU_STATUS signals."""

    command: dict[str, Any]
    status: dict[str, Any]


@dataclass
class SignalBench:
    """The core (Controls) behind our DBC's interface, fed decoded signals instead of frames: no bus.

    ``feed`` / ``reject`` go to the interface's receive states as the codec would; ``step`` is one
    command cycle, the interface's CarState through the core, its signals back.
    """

    controls: Controls
    iface: FsEcuInterface

    @classmethod
    def make(cls, config: EcuConfig, table: SafetyTable | None = None, **controls: Any) -> "SignalBench":
        return cls(Controls(config, table, **controls), FsEcuInterface(config))

    def feed(self, name: str, signals: dict[str, float], now: float) -> None:
        self.iface.feed(name, signals, now)

    def reject(self, name: str) -> None:
        self.iface.reject(name)

    def step(self, now: float) -> Cycle:
        cc = self.controls.step(self.iface.car_state(now), now)
        return Cycle(self.iface.command_signals(cc), self.iface.status_signals(cc))

    def shutdown(self, now: float | None = None) -> Cycle:
        cc = self.controls.shutdown(now)
        return Cycle(self.iface.command_signals(cc), self.iface.status_signals(cc))


def config_with(profile: str = "paper", **ecu: Any) -> EcuConfig:
    cfg = load_config(profile)
    if ecu:
        cfg = replace(cfg, ecu=replace(cfg.ecu, **ecu))
    return cfg


def config_guard(cfg: EcuConfig, **guard: Any) -> EcuConfig:
    return replace(cfg, guard=replace(cfg.guard, **guard))


def linear_gap_table(cfg: EcuConfig, offset: float = 10.0, gap_max: float = 100.0,
                     slope: float = 1.0) -> SafetyTable:
    """A small table with V = slope * (gap - offset) (exact under trilinear interpolation)."""
    gap = np.linspace(0.0, gap_max, 21)
    rel = np.linspace(-20.0, 20.0, 5)
    ego = np.linspace(0.0, 40.0, 5)
    value = np.broadcast_to(slope * (gap[:, None, None] - offset), (gap.size, rel.size, ego.size))
    return SafetyTable.from_config(cfg, gap, rel, ego, value.astype(np.float32), horizon_s=5.0,
                                   scheme="test", solver_version="test", created="2026-01-01T00:00:00Z")


def vbus(channel: str) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)


@dataclass
class Harness:
    """ECU node + the vehicle side (hil.vehicle_side.FsVehicleSide) on one virtual channel, simulated clock."""

    config: EcuConfig
    table: SafetyTable | None = None
    allow_unverified: bool = True
    log: Any = None
    ecu_bus: Any = None
    car_bus: Any = None
    node: Any = None
    side: Any = None
    commands: list = field(default_factory=list)   # (t, signals)
    statuses: list = field(default_factory=list)   # (t, signals)
    raw_out: list = field(default_factory=list)    # every can.Message the ECU sent
    t: float = 0.0
    k: int = 0                                     # next simulated tick (DT each)

    def __post_init__(self) -> None:
        # no trailing digits: python-can log writers (BLF) turn them into a 16-bit channel number
        channel = f"ecu-test-{uuid.uuid4().hex}-bus"
        if self.ecu_bus is None:
            self.ecu_bus = vbus(channel)
        self.car_bus = vbus(channel)
        self.side = FsVehicleSide(self.car_bus)
        self.node = EcuNode(self.ecu_bus, self.config, self.table,
                            allow_unverified=self.allow_unverified, log=self.log,
                            interface=FsEcuInterface(self.config))

    @property
    def car(self) -> FsCodec:
        """The vehicle side's codec (tests encode hand-made frames with it)."""
        return self.side.codec

    # vehicle side ------------------------------------------------------
    def send_ego(self, speed: float) -> can.Message:
        return self.side.send_ego(speed, self.t)

    def send_radar(self, gap: float, rel: float, valid: int = 1) -> can.Message:
        return self.side.send_radar(gap, rel, valid, self.t)

    def send_raw(self, msg: can.Message) -> None:
        self.side.send_raw(msg)

    def service(self, t: float) -> list[tuple[str, dict]]:
        """Service the ECU at t and collect what it sent."""
        self.t = t
        self.node.service(t)
        return self.collect(t)

    def collect(self, t: float) -> list[tuple[str, dict]]:
        got = []
        while (item := self.side.recv_frame()) is not None:
            msg, res = item
            self.raw_out.append(msg)
            assert res is not None, f"ECU sent a frame its peer rejects: {msg}"
            name, sig = res
            (self.commands if name == "CRUISE_CMD" else self.statuses).append((t, sig))
            got.append(res)
        return got

    def drive(self, t_end: float, gap: float | None = 30.0, rel: float = 0.0, ego: float | None = 10.0,
              valid: int = 1, radar_every: int = 5, ego_every: int = 2) -> None:
        """Run ticks of DT up to t_end with constant inputs (None: that input is silent).

        Radar every 5 ticks (20 Hz), ego every 2 ticks (50 Hz), the ECU serviced every tick.
        """
        k_end = int(round(t_end / DT))
        for k in range(self.k, k_end + 1):
            self.t = k * DT
            if ego is not None and k % ego_every == 0:
                self.send_ego(ego)
            if gap is not None and k % radar_every == 0:
                self.send_radar(gap, rel, valid)
            self.service(k * DT)
        self.k = max(self.k, k_end + 1)

    def last_cmd(self) -> dict:
        return self.commands[-1][1]

    def last_status(self) -> dict:
        return self.statuses[-1][1]

    def close(self) -> None:
        self.node.shutdown(self.t + 0.001)
        self.collect(self.t + 0.001)
        for b in (self.ecu_bus, self.car_bus):
            try:
                b.shutdown()
            except Exception:
                pass

    def __enter__(self) -> "Harness":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
