"""Toyota RAV4 TSS-P profile on the real 60 s log (../shared/data), plus lead selection rules."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.logs.decode import LeadSelector, LeadSelectorParams, decode_log, get_profile
from fs_ecu.vehicles.toyota_rav4_tss2.logprofiles import checksum_vectorized as toyota_checksum_vectorized
from fs_ecu.logs.decode.readers import FrameReader

LOG = "rav4_2017_tssp_60s.candump.log"


@pytest.fixture(scope="module")
def rav4(shared_data):
    path = shared_data / LOG
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


@pytest.fixture(scope="module")
def decoded(rav4):
    return decode_log(rav4, profile="toyota_rav4_tssp")


def test_toyota_checksum_by_hand():
    frame = np.frombuffer(bytes.fromhex("000000001D0B7A5E"), np.uint8).reshape(1, 8)
    # 0xB4 + 0x00 + 8 + (0x1D + 0x0B + 0x7A) = 180 + 8 + 162 = 350 = 0x15E -> 0x5E
    assert toyota_checksum_vectorized(0x0B4, frame, 8)[0] == 0x5E


def test_hand_computed_frame_from_the_log(rav4):
    reader = FrameReader(rav4)
    chunk = next(iter(reader))
    first = np.flatnonzero(chunk.frame_id == 0x0B4)[0]
    assert bytes(chunk.data[first]).hex().upper() == "000000001D0B7A5E"
    prof = get_profile("toyota_rav4_tssp")
    out = prof.decode_chunk(chunk.select(np.array([first])))
    assert out.messages["SPEED"]["SPEED"][0] == pytest.approx(29.38)


def test_whole_log_accepted_and_counted(decoded):
    m = decoded.meta
    assert m["frames"] == 98_800
    assert m["rejected_total"] == 0                       # a clean recording: every checksum holds
    assert m["accepted"]["SPEED"] == 2487 and m["accepted"]["WHEEL_SPEEDS"] == 4974
    assert all(m["accepted"][f"TRACK_A_{i}"] == 1200 for i in range(16))
    assert m["channels"] == ["can0", "can1"]


def test_corrupted_checksum_is_rejected(rav4, tmp_path):
    lines = rav4.read_text().splitlines()
    bad = []
    for ln in lines[:5000]:
        if " 0B4#" in ln:
            ln = ln[:-2] + ("00" if not ln.endswith("00") else "01")      # wrong checksum byte
        bad.append(ln)
    p = tmp_path / "bad.log"
    p.write_text("\n".join(bad) + "\n")
    res = decode_log(p, profile="toyota_rav4_tssp")
    n = sum(" 0B4#" in ln for ln in lines[:5000])
    assert res.meta["rejected"] == {"checksum": n}
    assert res.meta["accepted"].get("SPEED", 0) == 0
    assert not res.series["ego_valid"].any()              # no accepted ego frame: never silently valid


def test_ego_speed_agrees_with_wheel_speeds(decoded):
    s = decoded.series
    ok = np.isfinite(s["ego_speed"]) & np.isfinite(s["wheel_speed"])
    assert ok.mean() > 0.99
    ratio = s["ego_speed"][ok] / s["wheel_speed"][ok]
    # the speedometer signal reads ~2 % above the mean wheel speed; never more than 5 % apart
    assert 1.0 < np.median(ratio) < 1.04
    assert np.all(np.abs(ratio - 1) < 0.05)
    assert np.corrcoef(s["ego_speed"][ok], s["wheel_speed"][ok])[0, 1] > 0.999


def test_ego_trajectory_is_plausible(decoded):
    s = decoded.series
    t, e = s["t"] - s["t"][0], s["ego_speed"]
    assert s["ego_valid"][1:].all()                        # only row 0 precedes the first SPEED frame
    assert 8.0 < np.nanmin(e) and np.nanmax(e) < 21.0       # 29..73 km/h in this minute
    # row 1 (t0 + 50 ms) holds the newest SPEED frame by then, "(46408.634842) can0 0B4#00000000250B8A76":
    # 0x0B8A = 2954 -> 29.54 km/h
    assert e[1] == pytest.approx(29.54 / 3.6, abs=1e-9)
    # 0.5 s differences: |accel| stays within a car's means
    acc = (e[10:] - e[:-10]) / (t[10:] - t[:-10])
    assert np.nanmax(np.abs(acc)) < 4.0


def test_lead_trajectory_is_continuous_and_plausible(decoded):
    s = decoded.series
    t, g, r, src = s["t"] - s["t"][0], s["gap"], s["rel_speed"], s["lead_source"]
    lead = s["lead_valid"] == 1
    assert lead[t > 0.1].all()                             # a lead all minute long
    assert decoded.meta["lead_switches"] <= 3
    assert np.all(np.abs(s["lead_lat"][lead]) <= 2.0)
    assert 5.0 < np.nanmin(g) and np.nanmax(g) < 100.0
    changes = np.flatnonzero(np.diff(src) != 0) + 1
    for a, b in zip(np.r_[1, changes], np.r_[changes, len(t)]):
        if b - a < 20:
            continue
        seg = slice(a, b)
        # continuous: no jump within one lead, at most |rel| * dt + radar noise per 50 ms row
        assert np.nanmax(np.abs(np.diff(g[seg]))) < 1.0
        # physical: the gap's slope is the relative speed (0.45 s smoothing)
        k = np.ones(9) / 9
        dg = np.convolve(np.gradient(g[seg], t[seg]), k, "valid")
        rs = np.convolve(r[seg], k, "valid")
        assert np.median(np.abs(dg - rs)) < 0.3
        assert np.percentile(np.abs(dg - rs), 95) < 0.8


def test_tiny_chunks_give_the_same_series(rav4, decoded):
    small = decode_log(rav4, profile="toyota_rav4_tssp", block_bytes=50_000)
    for c, v in decoded.series.items():
        np.testing.assert_array_equal(small.series[c], v, err_msg=c)


# ------------------------------------------------------------------ lead selection rules
def _tracks(rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dist = np.full((rows, 16), 300.0)
    lat = np.zeros((rows, 16))
    usable = np.zeros((rows, 16), bool)
    return dist, lat, usable


def test_duplicate_tracks_do_not_flicker():
    dist, lat, usable = _tracks(40)
    usable[:, [3, 4]] = True
    dist[:, 3] = 30.0 + 0.05 * np.sin(np.arange(40))       # two slots on one car, alternating nearest
    dist[:, 4] = 30.0 - 0.05 * np.sin(np.arange(40))
    sel = LeadSelector().step(dist, lat, usable)
    assert len(set(sel.tolist())) == 1


def test_cut_in_wins_after_the_dwell_and_cut_out_is_released():
    p = LeadSelectorParams()
    dist, lat, usable = _tracks(30)
    usable[:, 1] = True
    dist[:, 1] = 40.0
    usable[10:, 2] = True
    dist[10:, 2] = 20.0                                    # a car cuts in 20 m nearer at row 10
    lat[10:, 2] = 0.5
    sel = LeadSelector(p).step(dist, lat, usable)
    assert sel[:10 + p.switch_rows - 1].tolist() == [1] * (10 + p.switch_rows - 1)
    assert sel[10 + p.switch_rows - 1:].tolist() == [2] * (30 - 10 - p.switch_rows + 1)
    # lateral hysteresis: drifting to 1.8 m (inside exit, outside entry) keeps the lead; 2.2 m drops it
    dist, lat, usable = _tracks(20)
    usable[:, 5] = True
    dist[:, 5] = 25.0
    lat[:, 5] = np.r_[np.zeros(5), np.full(10, 1.8), np.full(5, 2.2)]
    sel = LeadSelector(p).step(dist, lat, usable)
    assert sel[:15].tolist() == [5] * 15 and sel[15:].tolist() == [-1] * 5
    # a track at 1.8 m is never *picked* (entry window 1.5 m)
    sel = LeadSelector(p).step(dist[5:15], lat[5:15], usable[5:15])
    assert (sel == -1).all()


def test_slot_reuse_jump_reselects_and_state_spans_calls():
    dist, lat, usable = _tracks(10)
    usable[:, [0, 1]] = True
    dist[:, 0] = 30.0
    dist[:, 1] = 35.0
    dist[5:, 0] = 80.0                                     # slot 0 now holds a far object
    sel = LeadSelector()
    out = np.concatenate([sel.step(dist[:5], lat[:5], usable[:5]), sel.step(dist[5:], lat[5:], usable[5:])])
    assert out.tolist() == [0] * 5 + [1] * 5


def test_bad_selector_params_are_refused():
    with pytest.raises(ValueError, match="entry_lat_m"):
        LeadSelectorParams(entry_lat_m=3.0, exit_lat_m=2.0)


def test_real_frames_agree_with_cantools(rav4):
    """Every accepted frame of the first block, decoded by cantools one by one, gives our values."""
    prof = get_profile("toyota_rav4_tssp")
    chunk = next(iter(FrameReader(rav4, block_bytes=400_000)))
    out = prof.decode_chunk(chunk)
    checked = 0
    for name, cols in out.messages.items():
        msg = prof.db.get_message_by_name(name)
        rows = np.flatnonzero(chunk.frame_id == msg.frame_id)
        assert rows.size == cols["t"].size                       # all accepted (clean log)
        for k, i in enumerate(rows):
            want = msg.decode(bytes(chunk.data[i]), decode_choices=False)
            for sig, v in want.items():
                assert cols[sig][k] == pytest.approx(v, abs=1e-9), (name, sig)
            checked += 1
    assert checked > 2000
