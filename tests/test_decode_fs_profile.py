"""fs_ecu profile: logs written with the real codec and python-can writers, corrupted frames
counted by reason, values against the truth and against FsCodec's per-frame receive path."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from fs_ecu.can.codec import FsCodec, Reject
from fs_ecu.logs.decode import decode_log, load_series
from fs_ecu.logs.decode.profiles import FsEcuProfile, fs_crc_vectorized
from fs_ecu.can.crc import frame_crc

from decode_helpers import ego_speed, fs_drive, lead_gap, lead_rel, write_log


@pytest.fixture(scope="module")
def drive():
    return fs_drive()


@pytest.fixture(scope="module")
def candump(drive, tmp_path_factory):
    return write_log(drive.messages, tmp_path_factory.mktemp("fs") / "drive.log")


def test_vectorized_crc_matches_frame_crc():
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, (500, 8), dtype=np.uint8)
    for fid in (0x0C0, 0x0D0, 0x7FF, 0x001):
        want = [frame_crc(fid, bytes(row[:7])) for row in data]
        assert fs_crc_vectorized(fid, data).tolist() == want


def test_rejected_frames_counted_by_reason(drive, candump):
    res = decode_log(candump, profile="fs_ecu")
    inj = drive.injected
    assert all(n > 0 for n in inj.values()), inj
    assert res.meta["rejected"] == {k: v for k, v in inj.items() if v}
    assert res.meta["rejected_total"] == sum(inj.values())
    # the same frames through the ECU's own per-frame codec give the same verdicts
    codec = FsCodec()
    for m in drive.messages:
        codec.receive(m)
    want = {r.value: n for r, n in codec.stats.rejected.items() if r is not Reject.UNKNOWN_ID}
    assert res.meta["rejected"] == want
    assert res.meta["accepted"] == dict(codec.stats.accepted)
    # per-row counts add up to the frames rejected inside the grid's span
    assert 0 < res.series["n_rejected"].sum() <= res.meta["rejected_total"]


def test_values_follow_the_truth(candump):
    s = decode_log(candump, profile="fs_ecu").series
    t = s["t"] - 1000.0
    ok = s["ego_valid"] == 1
    assert ok.mean() > 0.99
    # sample-and-hold of a 50 Hz signal: off by at most one ego period of change (+ 0.01 quantisation)
    assert np.max(np.abs(s["ego_speed"][ok] - ego_speed_vec(t[ok]))) < 0.6 * 0.02 + 0.011
    lead = s["lead_valid"] == 1
    assert not lead[(t > 8.2) & (t < 9.0)].any()          # LEAD_VALID = 0 there
    assert lead[(t > 0.2) & ((t < 8.0) | (t > 9.1))].all()
    assert np.max(np.abs(s["gap"][lead] - lead_gap_vec(t[lead] - 0.003))) < 0.06 * 1.0 + 0.011
    assert np.max(np.abs(s["rel_speed"][lead] - lead_rel_vec(t[lead] - 0.003))) < 0.02
    assert set(np.unique(s["lead_source"][lead])) == {0}
    assert np.isnan(s["gap"][~lead]).all()


def ego_speed_vec(t):
    return np.array([ego_speed(x) for x in t])


def lead_gap_vec(t):
    return np.array([lead_gap(x) for x in t])


def lead_rel_vec(t):
    return np.array([lead_rel(x) for x in t])


def test_chunking_does_not_change_the_result(candump):
    """Tiny blocks (many chunk boundaries, counters and holds across them) = one block."""
    a = decode_log(candump, profile="fs_ecu")
    b = decode_log(candump, profile="fs_ecu", block_bytes=997)
    assert a.meta["rejected"] == b.meta["rejected"] and a.meta["rows"] == b.meta["rows"]
    for c in a.series:
        np.testing.assert_array_equal(a.series[c], b.series[c], err_msg=c)


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".csv", ".trc", ".log.gz", ".asc.gz"])
def test_every_python_can_format(drive, candump, tmp_path, suffix):
    ref = decode_log(candump, profile="fs_ecu")
    path = write_log(drive.messages, tmp_path / f"drive{suffix}")
    res = decode_log(path, profile="fs_ecu")
    assert res.meta["rejected"] == ref.meta["rejected"], suffix
    assert res.meta["accepted"] == ref.meta["accepted"], suffix
    # formats store time differently (ASC: relative to the start, 4-6 decimals): compare by row
    n = min(len(ref.series["t"]), len(res.series["t"]))
    assert abs(len(ref.series["t"]) - len(res.series["t"])) <= 1
    for c in ("ego_speed", "gap", "rel_speed"):
        x, y = ref.series[c][5:n - 5], res.series[c][5:n - 5]
        both = np.isfinite(x) & np.isfinite(y)
        assert both.mean() > 0.9
        assert np.max(np.abs(x[both] - y[both])) < 0.05, (suffix, c)


@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_writers_round_trip(candump, tmp_path, fmt):
    res = decode_log(candump, tmp_path / f"out.{fmt}", profile="fs_ecu", keep=True)
    cols, meta = load_series(res.output)
    assert meta["rejected"] == res.meta["rejected"]
    assert (tmp_path / f"out.{fmt}.json").is_file()
    for c, v in res.series.items():
        if c == "t":
            np.testing.assert_allclose(cols[c], v, atol=1e-6)
        else:
            np.testing.assert_allclose(cols[c], v, rtol=1e-5, atol=1e-6, equal_nan=True, err_msg=c)


def test_profile_state_is_per_id_and_resyncs():
    """A counter jump costs one frame; the next in-sequence frame is accepted again."""
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED",))
    frames = [codec.encode("EGO_SPEED", {"SPEED": 10.0}) for _ in range(6)]
    del frames[2]                                    # counter jump 1 -> 3
    prof = FsEcuProfile()
    from fs_ecu.logs.decode.frames import FrameChunk
    n = len(frames)
    chunk = FrameChunk(np.arange(n, dtype=float), np.full(n, 0x0C0, np.uint32), np.full(n, 8, np.int16),
                       np.array([list(f.data) for f in frames], np.uint8), *(np.zeros(n, bool),) * 4,
                       np.zeros(n, np.int16))
    out = prof.decode_chunk(chunk)
    assert prof.rejected == Counter({"counter": 1})
    assert out.messages["EGO_SPEED"]["t"].tolist() == [0.0, 1.0, 3.0, 4.0]
