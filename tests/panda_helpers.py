"""A TSS2 RAV4's bus as panda sees it, frame by frame, packed by opendbc's own CANPacker.

:func:`car_log` writes a short drive as python-can frames: the car's frames panda checks (at
panda's RX-check rates) and the radar's tracks on `tracks_bus`, with ``is_rx`` True, and the
ECU's ACC_CONTROL at 33 Hz with ``is_rx`` False; ``channel`` is panda's bus number. The driver's
cruise, gas and brake follow the intervals given, and a message can be made silent or given a
broken checksum over an interval, so each test states its situation in one call.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import can
import pytest

from hil.panda_safety import PandaSafety, PandaSafetyUnavailable

PT, RADAR = "toyota_nodsu_pt_generated", "toyota_tss2_adas"   # the TSS2 RAV4's (opendbc)
PLATFORM = "TOYOTA_RAV4_TSS2"
#: panda's Toyota RX checks (opendbc safety/modes/toyota.h) and their rates
CAR_RATES = {"WHEEL_SPEEDS": 83.0, "STEER_TORQUE_SENSOR": 50.0, "PCM_CRUISE": 33.0, "BRAKE_MODULE": 40.0}
ACC_HZ, RADAR_HZ = 33.0, 20.0
N_TRACKS = 16
Interval = tuple[float, float]


def panda_or_skip() -> PandaSafety:
    """A fresh panda as openpilot sets it up for a TSS2 RAV4; the test skips where it cannot be built."""
    try:
        return PandaSafety.for_platform(PLATFORM)
    except PandaSafetyUnavailable as exc:
        pytest.skip(f"panda's safety code cannot be built here: {exc}")


def _inside(t: float, spans: tuple[Interval, ...]) -> bool:
    return any(a <= t < b for a, b in spans)


def _times(rate: float, duration: float) -> list[float]:
    return [round(k / rate, 6) for k in range(math.floor(duration * rate) + 1)]


def car_log(duration: float = 6.0, *, cruise: tuple[Interval, ...] = ((3.0, math.inf),),
            gas: tuple[Interval, ...] = (), brake: tuple[Interval, ...] = (), speed_kph: float = 30.0,
            tracks_bus: int | None = 1, camera_lta: bool = False,
            accel: Callable[[float], float] | None = None, steer: Callable[[float], float] | None = None,
            bad_checksum: dict[str, tuple[Interval, ...]] | None = None,
            silent: dict[str, tuple[Interval, ...]] | None = None) -> list[can.Message]:
    """The frames of `duration` s in time order (the car's before the ECU's at the same instant).

    `accel(t)`: ACCEL_CMD (m/s^2; default 0.5 while cruise is on and no pedal is pressed, else 0).
    `steer(t)`: the ECU also sends STEERING_LKA at 100 Hz with this STEER_TORQUE_CMD (requested when
    not 0). `camera_lta`: the camera's own STEERING_LTA (0x191) reaches bus 0 at 50 Hz, as it would with no
    panda between camera and car.
    """
    from opendbc.can.packer import CANPacker

    pt, radar = CANPacker(PT), CANPacker(RADAR)
    bad, quiet = bad_checksum or {}, silent or {}
    frames: list[tuple[float, int, can.Message]] = []

    def add(t: float, order: int, name: str, packer: CANPacker, values: dict[str, float], bus: int,
            is_rx: bool = True) -> None:
        if _inside(t, quiet.get(name, ())):
            return
        addr, data, _ = packer.make_can_msg(name, bus, values)
        data = bytearray(data)
        if _inside(t, bad.get(name, ())):
            data[-1] ^= 0x5A
        frames.append((t, order, can.Message(timestamp=t, arbitration_id=addr, data=data, is_extended_id=False,
                                             channel=bus, is_rx=is_rx)))

    def pedals(t: float) -> dict[str, bool]:
        return {"cruise": _inside(t, cruise), "gas": _inside(t, gas), "brake": _inside(t, brake)}

    wheel = {f"WHEEL_SPEED_{w}": speed_kph for w in ("FL", "FR", "RL", "RR")}
    for t in _times(CAR_RATES["WHEEL_SPEEDS"], duration):
        add(t, 0, "WHEEL_SPEEDS", pt, wheel, 0)
    for t in _times(CAR_RATES["STEER_TORQUE_SENSOR"], duration):
        add(t, 0, "STEER_TORQUE_SENSOR", pt, {}, 0)
    for t in _times(CAR_RATES["PCM_CRUISE"], duration):
        p = pedals(t)
        add(t, 0, "PCM_CRUISE", pt, {"CRUISE_ACTIVE": int(p["cruise"]), "GAS_RELEASED": int(not p["gas"]),
                                     "CRUISE_STATE": 8 if p["cruise"] else 0}, 0)
    for t in _times(CAR_RATES["BRAKE_MODULE"], duration):
        add(t, 0, "BRAKE_MODULE", pt, {"BRAKE_PRESSED": int(pedals(t)["brake"])}, 0)
    if tracks_bus is not None:
        for t in _times(RADAR_HZ, duration):
            for i in range(N_TRACKS):
                add(t, 1, f"TRACK_A_{i}", radar, {"LONG_DIST": 20.0 + i, "VALID": 1}, tracks_bus)
                add(t, 1, f"TRACK_B_{i}", radar, {"SCORE": 50}, tracks_bus)
    if camera_lta:
        for t in _times(50.0, duration):
            add(t, 1, "STEERING_LTA", pt, {}, 0)
    for t in _times(ACC_HZ, duration):
        p = pedals(t)
        a = accel(t) if accel is not None else (0.5 if p["cruise"] and not (p["gas"] or p["brake"]) else 0.0)
        add(t, 2, "ACC_CONTROL", pt, {"ACCEL_CMD": a, "PERMIT_BRAKING": 1, "ACC_TYPE": 1}, 0, is_rx=False)
    if steer is not None:
        for t in _times(100.0, duration):
            torque = steer(t)
            add(t, 3, "STEERING_LKA", pt, {"STEER_TORQUE_CMD": torque, "STEER_REQUEST": int(torque != 0),
                                           "SET_ME_1": 1}, 0, is_rx=False)
    frames.sort(key=lambda f: (f[0], f[1]))
    return [m for _, _, m in frames]


# ------------------------------------------------------------------ the RAV4 HIL
TRACK_IDS = range(0x180, 0x1A0)         # TRACK_A_0..15, TRACK_B_0..15: the radar's own bus on a TSS2 car


def record_hil_log(path: str, seconds: float = 45.0) -> list[can.Message]:
    """The RAV4 HIL over the demo drive with fs-ecu's ECU: engaged at 3 s, gas at 15-17 s, a brake at 25 s
    (cruise cancelled, engaged again 3 s after the release); the bus log read back, each frame with
    its bus (``channel``) and direction (``is_rx``)."""
    from hil.drives import load_drive
    from hil.harness import ReplayOptions, resolve_ecu, run_replay
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript

    opt = ReplayOptions(vehicle="toyota_rav4_tss2", log_path=path,
                        driver=DriverScript(gas=((15.0, 17.0),), brake=(25.0,)))
    res = run_replay(load_drive(f"demo@0:{seconds:g}"), resolve_ecu("toyota_rav4_tss2", "default"), opt)
    assert res.frames["lost"] == 0
    return list(can.LogReader(path))


class PandaFeed:
    """panda's own code fed frame by frame by a test that plays the car and the ECU itself.

    `rx(msg)`: a frame of the car's (the tracks on the radar's bus 1, the rest on bus 0);
    `tx(msg)`: a frame the ECU sends (bus 0): True if panda sends it on. `clock()` is the time of
    a frame (default: its timestamp). `report()` is the verdict so far as plain data.
    """

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        from hil.panda_safety import LogJudge
        self.judge = LogJudge(panda_or_skip(), clock=clock)

    def rx(self, msg: can.Message) -> bool:
        msg.channel, msg.is_rx = (1 if msg.arbitration_id in TRACK_IDS else 0), True
        v = self.judge.judge(msg)
        return v is not None and v.ok

    def tx(self, msg: can.Message) -> bool:
        msg.channel, msg.is_rx = 0, False
        v = self.judge.judge(msg)
        return v is not None and v.ok

    @property
    def verdict(self):
        return self.judge.verdict

    def report(self) -> dict:
        return self.judge.verdict.as_dict()


def assert_panda_clean(p: dict, *, actuated: bool | None = True, allowed_share: float | None = None) -> None:
    """A run's panda figures (a HIL result's ``frames['panda']`` or :meth:`PandaFeed.report`): nothing
    blocked, no invalid RX, no relay malfunction, the RX checks valid from the first tick on; with
    `actuated`, some ACCEL_CMD != 0 went out (False: none did); `allowed_share`: controls allowed
    on at least that share of the TX frames while the car's cruise was engaged."""
    if p.get("available") is False:
        pytest.skip(f"panda's safety code cannot be built here: {p.get('note')}")
    assert p["blocked_total"] == 0 and p["invalid_rx_total"] == 0 and not p["relay_malfunction"], p
    assert p["rx_checks_invalid_ticks"] == 0, p
    if actuated is not None and "nonzero_accel_frames" in p:
        assert (p["nonzero_accel_frames"] > 0) is actuated, p
    if allowed_share is not None:
        assert p["controls_allowed_while_cruise_share"] >= allowed_share, p
