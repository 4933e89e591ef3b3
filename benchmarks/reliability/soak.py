"""Soak: hours of closed loop through the full bus path, memory and frame accounting.

Lockstep (:func:`lockstep_soak`): a simulated clock of 10 ms ticks, the ECU at
a 50 Hz command rate (ECU_STATUS 10 Hz), the emulated radar (20 Hz) and speed
sensor (50 Hz) encoding real frames with the fs_ecu codec, python-can's
virtual bus both ways, the ECU logging every frame to a ``.log`` file, and the
shared vehicle model (:class:`hil.plant.Plant`) as the plant behind a lead that
drives a stop-and-go wave (0..22 m/s, period 90 s). Checked: RSS growth after
the first simulated minute (< 5 MB), frames in = frames out on every hop and in
the log read back, the oracle's invariants on every frame the ECU sends, no
collision. No per-tick trace is kept (it would be the only thing growing).

The 50 Hz default is not the shipped tables' certified period (T = 0.05 s, 20 Hz): there the ECU
sets the certificate aside and runs the HJ rule alone, flagged OUTSIDE_CERTIFIED on every status;
the row's note says so (``certificate_status``) and the oracle checks the flag.

Real time (:func:`realtime_soak`): the ECU's own loop (``EcuNode.run`` on
``time.monotonic()``) in a thread, sensors paced by the wall clock; per minute
the CRUISE_CMD count, the mean and worst arrival offset from the ideal
t0 + k * period grid, and late cycles. Drift shows as an offset that grows.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import can

from fs_ecu.ecu.node import EcuNode
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from hil.plant import Plant
from hil.sensors import RadarModel, SpeedSensorModel
from hil.vehicle_side import BusPair, FsVehicleSide

from .common import CaseResult, certificate_status, ecu_setup, hours_text
from .oracle import Oracle

__all__ = ["lockstep_soak", "realtime_soak", "rss_mb"]


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc (Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _lead_speed(t: float) -> float:
    return max(0.0, 10.0 + 12.0 * math.sin(2.0 * math.pi * t / 90.0))


def lockstep_soak(hours: float, *, cmd_rate_hz: float = 50.0, log: bool = True,
                  progress: Callable[[float, float], None] | None = None, ecu: tuple | None = None) -> CaseResult:
    config, table, note = ecu or ecu_setup()
    config = replace(config, ecu=replace(config.ecu, cmd_rate_hz=cmd_rate_hz))
    dt = 0.01
    n_ticks = int(round(hours * 3600.0 / dt))
    n_ego = int(round(config.ecu.ego_period_s / dt))
    n_radar = int(round(config.ecu.radar_period_s / dt))
    buses = BusPair.open(prefix="soak")
    tmp = tempfile.TemporaryDirectory()
    log_path = Path(tmp.name) / "soak.log"
    logger = can.Logger(str(log_path)) if log else None
    node = EcuNode(buses.ecu, config, table, allow_unverified=False, log=logger, interface=FsEcuInterface(config))
    car = FsVehicleSide(buses.car)
    speed, radar = SpeedSensorModel(), RadarModel(max_range=300.0)
    oracle = Oracle(config, table, False)
    cert_state, cert_note = certificate_status(node.controls.guard)
    if oracle.cert_set_aside != (cert_state == "set aside"):
        oracle.fail("certificate", 0.0, f"the ECU's certificate is {cert_state!r}, the oracle's "
                                        f"{'set aside' if oracle.cert_set_aside else 'not set aside'}")
    plant = Plant(config.vehicle, x=0.0, v=10.0)
    lead_x, lead_v = 30.0, 10.0
    received = collisions = 0
    v_cmd: float | None = None
    rss: list[tuple[float, float]] = []
    min_gap = math.inf
    wall0 = time.perf_counter()
    every_min = int(round(60.0 / dt))
    try:
        for k in range(n_ticks):
            t = k * dt
            gap = lead_x - plant.x
            if k % n_ego == 0:
                oracle.on_frame(car.send_ego(speed.measure(plant.v), t), t)
            if k % n_radar == 0:
                g, r, valid = radar.measure(True, gap, lead_v - plant.v)
                oracle.on_frame(car.send_radar(g, r, valid, t), t)
            node.service(t)
            while (out := car.recv_frame()) is not None:
                received += 1
                got = out[1]
                if got is None:
                    oracle.fail("bad_frame_out", t, "the ECU sent a frame its peer rejects")
                    continue
                name, sig = got
                if name == "CRUISE_CMD":
                    oracle.on_step(t)
                    oracle.on_command(sig, t)
                    v_cmd = float(sig["SPEED_CMD"])
                else:
                    oracle.on_status(sig, t, node.stats)
            if v_cmd is not None:
                plant.command(v_cmd)
            plant.step(dt)
            lead_v = _lead_speed(t + dt)
            lead_x += lead_v * dt
            gap = lead_x - plant.x
            if gap < min_gap:
                min_gap = gap
                if gap <= 0.0:
                    collisions += 1
            if k % every_min == 0:
                rss.append((t, rss_mb()))
                if progress is not None:
                    progress(t, n_ticks * dt)
        node.shutdown(n_ticks * dt)
        received += car.drain()
    finally:
        node.shutdown(n_ticks * dt)
        buses.shutdown()
    wall = time.perf_counter() - wall0
    rss.append((n_ticks * dt, rss_mb()))
    codec = node.codec.stats
    ecu_in = sum(codec.accepted.values()) + sum(codec.rejected.values())
    ecu_out = sum(codec.sent.values())
    sent = sum(car.sent.values())
    lost = abs(sent - ecu_in) + abs(ecu_out - received)
    log_rx = log_tx = 0
    if log:
        for m in can.LogReader(str(log_path)):
            if m.is_rx:
                log_rx += 1
            else:
                log_tx += 1
        lost += abs(log_rx - ecu_in) + abs(log_tx - ecu_out)
    tmp.cleanup()
    base = rss[1][1] if len(rss) > 2 else rss[0][1]   # after the first simulated minute (warm-up)
    growth = rss[-1][1] - base
    violations = sum(oracle.violations.values()) + collisions + (1 if growth >= 5.0 else 0)
    examples = list(oracle.examples)
    if growth >= 5.0:
        examples.append(f"RSS grew {growth:.1f} MB (limit 5 MB)")
    if collisions:
        examples.append(f"{collisions} collisions, min gap {min_gap:.2f} m")
    return CaseResult(
        case=f"soak: {hours_text(hours)} lockstep, {cmd_rate_hz:g} Hz", inputs=sent, violations=violations, lost=lost,
        note=(f"RSS {base:.1f} -> {rss[-1][1]:.1f} MB (growth {growth:+.2f} MB); frames ECU in {ecu_in}, out {ecu_out}, "
              f"log {log_rx}+{log_tx}; engaged {oracle.engaged_cycles / max(oracle.cycles, 1):.1%}; "
              f"min gap {min_gap:.1f} m; {hours * 3600 / wall:.0f}x real time; {cert_note}"),
        details={"certificate": cert_state, "rss_mb": rss, "sent": sent, "received": received, "ecu_in": ecu_in, "ecu_out": ecu_out,
                 "log_rx": log_rx, "log_tx": log_tx, "wall_s": wall, "rss_growth_mb": growth,
                 "violations": dict(oracle.violations), "node": node.stats.as_dict()},
        examples=examples,
    )


def realtime_soak(minutes: float, *, cmd_rate_hz: float = 50.0,
                  progress: Callable[[float, float], None] | None = None, ecu: tuple | None = None) -> CaseResult:
    """The ECU's real-time loop for `minutes` of wall clock; per-minute offsets from the ideal schedule."""
    config, table, note = ecu or ecu_setup()
    config = replace(config, ecu=replace(config.ecu, cmd_rate_hz=cmd_rate_hz))
    period = 1.0 / cmd_rate_hz
    buses = BusPair.open(prefix="rt-soak")
    node = EcuNode(buses.ecu, config, table, allow_unverified=False, interface=FsEcuInterface(config))
    cert_state, cert_note = certificate_status(node.controls.guard)
    car = FsVehicleSide(buses.car)
    stop = threading.Event()
    thread = threading.Thread(target=node.run, args=(stop,), name="fs-ecu-soak", daemon=True)
    arrivals: list[float] = []
    rss0 = rss_mb()
    duration = minutes * 60.0
    thread.start()
    mono = time.monotonic
    t0 = mono()
    next_ego = next_radar = t0
    next_progress = t0 + 60.0
    try:
        while True:
            now = mono()
            if now - t0 >= duration:
                break
            if now >= next_ego:
                car.send_ego(15.0, now)
                next_ego += config.ecu.ego_period_s
            if now >= next_radar:
                car.send_radar(30.0, 0.0, 1, now)
                next_radar += config.ecu.radar_period_s
            wait = min(next_ego, next_radar) - mono()
            got = car.recv_frame(timeout=max(wait, 0.0))
            while got is not None:
                if got[0].arbitration_id == car.cmd_id:
                    arrivals.append(mono())
                got = car.recv_frame()
            if progress is not None and now >= next_progress:
                progress(now - t0, duration)
                next_progress += 60.0
    finally:
        stop.set()
        thread.join(timeout=5.0)
        while (got := car.recv_frame(timeout=0.05)) is not None:   # the final (shutdown) frames
            if got[0].arbitration_id == car.cmd_id:
                arrivals.append(mono())
        buses.shutdown()
    if arrivals and len(arrivals) > 1:
        arrivals.pop()   # the shutdown frame is off the schedule
    rss1 = rss_mb()
    st = node.stats
    # offset of each arrival from the ideal grid anchored at the first one
    offsets = [(a - arrivals[0]) - round((a - arrivals[0]) / period) * period for a in arrivals] if arrivals else []
    minute = max(1, int(round(60.0 / period)))
    per_min = [offsets[i:i + minute] for i in range(0, len(offsets), minute)]
    means = [statistics.fmean(c) * 1e3 for c in per_min if c]
    worst = [max(c) * 1e3 for c in per_min if c]
    expected = int(duration / period)
    drift_ms = (means[-1] - means[0]) if len(means) >= 2 else 0.0
    violations = 0
    examples = []
    if abs(drift_ms) > 2.0:
        violations += 1
        examples.append(f"mean arrival offset drifted {drift_ms:+.2f} ms from the first to the last minute")
    lost = abs(st.cmd_sent - 1 - len(arrivals)) if not st.tx_errors else None
    return CaseResult(
        case=f"soak: {minutes:g} min real time, {cmd_rate_hz:g} Hz", inputs=sum(car.sent.values()), violations=violations,
        lost=lost,
        note=(f"{len(arrivals)} CRUISE_CMD of ~{expected}; offset per minute mean "
              f"{means[0] if means else math.nan:.2f}..{means[-1] if means else math.nan:.2f} ms "
              f"(drift {drift_ms:+.2f} ms), worst {max(worst) if worst else math.nan:.1f} ms; late cycles "
              f"{st.late_cycles}, skipped {st.skipped_cycles}; RSS {rss0:.1f} -> {rss1:.1f} MB; {cert_note}"),
        details={"certificate": cert_state, "per_minute_mean_ms": means, "per_minute_worst_ms": worst, "late_cycles": st.late_cycles,
                 "skipped_cycles": st.skipped_cycles, "cmd_sent": st.cmd_sent, "received": len(arrivals)},
        examples=examples,
    )
