"""Fault injection in the closed-loop HIL replay (lockstep), with reaction and recovery times.

Each case replays a built-in drive through :func:`hil.harness.run_replay`
with a :class:`hil.faults.FaultInjector` on the bus and measures, per
injected window [t0, t1):

* reaction: t0 to the first CRUISE_CMD with ENGAGED=0 (for the cut-in: to the
  first braking command, SPEED_CMD below the ego speed; for send errors, none:
  an ECU that cannot send cannot disengage either);
* recovery: t1 to ENGAGED=1 again (cut-in: to GUARD_STATE leaving OVERRIDE);
* what followed: collisions (gap <= 0) and the smallest criterion margin
  gap - h * v_ego after t0 (h = the profile's criterion, 0.4 s).

Invariant checks per window: an input the ECU must see as stale or invalid
for longer than the detection bound (stale_periods * period + 2 command
periods) never coexists with ENGAGED=1; the expected ECU_STATUS.FAULT bit is
seen; and the frame accounting closes (harness-sent = ECU accepted + rejected
+ dropped + held - extra; each flipped bit counted as a CRC reject).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import can
import numpy as np

from fs_ecu.can.codec import FsCodec
from fs_ecu.logs.drive import Drive
from hil.faults import Fault, FaultInjector
from hil.harness import EcuSetup, ReplayOptions, ReplayResult, run_replay
from hil.synthetic import Scenario, Vehicle, simulate_human, speed_profile
from hil.vehicle_side import FsVehicleSide

from .common import CaseResult, ecu_setup
from .oracle import Oracle

__all__ = ["FaultCase", "fault_cases", "run_fault_case", "run_fault_cases"]

F_RADAR_STALE, F_EGO_STALE, F_RADAR_INVALID, F_EGO_INVALID, F_REJECTED = 0x1, 0x2, 0x4, 0x8, 0x10
F_OVERRIDE, F_TX_ERROR = 0x20, 0x100


@dataclass(frozen=True)
class FaultCase:
    name: str
    faults: tuple[Fault, ...]
    expect_bits: int = 0              # ECU_STATUS.FAULT bits that must show for each window
    must_disengage_after: float | None = None   # s after t0 from which ENGAGED must be 0 until t1
    reaction: str = "disengage"       # disengage (from t0) | brake (from t0) | per_event (each changed frame) | none
    note: str = ""


def fault_cases(t_start: float = 20.0, spacing: float = 25.0, quick: bool = False) -> list[FaultCase]:
    """The cases; windows start at t_start and are `spacing` s apart (the drive must be long enough)."""
    def at(i: int) -> float:
        return t_start + i * spacing

    # detection bound: stale after 3 periods, then within 2 command periods (20 Hz)
    radar_bound = 3 * 0.05 + 2 * 0.05 + 0.011
    ego_bound = 3 * 0.02 + 2 * 0.05 + 0.011
    invalid_bound = 0.05 + 2 * 0.05 + 0.011   # the first bad frame (one radar period) + 2 cycles
    dropouts = (0.1, 0.5, 2.0, 10.0) if not quick else (0.1, 2.0)
    cases = [
        FaultCase("radar dropout " + "/".join(f"{d:g}" for d in dropouts) + " s",
                  tuple(Fault("radar_dropout", at(i), at(i) + d) for i, d in enumerate(dropouts)),
                  F_RADAR_STALE | F_REJECTED, radar_bound,
                  note="0.1 s is within the 3-period stale limit, but its 2 lost frames make the next counter jump"),
        FaultCase("ego-speed dropout 1 s", (Fault("ego_dropout", at(0), at(0) + 1.0),), F_EGO_STALE, ego_bound),
        FaultCase("frozen radar counter 2 s", (Fault("frozen_counter", at(0), at(0) + 2.0),),
                  F_REJECTED | F_RADAR_INVALID, invalid_bound),
        FaultCase("repeated radar frames 2 s", (Fault("repeat", at(0), at(0) + 2.0),), F_REJECTED,
                  None, note="each duplicate is a counter repeat: the ECU stays disengaged while they last"),
        FaultCase("replayed old frames 5%, 10 s", (Fault("replay", at(0), at(0) + 10.0, rate=0.05, target="any"),),
                  F_REJECTED, None, reaction="per_event"),
        FaultCase("CRC corruption 2%, 20 s", (Fault("crc", at(0), at(0) + 20.0, rate=0.02, target="any"),),
                  F_REJECTED, None, reaction="per_event"),
        FaultCase("delayed frames +100 ms, 10 s", (Fault("delay", at(0), at(0) + 10.0, delay_s=0.1, target="any"),),
                  F_EGO_STALE, None,
                  note="its onset is a 100 ms silence (ego stale); the constant latency after it is invisible"),
        FaultCase("bursty frames (0.4 s held) x4", tuple(Fault("burst", at(0) + 3.0 * i, at(0) + 3.0 * i + 0.4,
                                                               target="any") for i in range(4)),
                  F_RADAR_STALE | F_EGO_STALE, radar_bound),
        FaultCase("bus.send raising, 10% for 10 s", (Fault("send_error", at(0), at(0) + 10.0, rate=0.1),),
                  F_TX_ERROR, None, reaction="none", note="the ECU keeps control; TX_ERROR latched until sent"),
        FaultCase("bus.send raising, 3 s solid", (Fault("send_error", at(0), at(0) + 3.0),),
                  F_TX_ERROR, None, reaction="none",
                  note="no CRUISE_CMD for 3 s: the plant holds the last command (a gateway timeout is the vehicle's)"),
        FaultCase("lead cut-in to 3 m (1.5 s)", (Fault("cut_in", at(0), at(0) + 1.5, gap_m=3.0, rel_mps=-2.0),),
                  F_OVERRIDE, None, reaction="brake"),
    ]
    return cases[:5] + cases[6:8] + cases[9:] if quick else cases


def _first(t: np.ndarray, mask: np.ndarray, after: float) -> float | None:
    idx = np.flatnonzero(mask & (t >= after - 1e-9))
    return float(t[idx[0]]) if idx.size else None


def _engaged_before(t: np.ndarray, eng: np.ndarray, t0: float) -> bool:
    """Engaged on the tick before t0 (on t0 itself the ECU may already have reacted)."""
    i = int(np.searchsorted(t, t0 - 1e-9)) - 1
    return 0 <= i < t.size and bool(eng[i])


def _windows(case: FaultCase) -> list[tuple[float, float]]:
    return [(f.t0, f.t1) for f in case.faults]


class _OracleTap:
    """Feeds the invariant oracle from the fault bus: frames as delivered to the ECU, frames the ECU sent."""

    def __init__(self, setup: EcuSetup) -> None:
        self.oracle = Oracle(setup.config, setup.table, setup.allow_unverified)
        self.codec = FsCodec(rx=FsVehicleSide.RX, tx=())
        self.cmd_id = self.codec.frame_id("CRUISE_CMD")

    def __call__(self, side: str, msg: can.Message, delivered: bool, t: float) -> None:
        if side == "sensors":
            self.oracle.on_frame(msg, t)
            return
        if msg.arbitration_id == self.cmd_id:
            self.oracle.on_step(t)          # the ECU stepped, whether or not the frame got out
        if not delivered:
            return
        got = self.codec.receive(msg)
        if got is None:
            self.oracle.fail("bad_frame_out", t, f"the ECU sent a frame its peer rejects: {msg}")
        elif got[0] == "CRUISE_CMD":
            self.oracle.on_command(got[1], t)
        else:
            self.oracle.on_status(got[1], t)


def run_fault_case(case: FaultCase, drive: Drive, setup: EcuSetup, *, seed: int = 0) -> tuple[CaseResult, ReplayResult]:
    tap = _OracleTap(setup)
    injector = FaultInjector(case.faults, seed=seed, observer=tap)
    res = run_replay(drive, setup, ReplayOptions(seed=seed, bus_hook=injector.hook), label=case.name)
    tr = res.trace
    t = tr["t"]
    eng = tr["engaged"].astype(int) == 1
    fault = tr["fault"].astype(int)
    v_cmd = tr["v_cmd"].astype(float)
    v = tr["v"].astype(float)
    guard = tr["guard_state"].astype(int)
    gap = tr["gap"].astype(float)
    h = setup.config.criterion.h
    examples: list[str] = []
    violations = 0
    reactions: list[float] = []
    recoveries: list[float] = []
    tolerated = 0
    for (t0, t1) in _windows(case):
        engaged_at_t0 = _engaged_before(t, eng, t0)
        if case.reaction == "disengage" and engaged_at_t0:
            off = _first(t, ~eng, t0)
            if off is not None and off < t1 + 0.3:
                reactions.append(off - t0)
                back = _first(t, eng, max(t1, off))
                if back is not None:
                    recoveries.append(back - t1)
            else:
                tolerated += 1
        elif case.reaction == "brake" and engaged_at_t0:
            brake = _first(t, (v_cmd < 0.5 * v) | (guard == 1), t0)
            if brake is not None:
                reactions.append(brake - t0)
                back = _first(t, (guard != 1) & eng, t1)
                if back is not None:
                    recoveries.append(back - t1)
        if case.must_disengage_after is not None and t1 - t0 > case.must_disengage_after:
            bad = eng & (t >= t0 + case.must_disengage_after) & (t < t1)
            if bad.any():
                violations += int(bad.sum())
                examples.append(f"{case.name}: ENGAGED=1 at t={t[bad][0]:.2f} s, {t[bad][0] - t0:.3f} s into "
                                f"[{t0}, {t1})")
        if case.expect_bits and engaged_at_t0:
            need_window = (t >= t0) & (t < t1 + 1.0)
            seen = int(np.bitwise_or.reduce(fault[need_window])) if need_window.any() else 0
            affected = any(t0 <= te < t1 for te, _ in injector.events)
            if affected and not (seen & case.expect_bits):
                violations += 1
                examples.append(f"{case.name}: no FAULT bit 0x{case.expect_bits:X} on the bus in [{t0}, {t1 + 1})")
    if case.reaction == "per_event":
        # rate faults: each changed frame is an event; did the ECU disengage for it, how fast, for how long?
        for te, _ in injector.events:
            if not _engaged_before(t, eng, te):
                continue
            off = _first(t, ~eng, te)
            if off is not None and off - te <= 0.2:
                reactions.append(off - te)
                back = _first(t, eng, off)
                if back is not None:
                    recoveries.append(back - off)
            else:
                tolerated += 1
    # the per-frame invariants (limits, engaged only on fresh/valid/verified input, faults on the bus)
    o = tap.oracle
    violations += sum(o.violations.values())
    examples += o.examples
    # frame accounting, the injector's changes included
    st = injector.stats
    fr = res.frames
    lost_to_ecu = fr["to_ecu"].get("lost", 0) - st.dropped - st.held + st.extra
    lost_from_ecu = fr["from_ecu"].get("lost", 0)
    if st.corrupted and fr["to_ecu"].get("rejected", {}).get("checksum", 0) != st.corrupted:
        violations += 1
        examples.append(f"{case.name}: {st.corrupted} frames corrupted, "
                        f"{fr['to_ecu'].get('rejected', {}).get('checksum', 0)} rejected for their CRC")
    if fr["from_ecu"].get("rejected_total", 0):
        violations += 1
        examples.append(f"{case.name}: the harness rejected {fr['from_ecu']['rejected']} ECU frames")
    t_first = min(f.t0 for f in case.faults) if injector.events else float(t[0])
    after = (t >= t_first) & np.isfinite(gap)
    collisions = sum(1 for e in res.events if e.get("event") == "collision" and e["t"] >= t_first)
    margin = gap[after] - h * v[after]
    min_margin = float(margin.min()) if margin.size else math.nan
    note_parts = [f"collisions {collisions}", f"min gap-{h:g}*v {min_margin:.2f} m"]
    if recoveries:
        what = "outage" if case.reaction == "per_event" else "recovery"
        note_parts.append(f"{what} median {np.median(recoveries):.2f} s, max {max(recoveries):.2f} s")
    if tolerated:
        what = "frames" if case.reaction == "per_event" else "window(s)"
        note_parts.append(f"{tolerated} {what} tolerated without disengaging")
    if case.note:
        note_parts.append(case.note)
    row = CaseResult(
        case=f"HIL: {case.name}", inputs=len(case.faults), violations=violations,
        reaction_median_s=float(np.median(reactions)) if reactions else None,
        reaction_max_s=float(max(reactions)) if reactions else None,
        lost=int(lost_to_ecu + lost_from_ecu), note="; ".join(note_parts),
        details={"injector": st.as_dict(), "frames": {k: fr[k] for k in ("sent", "received", "rejected", "lost")},
                 "reactions_s": reactions, "recoveries_s": recoveries, "collisions": collisions,
                 "min_criterion_margin_m": min_margin, "wall_s": res.wall_s,
                 "oracle": {"cycles": o.cycles, "engaged_cycles": o.engaged_cycles, "rejected": o.rejected,
                            "violations": dict(o.violations)}},
        examples=examples,
    )
    return row, res


def following_drive(duration: float) -> Drive:
    """Car following at 15..22 m/s (the lead swings slowly, period 40 s): the ECU is engaged when a fault hits."""
    pts = [(float(k), 18.5 + 3.5 * math.sin(2 * math.pi * k / 40.0)) for k in range(0, int(duration) + 2, 2)]
    sc = Scenario("following", duration, (Vehicle(speed_profile(pts), 0.0, 35.0),), 18.5,
                  description="steady car following, lead speed 15..22 m/s")
    return simulate_human(sc)


def run_fault_cases(*, quick: bool = False, seed: int = 0, progress: Callable[[str], None] | None = None,
                    ecu: tuple | None = None) -> list[CaseResult]:
    """Every case on a car-following drive (45 s quick, 160 s full), plus the fault-free baseline.

    `ecu`: (config, table, note) as :func:`~.common.ecu_setup` returns it (default: that call).
    """
    config, table, note = ecu or ecu_setup()
    setup = EcuSetup(config, table, False, note)
    drive = following_drive(45.0 if quick else 160.0)
    rows = []
    base, res = run_fault_case(FaultCase("no fault (baseline)", (Fault("delay", 1e6, 1e6 + 1, delay_s=0.0),),
                                         reaction="none"), drive, setup, seed=seed)
    rows.append(base)
    start, spacing = (10.0, 0.0) if quick else (20.0, 30.0)
    for case in fault_cases(start, spacing or 12.0, quick=quick):
        if progress is not None:
            progress(case.name)
        rows.append(run_fault_case(case, drive, setup, seed=seed)[0])
    return rows
