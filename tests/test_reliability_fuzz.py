"""Frame fuzzing of the ECU (the deterministic CI run of benchmarks/reliability) and its oracle."""

from __future__ import annotations

import random

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reliability_helpers  # noqa: F401  (puts benchmarks/ on sys.path)
from benchmarks.reliability.common import ecu_setup, stand_in_table
from benchmarks.reliability.fuzz import FrameGenerator, run_fuzz
from benchmarks.reliability.oracle import EGO_ID, RADAR_ID, Oracle, crc8_j1850
from fs_ecu.can.codec import FsCodec
from fs_ecu.model.config import load_config
from fs_ecu.can.crc import frame_crc
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface

from ecu_helpers import SignalBench

CONFIG, TABLE, _ = ecu_setup()


def test_fuzz_20000_frames_no_invariant_violation() -> None:
    row = run_fuzz(20_000, 7, CONFIG, TABLE)
    assert row.examples == [] and row.violations == 0
    assert row.lost == 0
    stats = row.details["stats"]
    assert stats["crashes"] == 0
    assert stats["log_rx"] == stats["frames"] and stats["log_tx"] == stats["cmd_frames"] + stats["status_frames"]
    # the run exercised both sides: long engaged stretches and thousands of rejected frames of every kind
    assert stats["engaged_frames"] > 0.1 * stats["cmd_frames"]
    assert set(row.details["rejected"]) >= {"checksum", "counter", "dlc", "range", "frame_type", "unknown_id"}
    assert set(row.details["classes"]) == {"ego", "radar", "special", "random_any", "random_ours", "bitflip",
                                           "range", "counter", "ftype", "oversize"}


def test_fuzz_is_deterministic() -> None:
    a = run_fuzz(2_000, 3, CONFIG, TABLE)
    b = run_fuzz(2_000, 3, CONFIG, TABLE)
    keys = ("frames", "cmd_frames", "status_frames", "engaged_frames")
    assert [a.details["stats"][k] for k in keys] == [b.details["stats"][k] for k in keys]
    assert a.details["rejected"] == b.details["rejected"]


def test_fuzz_without_table_never_engages() -> None:
    row = run_fuzz(4_000, 11, CONFIG, None, allow_unverified=False)
    assert row.violations == 0, row.examples
    assert row.details["stats"]["engaged_frames"] == 0
    # ...and with --allow-unverified it does engage on the same kind of traffic
    row = run_fuzz(4_000, 11, CONFIG, None, allow_unverified=True)
    assert row.violations == 0, row.examples
    assert row.details["stats"]["engaged_frames"] > 0


def test_no_table_and_no_lead_does_not_engage() -> None:
    """Regression: NO_LEAD used to count as a good cycle without a table or --allow-unverified."""
    core = SignalBench.make(load_config("paper"), None, allow_unverified=False)
    for k in range(30):
        t = k * 0.05
        core.feed("EGO_SPEED", {"SPEED": 10.0}, t)
        core.feed("RADAR_LEAD", {"LEAD_GAP": 0.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 0}, t)
        out = core.step(t)
        assert out.command["ENGAGED"] == 0
    assert out.status["FAULT"] & 0x80  # NO_TABLE visible


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_fuzz_hypothesis_seeds(seed: int) -> None:
    row = run_fuzz(300, seed, CONFIG, TABLE)
    assert row.violations == 0, row.examples
    assert row.lost == 0


def test_oracle_crc_is_the_protocol_crc() -> None:
    rng = random.Random(0)
    for _ in range(500):
        fid = rng.getrandbits(11)
        payload = rng.randbytes(7)
        assert crc8_j1850(fid, payload) == frame_crc(fid, payload)


def _frame(fid: int, payload: bytes) -> can.Message:
    d = bytearray(payload[:7])
    d.append(crc8_j1850(fid, d))
    return can.Message(arbitration_id=fid, data=d, is_extended_id=False)


def test_oracle_flags_what_it_must() -> None:
    """The checker can fail: engaged on stale input, a hidden rejected frame, a command above r."""
    cfg = load_config("paper")
    o = Oracle(cfg, stand_in_table(cfg), False)
    ego = bytes([0xE8, 0x03, 0, 0, 0, 0, 0])          # 10 m/s, counter 0
    radar = bytes([0xB8, 0x0B, 0, 0, 1, 0, 0])        # 30 m, valid, counter 0
    assert o.on_frame(_frame(EGO_ID, ego), 0.0) is True
    assert o.on_frame(_frame(RADAR_ID, radar), 0.0) is True
    assert o.on_frame(_frame(RADAR_ID, radar), 0.01) is False      # counter repeat
    o.on_step(0.05)
    o.on_command({"SPEED_CMD": 5.0, "ENGAGED": 1, "REGION": 3, "GUARD_STATE": 0}, 0.05)
    assert o.violations["engaged_bad_input"] == 1
    o.on_status({"STATE": 2, "FAULT": 0, "GUARD_VALUE": 0.0, "TABLE_ID": 0}, 0.05)
    assert o.violations["fault_hidden"] == 1                      # RADAR_INVALID / FRAME_REJECTED missing
    o.on_command({"SPEED_CMD": 31.0, "ENGAGED": 0, "REGION": 3, "GUARD_STATE": 0}, 0.1)
    assert o.violations["limits"] >= 1
    assert o.on_frame(can.Message(arbitration_id=0x123, data=b"\x01"), 0.1) is None   # not ours


def test_generator_covers_every_class() -> None:
    gen = FrameGenerator(5)
    for _ in range(3000):
        gen.group()
    assert len(gen.classes) == 10 and min(gen.classes.values()) > 5


def test_a_fault_between_two_ecu_status_frames_is_still_reported() -> None:
    """Regression: a stale cycle that cleared before the next ECU_STATUS (10 Hz) never showed in FAULT."""
    import uuid

    from fs_ecu.ecu.node import EcuNode

    cfg = load_config("paper")
    ch = f"transient-{uuid.uuid4().hex}"
    ecu_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    car_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    node = EcuNode(ecu_bus, cfg, None, allow_unverified=True, interface=FsEcuInterface(cfg))
    sender = FsCodec(rx=(), tx=("EGO_SPEED", "RADAR_LEAD"))
    peer = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
    status: list[tuple[int, dict]] = []
    try:
        for k in range(131):                      # 10 ms ticks to t = 1.30 s
            if k % 2 == 0 and not 110 <= k <= 118:  # ego silent 1.10..1.18 s: stale only at the 1.15 s cycle
                car_bus.send(sender.encode("EGO_SPEED", {"SPEED": 10.0}))
            if k % 5 == 0:
                car_bus.send(sender.encode("RADAR_LEAD", {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}))
            node.service(k * 0.01)
            while (m := car_bus.recv(timeout=0)) is not None:
                got = peer.receive(m)
                if got is not None and got[0] == "ECU_STATUS":
                    status.append((k, got[1]))
    finally:
        node.shutdown(1.31)
        ecu_bus.shutdown()
        car_bus.shutdown()
    by_tick = dict(status)
    assert not int(by_tick[110]["FAULT"]) & 0x2           # at 1.10 s the ego frame of 1.08 s is fresh
    assert int(by_tick[120]["FAULT"]) & 0x2               # the stale cycle at 1.15 s is reported at 1.20 s
    assert not int(by_tick[130]["FAULT"]) & 0x2           # and cleared afterwards
