"""ECU benchmark: per-cycle processing latency, ratio to bare cantools, command period jitter.

    python benchmarks/bench_ecu.py            # full run (~30 s)
    python benchmarks/bench_ecu.py --quick    # smoke run (~8 s)

1. Processing latency of one command cycle: 2 input frames (RADAR_LEAD,
   EGO_SPEED) -> checks + decode -> controller -> guard (table lookup) ->
   limiter/state machine -> encode 2 output frames (CRUISE_CMD, ECU_STATUS)
   as can.Message objects. Median and p99 over many cycles with varying inputs.
2. The same frames through bare cantools (decode the two inputs, encode the
   two outputs with the same signal values): the ratio ours / bare.
3. Command period jitter of EcuNode.run() on python-can's virtual bus at 20 Hz
   and 50 Hz while a feeder thread sends inputs at 50/20 Hz: |period - T| from
   the receiver's timestamps, p99 and max, plus the node's own lateness
   (send time - slot time); with default scheduling and, where permitted,
   with the node's thread under SCHED_FIFO (what `fs-ecu run --rt-priority`
   does on a real ECU host).

Latency is reported on the wall clock (what the bus sees, including time the
process was descheduled on a loaded machine) and in thread CPU time (the
processing cost itself).

Targets (2-core machine): processing p99 <= 100 us, ratio <= 2.0, jitter p99 <= 2 ms at 50 Hz; with a
4-D table and its certificate behind the actuator (--profile paper_lag) p99 <= 60 us and ratio <= 1.3.
`--compiled off` measures the certified decision as plain Python (default auto: compiled with numba
where it is installed, as `fs-ecu run` does).
The figures are noisy on a shared machine; the script prints what it measured.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fs_ecu.compiled import accelerator as compiled_accelerator  # noqa: E402
from fs_ecu.ecu.node import EcuNode  # noqa: E402
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.model.config import load_config  # noqa: E402
from fs_ecu.model.table import SafetyTable, default_table_path  # noqa: E402
from hil.vehicle_side import BusPair, FsVehicleSide, virtual_channel  # noqa: E402

TARGET_P99_US = 100.0
TARGET_RATIO = 2.0
TARGET_JITTER_MS = 2.0
TARGET_TOYOTA_RATIO = 2.0   # the RAV4 interface's processing p99 against the fs_ecu interface's
TARGET_P99_4D_US = 60.0     # a 4-D table with its certificate behind the actuator: the decision may not cost more
TARGET_RATIO_4D = 1.3


def _table(cfg) -> SafetyTable:
    path = default_table_path(cfg.name)
    if path.is_file():
        try:
            t = SafetyTable.load(path)
            t.check_matches(cfg)
            return t
        except Exception:
            pass
    # synthetic table of a realistic size (101 x 81 x 61): V = gap - h * ego - 2, NOMINAL mostly
    gap = np.linspace(0.0, 300.0, 101)
    rel = np.linspace(-50.0, 50.0, 81)
    ego = np.linspace(0.0, 70.0, 61)
    value = (gap[:, None, None] - 0.4 * ego[None, None, :] - 2.0 + 0.0 * rel[None, :, None]).astype(np.float32)
    return SafetyTable.from_config(cfg, gap, rel, ego, value, horizon_s=10.0, scheme="bench",
                                   solver_version="bench", created="bench")


def _inputs(n: int) -> list[tuple[float, float, float]]:
    """A varying drive: gap, rel, ego through all controller regions (0.01 quantized)."""
    t = np.arange(n) * 0.05
    gap = 25.0 + 18.0 * np.sin(t / 3.0)
    rel = 3.0 * np.sin(t / 1.7)
    ego = 12.0 + 6.0 * np.sin(t / 5.0)
    return [(round(float(g), 2), round(float(r), 2), round(float(e), 2)) for g, r, e in zip(gap, rel, ego)]


class _NullBus(can.BusABC):
    """A bus that sends nowhere (the latency benchmark measures processing, not I/O)."""

    def __init__(self) -> None:
        super().__init__(channel="null")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        pass

    def _recv_internal(self, timeout: float | None):
        return None, False


def _freeze() -> None:
    """As `fs-ecu run` does after start-up (gc.freeze): the set-up, here also the pre-built input
    frames (30,000 cycles of them), is not walked by the collector during the measured cycles; left
    in, it made the RAV4 p99 swing 130-200 us between identical runs."""
    gc.collect()
    gc.freeze()


def bench_processing(n: int, profile: str = "paper", compiled: str = "auto") -> dict[str, float]:
    cfg = load_config(profile)
    table = _table(cfg)
    car = FsVehicleSide(_NullBus())
    frames = [(car.radar_frame(g, r, 1, 0.0), car.ego_frame(e, 0.0)) for g, r, e in _inputs(n)]
    car.bus.shutdown()
    itf = FsEcuInterface(cfg)
    node = EcuNode(_NullBus(), cfg, table, interface=itf, accelerator=compiled_accelerator(compiled))
    _freeze()
    controls = node.controls
    period = 1.0 / cfg.ecu.cmd_rate_hz
    handle, step, send = node.handle, controls.step, node._send
    car_state, cmd_signals, status_signals = itf.car_state, itf.command_signals, itf.status_signals
    outs = []
    ours, ours_cpu = [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    for k, (radar, ego) in enumerate(frames):
        now = k * period
        c0 = tc()
        t0 = pc()
        handle(radar, now)
        handle(ego, now)
        cc = step(car_state(now), now)
        cmd, st = cmd_signals(cc), status_signals(cc)
        send("CRUISE_CMD", cmd, now)
        send("ECU_STATUS", st, now)
        t1 = pc()
        c1 = tc()
        ours.append(t1 - t0)
        ours_cpu.append(c1 - c0)
        outs.append((cmd, st))
    node.bus.shutdown()
    assert node.codec.stats.rejected_total == 0, node.codec.stats.as_dict()
    engaged = controls.stats.engaged_cycles

    db = node.codec.db
    m_radar, m_ego = db.get_message_by_name("RADAR_LEAD"), db.get_message_by_name("EGO_SPEED")
    m_cmd, m_st = db.get_message_by_name("CRUISE_CMD"), db.get_message_by_name("ECU_STATUS")
    bare, bare_cpu = [], []
    for (radar, ego), (cmd, st) in zip(frames, outs):
        cmd = dict(cmd, COUNTER=0, CHECKSUM=0)
        st = dict(st, COUNTER=0, CHECKSUM=0)
        c0 = tc()
        t0 = pc()
        m_radar.decode(radar.data, decode_choices=False)
        m_ego.decode(ego.data, decode_choices=False)
        m_cmd.encode(cmd, padding=False, strict=True)
        m_st.encode(st, padding=False, strict=True)
        t1 = pc()
        c1 = tc()
        bare.append(t1 - t0)
        bare_cpu.append(c1 - c0)

    warm = min(1000, n // 10)
    us = {k: np.array(v[warm:]) / 1e3 for k, v in
          (("ours", ours), ("ours_cpu", ours_cpu), ("bare", bare), ("bare_cpu", bare_cpu))}
    res: dict = {"cycles": len(us["ours"]), "engaged_fraction": engaged / n, "table": table.source,
                 "certificate": node.controls.guard.certificate_use, "decision": node.controls.guard.decision,
                 "four_d": table.ndim == 4,
                 "_samples_us": {"ours": us["ours"], "ours_cpu": us["ours_cpu"]}}
    for k, v in us.items():
        res[f"{k}_median_us"] = float(np.median(v))
        res[f"{k}_p99_us"] = float(np.percentile(v, 99))
    res["ratio_median"] = res["ours_median_us"] / res["bare_median_us"]
    res["ratio_cpu_median"] = res["ours_cpu_median_us"] / res["bare_cpu_median_us"]
    return res


def _toyota_cycles(n: int) -> list[list[can.Message]]:
    """The RAV4 TSS2 frames that arrive in each 30 ms command period (kernel-filtered to the ECU's
    inputs: SPEED 50 Hz, WHEEL_SPEEDS 83, PCM_CRUISE 33, PCM_CRUISE_2 33, BRAKE_MODULE 40, the 16
    TRACK_A slots at 20 Hz), over the same varying drive as the fs_ecu benchmark."""
    from hil.vehicles.toyota_rav4_tss2.carside import CAR_PERIODS, RADAR_PERIOD_S, TRACKS_A, ToyotaVehicleSide

    side = ToyotaVehicleSide(_NullBus())
    inputs = _inputs(int(n * 0.03 / 0.05) + 2)
    periods = {k: v for k, v in CAR_PERIODS.items() if k != "STEER_TORQUE_SENSOR"}
    nxt = dict.fromkeys(periods, 0.0)
    radar_next = 0.0
    cycles = []
    for k in range(n):
        t_end = (k + 1) * 0.03
        gap, rel, ego = inputs[int(k * 0.03 / 0.05)]
        kph = ego * 3.6
        frames = []
        for name, period in periods.items():
            while nxt[name] < t_end:
                sig = {"SPEED": {"SPEED": kph}, "PCM_CRUISE": {"CRUISE_ACTIVE": 1, "GAS_RELEASED": 1, "CRUISE_STATE": 8},
                       "PCM_CRUISE_2": {"MAIN_ON": 1}, "BRAKE_MODULE": {"BRAKE_PRESSED": 0}}.get(
                    name, dict.fromkeys(("WHEEL_SPEED_FR", "WHEEL_SPEED_FL", "WHEEL_SPEED_RR", "WHEEL_SPEED_RL"), kph))
                frames.append(side.frame(name, sig, nxt[name]))
                nxt[name] += period
        while radar_next < t_end:
            for i, name in enumerate(TRACKS_A):
                sig = {"LONG_DIST": gap, "LAT_DIST": 0.1, "REL_SPEED": rel, "VALID": 1} if i == 0 else \
                    {"LONG_DIST": 60.0 + i, "LAT_DIST": 3.6 if i % 2 else -3.6, "REL_SPEED": 0.0, "VALID": 1} \
                    if i < 4 else {"LONG_DIST": 327.0, "VALID": 0}
                frames.append(side.frame(name, sig, radar_next))
            radar_next += RADAR_PERIOD_S
        cycles.append(sorted(frames, key=lambda m: m.timestamp))
    side.bus.shutdown()
    return cycles


def bench_processing_toyota(n: int, compiled: str = "auto") -> dict[str, float]:
    """One RAV4 command cycle: the period's input frames -> checks, lead selection -> the same core ->
    ACC_CONTROL (+ the STEERING_LKA frames of the period) as can.Message objects."""
    from fs_ecu.vehicles.toyota_rav4_tss2.interface import ToyotaRav4Tss2Interface

    cfg = load_config("toyota_rav4_tss2")
    path = default_table_path(cfg.name)
    table = None
    if path.is_file():
        table = SafetyTable.load(path)
        table.check_matches(cfg)
    cycles = _toyota_cycles(n)
    itf = ToyotaRav4Tss2Interface(cfg)
    node = EcuNode(_NullBus(), cfg, table, allow_unverified=table is None, interface=itf,
                   accelerator=compiled_accelerator(compiled))
    _freeze()
    controls = node.controls
    handle, send, car_state, step = node.handle, node._send, itf.car_state, controls.step
    acc_signals = itf.command_signals
    lka = itf.output("STEERING_LKA").signals
    period = 0.03
    ours, ours_cpu, frames = [], [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    for k, batch in enumerate(cycles):
        now = (k + 1) * period
        c0 = tc()
        t0 = pc()
        for msg in batch:
            handle(msg, now)
        cc = step(car_state(now), now)
        send("ACC_CONTROL", acc_signals(cc), now)
        for _ in range(3):
            send("STEERING_LKA", lka(cc), now)
        t1 = pc()
        c1 = tc()
        ours.append(t1 - t0)
        ours_cpu.append(c1 - c0)
        frames.append(len(batch))
    node.bus.shutdown()
    assert itf.stats.rejected_total == 0, itf.stats.as_dict()
    warm = min(1000, n // 10)
    res: dict = {"cycles": n - warm, "engaged_fraction": controls.stats.engaged_cycles / n,
                 "table": table.source if table is not None else None, "frames_per_cycle": float(np.mean(frames))}
    res["_samples_us"] = {}
    for key, v in (("ours", ours), ("ours_cpu", ours_cpu)):
        arr = np.array(v[warm:]) / 1e3
        res["_samples_us"][key] = arr
        res[f"{key}_median_us"] = float(np.median(arr))
        res[f"{key}_p99_us"] = float(np.percentile(arr, 99))
    return res


def bench_toyota_vs_fs(n: int, rounds: int = 5, compiled: str = "auto") -> dict:
    """Both interfaces' cycles in `rounds` alternating runs, percentiles over the pooled samples.

    Why interleaved: a p99 is the tail, and on a shared machine a burst of other work lands in one
    run or the other; measured back to back the ratio swung from 1.7 to 3.0 on an idle machine.
    Alternating short runs expose both to the same background, so the ratio measures the code.
    """
    per = max(2000, n // rounds)
    pooled: dict[str, dict[str, list]] = {"fs_ecu": {"ours": [], "ours_cpu": []},
                                          "toyota_rav4_tss2": {"ours": [], "ours_cpu": []}}
    last: dict[str, dict] = {}
    for _ in range(rounds):
        for name, fn in (("fs_ecu", bench_processing), ("toyota_rav4_tss2", bench_processing_toyota)):
            r = fn(per, compiled=compiled)
            for key in ("ours", "ours_cpu"):
                pooled[name][key].append(r["_samples_us"][key])
            last[name] = r
    out: dict = {"rounds": rounds, "cycles_per_round": per}
    for name, keys in pooled.items():
        o = {"frames_per_cycle": last[name].get("frames_per_cycle", 2.0)}
        for key, parts in keys.items():
            arr = np.concatenate(parts)
            o[f"{key}_median_us"] = float(np.median(arr))
            o[f"{key}_p99_us"] = float(np.percentile(arr, 99))
        out[name] = o
    for key in ("", "_cpu"):
        out[f"p99_ratio{key}"] = out["toyota_rav4_tss2"][f"ours{key}_p99_us"] / out["fs_ecu"][f"ours{key}_p99_us"]
    return out


def _can_fifo() -> bool:
    """SCHED_FIFO available (Linux, root or CAP_SYS_NICE)?"""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, old[0], old[1])
        return True
    except (OSError, PermissionError):
        return False


def bench_jitter(rate_hz: float, seconds: float, rt: bool = False) -> dict[str, float]:
    cfg = load_config("paper")
    cfg = replace(cfg, ecu=replace(cfg.ecu, cmd_rate_hz=rate_hz))
    buses = BusPair.open(prefix="bench")
    node = EcuNode(buses.ecu, cfg, None, allow_unverified=True, interface=FsEcuInterface(cfg))
    car = FsVehicleSide(buses.car)
    stop = threading.Event()
    stamps: list[float] = []

    def feeder() -> None:
        k, t0 = 0, time.monotonic()
        while not stop.is_set():
            car.send_ego(12.0, 0.0)
            if k % 5 == 0:
                car.send_radar(25.0, -1.0, 1, 0.0)
            k += 1
            stop.wait(max(0.0, t0 + k * 0.01 - time.monotonic()))  # inputs at 100 Hz ticks: ego 100 Hz, radar 20 Hz

    def receiver() -> None:
        while not stop.is_set():
            got = car.recv_frame(timeout=0.05)
            if got is not None and got[0].arbitration_id == car.cmd_id:
                stamps.append(got[0].timestamp)

    if rt:  # the node's thread only (as `fs-ecu run --rt-priority 10`); the feeder threads stay normal
        old_sched = os.sched_getscheduler(0), os.sched_getparam(0)
    threads = [threading.Thread(target=feeder), threading.Thread(target=receiver)]
    for th in threads:
        th.start()
    timer = threading.Timer(seconds, stop.set)
    timer.start()
    try:
        if rt:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        node.run(stop)
    finally:
        if rt:
            os.sched_setscheduler(0, *old_sched)
        stop.set()
        for th in threads:
            th.join()
        buses.shutdown()
    period = 1.0 / rate_hz
    d = np.diff(np.array(stamps[1:-1]))  # drop the first and the final (shutdown) frame
    jit_ms = np.abs(d - period) * 1e3
    return {
        "rate_hz": rate_hz,
        "frames": len(stamps),
        "period_mean_ms": float(d.mean() * 1e3),
        "jitter_p99_ms": float(np.percentile(jit_ms, 99)),
        "jitter_max_ms": float(jit_ms.max()),
        "late_cycles": node.stats.late_cycles,
        "skipped_cycles": node.stats.skipped_cycles,
        "max_lateness_ms": node.stats.max_lateness_s * 1e3,
    }


def bench_jitter_process(rate_hz: float, seconds: float) -> dict[str, float]:
    """`fs-ecu run` in its own process (no other Python thread in it); periods from its --log."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.csv"
        cmd = [sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "virtual", "--channel",
               virtual_channel("bench"), "--table", "none", "--cmd-rate", f"{rate_hz:g}",
               "--duration", f"{seconds:g}", "--log", str(log)]
        subprocess.run(cmd, check=True, capture_output=True, timeout=seconds + 60,
                       cwd=Path(__file__).resolve().parent.parent)
        side = FsVehicleSide(_NullBus())
        side.bus.shutdown()
        cmd_id = side.cmd_id
        stamps = [m.timestamp for m in can.LogReader(str(log)) if m.arbitration_id == cmd_id]
    period = 1.0 / rate_hz
    d = np.diff(np.array(stamps[1:-1]))
    jit_ms = np.abs(d - period) * 1e3
    return {"rate_hz": rate_hz, "frames": len(stamps), "period_mean_ms": float(d.mean() * 1e3),
            "jitter_p99_ms": float(np.percentile(jit_ms, 99)), "jitter_max_ms": float(jit_ms.max()),
            "late_cycles": -1, "skipped_cycles": -1, "max_lateness_ms": float("nan")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short run (smoke test)")
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    ap.add_argument("--no-rt", action="store_true", help="skip the SCHED_FIFO jitter run")
    ap.add_argument("--profile", default="paper",
                    help="the fs_ecu vehicle's profile for the processing latency (paper_lag: its 4-D table and "
                         "the certificate behind the actuator)")
    ap.add_argument("--compiled", choices=("auto", "on", "off"), default="auto",
                    help="the certified decision compiled with numba (as fs-ecu run --compiled; off: plain Python)")
    args = ap.parse_args()
    n = 5000 if args.quick else 30000
    secs = 2.0 if args.quick else 10.0

    print(f"fs-ecu benchmark ({'quick' if args.quick else 'full'}), python {sys.version.split()[0]}, "
          f"python-can {can.__version__}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} CPUs, load average {load:.2f} (shared machine: figures are noisy)")
    modes = [("in-process with feeder threads, default scheduling", "thread")]
    if not args.no_rt and _can_fifo():
        modes.append(("in-process with feeder threads, loop under SCHED_FIFO (--rt-priority 10)", "fifo"))
    modes.append(("`fs-ecu run` alone in its own process, default scheduling (periods from its --log)", "process"))
    total = 1 + 2 * len(modes)
    print(f"[1/{total}] processing latency over {n} cycles (2 frames in, controller, guard, 2 frames out) ...",
          flush=True)
    proc = bench_processing(n, args.profile, args.compiled)
    cert = proc.get("certificate")
    # behind the actuator the certified decision must cost no more than the 3-D one did
    p99_target, ratio_target = (TARGET_P99_4D_US, TARGET_RATIO_4D) if proc["four_d"] else (TARGET_P99_US, TARGET_RATIO)
    print(f"      profile {args.profile}, certificate {cert}, decision {proc['decision']}")
    print(f"      table: {proc['table']}; engaged in {100 * proc['engaged_fraction']:.0f}% of the cycles")
    for label, key in (("wall clock (perf_counter)", ""), ("CPU time (thread_time)  ", "_cpu")):
        p99 = proc[f"ours{key}_p99_us"]
        print(f"      {label}: ours median {proc[f'ours{key}_median_us']:6.1f} us, p99 {p99:7.1f} us "
              f"(target <= {p99_target:.0f}: {'OK' if p99 <= p99_target else 'MISSED'}); bare cantools "
              f"median {proc[f'bare{key}_median_us']:6.1f} us, p99 {proc[f'bare{key}_p99_us']:7.1f} us")
    r, rp = proc["ratio_median"], proc["ours_p99_us"] / proc["bare_p99_us"]
    print(f"      ratio ours / bare (medians): {r:.2f} wall, {proc['ratio_cpu_median']:.2f} CPU "
          f"(target <= {ratio_target}: {'OK' if r <= ratio_target else 'MISSED'}); p99s: {rp:.2f} wall")
    print(f"      toyota_rav4_tss2 interface over {n} cycles of 30 ms (the period's input frames, the core, "
          f"ACC_CONTROL + STEERING_LKA out) ...", flush=True)
    both = bench_toyota_vs_fs(n, compiled=args.compiled)
    toy, fs = both["toyota_rav4_tss2"], both["fs_ecu"]
    proc["toyota_rav4_tss2"] = both
    print(f"      ({both['rounds']} alternating runs of {both['cycles_per_round']} cycles per interface, "
          f"percentiles over the pooled cycles)")
    for label, key in (("wall clock (perf_counter)", ""), ("CPU time (thread_time)  ", "_cpu")):
        ratio = both[f"p99_ratio{key}"]
        print(f"      {label}: median {toy[f'ours{key}_median_us']:6.1f} us, p99 {toy[f'ours{key}_p99_us']:7.1f} us "
              f"({toy['frames_per_cycle']:.1f} frames in per cycle); fs_ecu p99 {fs[f'ours{key}_p99_us']:6.1f} us; "
              f"ratio {ratio:.2f} (target <= {TARGET_TOYOTA_RATIO}: {'OK' if ratio <= TARGET_TOYOTA_RATIO else 'MISSED'})")
    jit = []
    step = 1
    for mode, kind in modes:
        for rate in (20.0, 50.0):
            step += 1
            print(f"[{step}/{total}] command period jitter at {rate:g} Hz on the virtual bus, "
                  f"{mode} ({secs:g} s) ...", flush=True)
            j = bench_jitter_process(rate, secs) if kind == "process" else bench_jitter(rate, secs, rt=kind == "fifo")
            j["mode"] = mode
            jit.append(j)
            ok = "" if rate != 50.0 else (f" (target p99 <= {TARGET_JITTER_MS} ms: "
                                          f"{'OK' if j['jitter_p99_ms'] <= TARGET_JITTER_MS else 'MISSED'})")
            extra = "" if kind == "process" else (f"; late {j['late_cycles']}, skipped {j['skipped_cycles']}, "
                                                  f"max lateness {j['max_lateness_ms']:.3f} ms")
            print(f"      {j['frames']} frames, mean period {j['period_mean_ms']:.3f} ms, |period - T| p99 "
                  f"{j['jitter_p99_ms']:.3f} ms, max {j['jitter_max_ms']:.3f} ms{extra}{ok}")
    if args.json:
        proc.pop("_samples_us", None)   # raw cycle times stay out of the figures file
        Path(args.json).write_text(json.dumps({"processing": proc, "jitter": jit}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
