"""Frame fuzzing of the running ECU on python-can's virtual bus, invariants after every service.

A seeded generator (``random.Random``: fast, and the same seed gives the same
frames) writes frames onto the bus the ECU listens on, the ECU
(:class:`fs_ecu.ecu.node.EcuNode`, logging to a python-can ``.log`` file) is
serviced on a simulated clock, and :class:`~.oracle.Oracle` checks every
frame it sends. Frame classes:

* valid EGO_SPEED / RADAR_LEAD frames (a random walk with jumps, lead lost and
  found, values at and off the table grid), so the ECU engages often;
* random IDs (standard and extended), DLCs 0..8 and payloads;
* our IDs with random DLC and payload;
* valid frames with 1..3 bits flipped;
* CRC-correct frames with out-of-range signals (and at the range limits);
* counter games: repeats, jumps, frozen runs, resets;
* frame-type games: remote, extended, CAN FD and error frames on our IDs,
  and classic frames with more than 8 data bytes;

in calm and storm phases, singly or in bursts, with random gaps between
services (10 ms typical, up to 3 s: stale inputs and re-sync). After the run
the log is read back with python-can and compared with what went over the bus.
"""

from __future__ import annotations

import random
import tempfile
import time
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import can

from fs_ecu.ecu.node import EcuNode
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.table import SafetyTable
from hil.vehicle_side import BusPair, FsVehicleSide

from .common import CaseResult
from .oracle import EGO_ID, RADAR_ID, Oracle, crc8_j1850

__all__ = ["FrameGenerator", "run_fuzz", "FuzzStats"]


def _frame_key(msg: can.Message) -> bytes:
    """What must survive the log: ID, flags and data."""
    if msg.is_error_frame:  # the .log format keeps an error frame's class, not an ID or data of ours
        return b"error"
    flags = (msg.is_extended_id, msg.is_remote_frame, msg.is_fd)
    return repr((msg.arbitration_id, flags, bytes(msg.data) if not msg.is_remote_frame else b"")).encode()


class FrameGenerator:
    """Seeded stream of (frames, dt) groups for the ECU's receive path."""

    CLEAN = (("ego", 600), ("radar", 300), ("special", 20), ("random_any", 20), ("random_ours", 2), ("bitflip", 2),
             ("range", 2), ("counter", 2), ("ftype", 1), ("oversize", 1))
    CALM = (("ego", 45), ("radar", 25), ("special", 6), ("random_any", 4), ("random_ours", 4), ("bitflip", 4),
            ("range", 3), ("counter", 5), ("ftype", 2), ("oversize", 2))
    STORM = (("ego", 18), ("radar", 12), ("special", 6), ("random_any", 14), ("random_ours", 12), ("bitflip", 12),
             ("range", 8), ("counter", 10), ("ftype", 5), ("oversize", 3))

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.counter = {EGO_ID: 0, RADAR_ID: 0}
        self.ego = 15.0
        self.gap, self.rel, self.valid = 30.0, 0.0, 1
        self.phase_left = 0.0
        self.frozen: dict[int, int] = {}
        self.classes: Counter = Counter()
        self._pick = {}
        self.phase = "clean"
        for name, table in (("clean", self.CLEAN), ("calm", self.CALM), ("storm", self.STORM)):
            names = [n for n, _ in table]
            weights = [w for _, w in table]
            self._pick[name] = (names, weights)

    # ------------------------------------------------------- frame builders
    def _payload(self, fid: int, counter: int | None = None) -> bytearray:
        d = bytearray(8)
        if fid == EGO_ID:
            raw = int(round(self.ego * 100))
            d[0], d[1] = raw & 0xFF, raw >> 8
        else:
            g = int(round(self.gap * 100)) if self.valid else 0
            r = int(round(self.rel * 100)) if self.valid else 0
            d[0], d[1] = g & 0xFF, g >> 8
            d[2], d[3] = r & 0xFF, (r >> 8) & 0xFF
            d[4] = self.valid & 1
        if counter is None:
            frozen = self.frozen.get(fid)
            if frozen is not None:           # (value, frames left)
                counter = frozen[0]
                self.frozen[fid] = (frozen[0], frozen[1] - 1)
                if frozen[1] <= 1:
                    del self.frozen[fid]
            else:
                counter = self.counter[fid]
                self.counter[fid] = (counter + 1) & 0x0F
        d[6] = counter & 0x0F
        d[7] = crc8_j1850(fid, d[:7])
        return d

    def _walk(self) -> None:
        rng = self.rng
        self.ego = min(max(self.ego + 0.01 * (15.0 - self.ego) + rng.gauss(0.0, 0.15), 0.0), 45.0)
        if rng.random() < 0.0005:
            self.ego = rng.uniform(0.0, 70.0)
        if rng.random() < 0.01:
            self.valid = 1 - self.valid if rng.random() < 0.5 else 1
        # mean-reverting towards a 5..60 m gap, so most states are on the table's grid
        self.rel = min(max(0.98 * self.rel + 0.002 * (30.0 - self.gap) + rng.gauss(0.0, 0.1), -35.0), 35.0)
        self.gap = min(max(self.gap + self.rel * 0.02 + rng.gauss(0.0, 0.05), 0.0), 299.0)
        if rng.random() < 0.0005:
            self.gap, self.rel = rng.uniform(0.0, 300.0), rng.uniform(-50.0, 50.0)
        if self.gap < 3.0 and self.rel < 0:
            self.rel = -self.rel

    def _std(self, fid: int, data: bytes | bytearray, **kw: object) -> can.Message:
        return can.Message(arbitration_id=fid, data=data, is_extended_id=False, check=False, **kw)

    def frame(self) -> can.Message:
        rng = self.rng
        names, weights = self._pick[self.phase]
        kind = rng.choices(names, weights)[0]
        self.classes[kind] += 1
        ours = EGO_ID if rng.random() < 0.55 else RADAR_ID
        if kind in ("ego", "radar"):
            self._walk()
            return self._std(EGO_ID if kind == "ego" else RADAR_ID, self._payload(EGO_ID if kind == "ego" else RADAR_ID))
        if kind == "special":   # one frame at a limit or off the grid; the walk goes on where it was
            saved = (self.ego, self.gap, self.rel, self.valid)
            if ours == EGO_ID:
                self.ego = rng.choice((0.0, 0.01, 69.99, 70.0, 40.0, 40.01, rng.uniform(0, 70)))
            else:
                self.gap = rng.choice((0.0, 0.01, 2.0, 4.5, 150.0, 150.01, 299.99, 300.0, rng.uniform(0, 300)))
                self.rel = rng.choice((-50.0, -30.0, -30.01, 0.0, 30.0, 30.01, 50.0, rng.uniform(-50, 50)))
                self.valid = rng.choice((0, 1, 1))
            msg = self._std(ours, self._payload(ours))
            self.ego, self.gap, self.rel, self.valid = saved
            return msg
        if kind == "random_any":
            if rng.random() < 0.2:
                return can.Message(arbitration_id=rng.getrandbits(29), is_extended_id=True, check=False,
                                   data=rng.randbytes(rng.randint(0, 8)))
            return self._std(rng.getrandbits(11), rng.randbytes(rng.randint(0, 8)))
        if kind == "random_ours":
            n = rng.choice((0, 1, 4, 7, 8, 8, 8, 8))
            return self._std(ours, rng.randbytes(n))
        if kind == "bitflip":
            d = self._payload(ours)
            for _ in range(rng.choice((1, 1, 2, 3))):
                bit = rng.randrange(64)
                d[bit // 8] ^= 1 << (bit % 8)
            return self._std(ours, d)
        if kind == "range":
            d = self._payload(ours)
            if ours == EGO_ID:
                raw = rng.choice((7001, 7000, 0xFFFF, rng.randint(7001, 0xFFFF)))
                d[0], d[1] = raw & 0xFF, raw >> 8
            else:
                which = rng.random()
                if which < 0.5:
                    raw = rng.choice((30001, 30000, 0xFFFF, rng.randint(30001, 0xFFFF)))
                    d[0], d[1] = raw & 0xFF, raw >> 8
                else:
                    raw = rng.choice((5001, -5001, 5000, -5000, 0x7FFF, -0x8000, rng.randint(5001, 0x7FFF)))
                    raw &= 0xFFFF
                    d[2], d[3] = raw & 0xFF, raw >> 8
                d[4] = (d[4] & ~1) | rng.getrandbits(1)
                d[5] = rng.getrandbits(8) if rng.random() < 0.3 else 0   # unused bits: must not matter
            d[7] = crc8_j1850(ours, d[:7])
            return self._std(ours, d)
        if kind == "counter":
            game = rng.random()
            if game < 0.35:      # repeat the last counter
                c = (self.counter[ours] - 1) & 0x0F
            elif game < 0.65:    # jump
                c = (self.counter[ours] + rng.randint(1, 15)) & 0x0F
                self.counter[ours] = (c + 1) & 0x0F if rng.random() < 0.5 else self.counter[ours]
            elif game < 0.85:    # the sender's counter freezes for a while
                self.frozen[ours] = (self.counter[ours], rng.randint(2, 60))
                c = None
            else:                # the sender restarts at 0
                self.counter[ours] = 0
                c = None
            return self._std(ours, self._payload(ours, c))
        if kind == "ftype":
            d = self._payload(ours)
            t = rng.randrange(4)
            if t == 0:
                return can.Message(arbitration_id=ours, is_extended_id=True, data=d, check=False)
            if t == 1:
                return can.Message(arbitration_id=ours, is_extended_id=False, is_remote_frame=True, dlc=8, check=False)
            if t == 2:
                return can.Message(arbitration_id=ours, is_extended_id=False, is_fd=True, data=d, check=False)
            return can.Message(arbitration_id=ours, is_extended_id=False, is_error_frame=True, data=d, check=False)
        # oversize: classic frame with 9..64 data bytes (exotic interfaces), or FD with 12..64
        n = rng.choice((9, 12, 16, 64))
        return can.Message(arbitration_id=ours, is_extended_id=False, is_fd=rng.random() < 0.5,
                           data=self._payload(ours) + rng.randbytes(n - 8), check=False)

    def group(self) -> tuple[list[can.Message], float]:
        """Frames delivered together, and the simulated time until the next group."""
        rng = self.rng
        u = rng.random()
        n = 1 if u < 0.8 else (rng.randint(2, 4) if u < 0.97 else rng.randint(5, 40))
        frames = [self.frame() for _ in range(n)]
        u = rng.random()
        if self.phase == "clean":   # a healthy bus: frames every few ms, the ECU should engage
            dt = rng.uniform(0.0, 0.012) if u < 0.97 else rng.uniform(0.012, 0.04)
        elif u < 0.75:
            dt = rng.uniform(0.0, 0.012)
        elif u < 0.95:
            dt = rng.uniform(0.012, 0.06)
        elif u < 0.998:
            dt = rng.uniform(0.06, 0.3)
        else:
            dt = rng.uniform(0.3, 3.0)
        self.phase_left -= dt
        if self.phase_left <= 0.0:
            u = rng.random()
            self.phase = "clean" if u < 0.45 else ("calm" if u < 0.75 else "storm")
            self.phase_left = rng.uniform(0.5, 6.0)
        return frames, dt


@dataclass
class FuzzStats:
    frames: int = 0
    services: int = 0
    cmd_frames: int = 0
    status_frames: int = 0
    engaged_frames: int = 0
    crashes: int = 0
    log_rx: int = 0
    log_tx: int = 0
    lost: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0
    classes: Counter = field(default_factory=Counter)
    rejected: dict = field(default_factory=dict)


def run_fuzz(n_frames: int, seed: int, config: EcuConfig, table: SafetyTable | None, *,
             allow_unverified: bool = False, label: str = "fuzz",
             progress: Callable[[int, int], None] | None = None, log_dir: str | None = None) -> CaseResult:
    """Fuzz `n_frames` frames into an EcuNode; one report row."""
    gen = FrameGenerator(seed)
    oracle = Oracle(config, table, allow_unverified)
    buses = BusPair.open(prefix="fuzz")
    tmp = tempfile.TemporaryDirectory(dir=log_dir)
    log_path = Path(tmp.name) / "fuzz.log"
    log = can.Logger(str(log_path))
    node = EcuNode(buses.ecu, config, table, allow_unverified=allow_unverified, log=log, interface=FsEcuInterface(config))
    peer = FsVehicleSide(buses.car)
    st = FuzzStats()
    rx_hash = tx_hash = 0
    t = 0.0
    wall0 = time.perf_counter()
    next_progress = 0
    try:
        while st.frames < n_frames:
            frames, dt = gen.group()
            for msg in frames:
                peer.send_raw(msg)
                oracle.on_frame(msg, t)
                rx_hash = zlib.crc32(_frame_key(msg), rx_hash)
            st.frames += len(frames)
            try:
                node.service(t)
            except Exception as exc:  # an invariant: nothing may escape the ECU
                st.crashes += 1
                oracle.fail("crash", t, f"{type(exc).__name__}: {exc}")
            st.services += 1
            while (frame := peer.recv_frame()) is not None:
                out, got = frame
                tx_hash = zlib.crc32(_frame_key(out), tx_hash)
                if got is None:
                    oracle.fail("bad_frame_out", t, f"the ECU sent a frame its peer rejects: {out}")
                    continue
                name, sig = got
                if name == "CRUISE_CMD":   # sent right after each command cycle of the node
                    oracle.on_step(t)
                    st.cmd_frames += 1
                    st.engaged_frames += int(sig["ENGAGED"])
                    oracle.on_command(sig, t)
                else:
                    st.status_frames += 1
                    oracle.on_status(sig, t, node.stats)
            if node.stats.encode_errors:
                oracle.fail("encode_error", t, f"{node.stats.encode_errors} frames could not be encoded")
                node.stats.encode_errors = 0
            t += dt
            if progress is not None and st.frames >= next_progress:
                progress(st.frames, n_frames)
                next_progress += max(1, n_frames // 20)
        node.shutdown(t)
        while (frame := peer.recv_frame()) is not None:
            out = frame[0]
            tx_hash = zlib.crc32(_frame_key(out), tx_hash)
            st.cmd_frames += out.arbitration_id == peer.cmd_id
            st.status_frames += out.arbitration_id == peer.status_id
    finally:
        node.shutdown(t)
        buses.shutdown()
    st.wall_s = time.perf_counter() - wall0
    st.sim_s = t
    # the log, read back: every frame in, every frame out, in order
    log_rx_hash = log_tx_hash = 0
    try:
        for m in can.LogReader(str(log_path)):
            if m.is_rx:
                st.log_rx += 1
                log_rx_hash = zlib.crc32(_frame_key(m), log_rx_hash)
            else:
                st.log_tx += 1
                log_tx_hash = zlib.crc32(_frame_key(m), log_tx_hash)
    except Exception as exc:
        oracle.fail("log_unreadable", t, f"{type(exc).__name__}: {exc}")
    tmp.cleanup()
    out_frames = st.cmd_frames + st.status_frames
    st.lost = abs(st.frames - st.log_rx) + abs(out_frames - st.log_tx)
    if st.lost:
        oracle.fail("log_lost", t, f"log has {st.log_rx}/{st.frames} rx and {st.log_tx}/{out_frames} tx frames")
    elif log_rx_hash != rx_hash or log_tx_hash != tx_hash:
        oracle.fail("log_mismatch", t, "the log's frames differ from those on the bus")
    codec = node.codec.stats
    lost_codec = st.frames - sum(codec.accepted.values()) - sum(codec.rejected.values())
    if lost_codec:
        oracle.fail("codec_lost", t, f"{lost_codec} frames neither accepted nor rejected by the ECU codec")
    if codec.rejected_total != oracle.rejected:
        oracle.fail("fault_hidden", t, f"ECU counted {codec.rejected_total} rejected frames on its IDs, "
                                       f"the oracle {oracle.rejected}")
    st.classes = gen.classes
    st.rejected = {r.value: n for r, n in codec.rejected.items()}
    violations = sum(oracle.violations.values())
    return CaseResult(
        case=label, inputs=st.frames, violations=violations, lost=st.lost + abs(lost_codec),
        note=(f"{st.cmd_frames} commands, {st.engaged_frames / max(st.cmd_frames, 1):.0%} engaged; "
              f"{oracle.rejected} frames rejected; {st.sim_s:.0f} s simulated; "
              f"{st.frames / max(st.wall_s, 1e-9):,.0f} frames/s"),
        details={"stats": {k: v for k, v in st.__dict__.items() if k not in ("classes", "rejected")},
                 "classes": dict(st.classes), "rejected": st.rejected,
                 "violations": dict(oracle.violations), "good_cycles": oracle.good_cycles,
                 "oracle_cycles": oracle.cycles},
        examples=list(oracle.examples),
    )
