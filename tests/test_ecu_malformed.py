"""Hypothesis over malformed frames: no crash, SPEED_CMD in [0, r], never ENGAGED=1 from invalid inputs."""

from __future__ import annotations

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fs_ecu.can.codec import FsCodec, Reject
from fs_ecu.can.crc import frame_crc

from ecu_helpers import DT, Harness, config_with

RX_IDS = (0x0C0, 0x0D0)
CFG = config_with()
R = CFG.controller.r

_good = FsCodec(tx=("EGO_SPEED", "RADAR_LEAD"))


def _valid(fid: int, counter: int) -> bytearray:
    if fid == 0x0C0:
        return _good.encode_data("EGO_SPEED", {"SPEED": 12.0}, counter)
    return _good.encode_data("RADAR_LEAD", {"LEAD_GAP": 25.0, "LEAD_REL_SPEED": -1.0, "LEAD_VALID": 1}, counter)


def _bad_crc(data: bytes | bytearray, fid: int) -> bytearray:
    d = bytearray(data)
    if len(d) == 8 and d[-1] == frame_crc(fid, d[:-1]):
        d[-1] ^= 0xA5
    return d


# One garbage frame: every variant is guaranteed to be rejected by the ECU's codec.
garbage = st.one_of(
    # wrong DLC, otherwise a correctly protected frame
    st.tuples(st.sampled_from(RX_IDS), st.integers(0, 15), st.sampled_from([0, 1, 3, 7])).map(
        lambda t: can.Message(arbitration_id=t[0], data=_valid(t[0], t[1])[: t[2]], is_extended_id=False)),
    # bad CRC on random or near-valid bytes
    st.tuples(st.sampled_from(RX_IDS), st.binary(min_size=8, max_size=8)).map(
        lambda t: can.Message(arbitration_id=t[0], data=_bad_crc(t[1], t[0]), is_extended_id=False)),
    st.tuples(st.sampled_from(RX_IDS), st.integers(0, 15)).map(
        lambda t: can.Message(arbitration_id=t[0], data=_bad_crc(_valid(t[0], t[1]), t[0]), is_extended_id=False)),
    # random bytes (any length) on random standard IDs other than ours
    st.tuples(st.integers(0, 0x7FF).filter(lambda i: i not in RX_IDS), st.binary(max_size=8)).map(
        lambda t: can.Message(arbitration_id=t[0], data=t[1], is_extended_id=False)),
    # our IDs as extended / remote frames
    st.tuples(st.sampled_from(RX_IDS), st.integers(0, 15)).map(
        lambda t: can.Message(arbitration_id=t[0], data=_valid(t[0], t[1]), is_extended_id=True)),
    st.sampled_from(RX_IDS).map(lambda i: can.Message(arbitration_id=i, is_remote_frame=True, dlc=8,
                                                      is_extended_id=False)),
    # correctly protected but out of range (SPEED 655.35 m/s, LEAD_GAP 655.35 m)
    st.sampled_from(RX_IDS).map(lambda i: _out_of_range(i)),
)


def _out_of_range(fid: int) -> can.Message:
    d = bytearray(8)
    d[0] = d[1] = 0xFF
    d[7] = frame_crc(fid, d[:-1])
    return can.Message(arbitration_id=fid, data=d, is_extended_id=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 4), garbage), min_size=1, max_size=120))
def test_garbage_only_never_engages(frames) -> None:
    with Harness(CFG) as h:
        ours = 0
        for k, (gap_ticks, msg) in enumerate(frames):
            h.send_raw(msg)
            if msg.arbitration_id in RX_IDS:
                ours += 1
            for _ in range(gap_ticks):
                h.service(h.k * DT)
                h.k += 1
        h.service(h.k * DT)
        assert h.commands
        for _, s in h.commands:
            assert s["ENGAGED"] == 0
            assert 0.0 <= s["SPEED_CMD"] <= R
        stats = h.node.codec.stats
        # every frame counted by reason; nothing accepted
        assert not stats.accepted
        assert stats.rejected_total == ours
        assert stats.rejected[Reject.UNKNOWN_ID] == len(frames) - ours


# A valid 50 Hz / 20 Hz stream with faults injected in place of, or right after, genuine frames.
fault = st.sampled_from(["none"] * 6 + ["replay", "bad_crc", "short", "garbage_id", "drop"])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(fault, min_size=60, max_size=250), st.floats(5.0, 60.0), st.floats(-10.0, 5.0),
       st.floats(0.0, 30.0))
def test_faults_in_valid_stream_never_engage_on_invalid_input(plan, gap, rel, ego) -> None:
    gap, rel, ego = round(gap, 2), round(rel, 2), round(ego, 2)
    cfg = CFG
    stale = {0x0C0: cfg.ecu.stale_periods * cfg.ecu.ego_period_s,
             0x0D0: cfg.ecu.stale_periods * cfg.ecu.radar_period_s}
    with Harness(cfg) as h:
        last_good = {0x0C0: None, 0x0D0: None}   # time of the last frame the ECU must accept
        latest_bad = {0x0C0: False, 0x0D0: False}  # the newest frame on the ID is a rejected one
        dropped = {0x0C0: 0, 0x0D0: 0}          # genuine frames dropped since the last one sent
        for k, f in enumerate(plan):
            t = k * DT
            for fid, every in ((0x0C0, 2), (0x0D0, 5)):
                if k % every:
                    continue
                msg = h.send_ego(ego) if fid == 0x0C0 else None
                if fid == 0x0D0:
                    msg = h.car.encode("RADAR_LEAD", {"LEAD_GAP": gap, "LEAD_REL_SPEED": rel, "LEAD_VALID": 1})
                    if f != "drop":
                        h.send_raw(msg)
                fresh = last_good[fid] is not None and t - last_good[fid] <= stale[fid] + 1e-9
                if fid == 0x0D0 and f == "drop":
                    dropped[fid] += 1
                    continue
                # the genuine frame: accepted unless its counter jumped by more than max_delta_counter
                # over dropped ones (and the ECU did not re-sync because the input had gone stale)
                if dropped[fid] + 1 > cfg.ecu.max_delta_counter and fresh:
                    latest_bad[fid] = True
                else:
                    last_good[fid], latest_bad[fid] = t, False
                dropped[fid] = 0
                if f == "replay":
                    h.send_raw(msg)
                    latest_bad[fid] = True
                elif f == "bad_crc":
                    h.send_raw(can.Message(arbitration_id=fid, data=_bad_crc(msg.data, fid), is_extended_id=False))
                    latest_bad[fid] = True
                elif f == "short":
                    h.send_raw(can.Message(arbitration_id=fid, data=msg.data[:5], is_extended_id=False))
                    latest_bad[fid] = True
                elif f == "garbage_id":
                    h.send_raw(can.Message(arbitration_id=0x123, data=b"\xff" * 8, is_extended_id=False))
            n = len(h.commands)
            h.service(t)
            h.k = k + 1
            if len(h.commands) > n:
                s = h.commands[-1][1]
                assert 0.0 <= s["SPEED_CMD"] <= R
                if s["ENGAGED"]:
                    for fid in (0x0C0, 0x0D0):
                        assert not latest_bad[fid], f"engaged on an invalid {fid:#x} at t={t}"
                        assert last_good[fid] is not None and t - last_good[fid] <= stale[fid] + 1e-9
