"""candump reader: fast paths against python-can's reader, odd lines, errors that name the line."""

from __future__ import annotations

import gzip

import can
import numpy as np
import pytest

from fs_ecu.logs.decode import FrameReader, LogFormatError, decode_log
from fs_ecu.logs.formats import is_drive_csv

from decode_helpers import fs_drive, write_log


def _frames(path, **kw):
    r = FrameReader(path, **kw)
    chunks = list(r)
    cat = {f: np.concatenate([getattr(c, f) for c in chunks]) for f in
           ("t", "frame_id", "dlc", "data", "is_extended", "is_remote", "is_error", "is_fd", "channel")}
    return r, cat


def _same_as_python_can(path, **kw):
    r, cat = _frames(path, **kw)
    msgs = list(can.LogReader(str(path)))
    assert len(msgs) == len(cat["t"])
    for i, m in enumerate(msgs):
        assert cat["t"][i] == pytest.approx(m.timestamp, abs=1e-9)
        assert bool(cat["is_error"][i]) == m.is_error_frame
        if m.is_error_frame:
            continue
        assert cat["frame_id"][i] == m.arbitration_id
        assert bool(cat["is_extended"][i]) == m.is_extended_id
        assert bool(cat["is_remote"][i]) == m.is_remote_frame
        assert bool(cat["is_fd"][i]) == m.is_fd
        if not m.is_remote_frame:
            assert cat["dlc"][i] == len(m.data)
            assert bytes(cat["data"][i][: min(8, len(m.data))]) == bytes(m.data[:8])
        assert r.channel_names[cat["channel"][i]] == str(m.channel)
    return r


def test_python_can_written_log_with_rx_markers(tmp_path):
    p = write_log(fs_drive(duration=3.0, corrupt=False).messages, tmp_path / "a.log")
    assert p.read_text().splitlines()[0].endswith((" R", " T"))
    r = _same_as_python_can(p)
    assert r.fast_blocks >= 1 and r.token_blocks == 0 and r.slow_blocks == 0
    # with 29-bit frames mixed in, the ID width varies: the token path, same frames
    p = write_log(fs_drive(duration=3.0).messages, tmp_path / "b.log")
    r = _same_as_python_can(p)
    assert r.token_blocks >= 1 and r.slow_blocks == 0


def test_odd_frames_take_the_slow_path_and_still_match(tmp_path):
    text = "\n".join([
        "(1.000000) can0 0C0#0102030405060708",
        "",
        "(1.100000) can0 12345678#DEADBEEF",       # extended
        "(1.200000) can1 0D0#R",                    # remote
        "(1.300000) can0 20000080#0000000000000000",  # error frame
        "(1.400000) can0 0C0##1" + "11" * 12,       # CAN FD, 12 bytes
        "(1.500000) vcan10 0C0#",                   # empty data, another channel name width
        "(10.600000) can0 0C0#AA",                  # other timestamp width
    ]) + "\n"
    p = tmp_path / "odd.log"
    p.write_text(text)
    r = _same_as_python_can(p)
    assert r.slow_blocks == 1


def test_gzip_and_block_boundaries(tmp_path):
    msgs = fs_drive(duration=4.0).messages
    p = write_log(msgs, tmp_path / "b.log")
    gz = tmp_path / "b.log.gz"
    gz.write_bytes(gzip.compress(p.read_bytes()))
    _, a = _frames(p)
    _, b = _frames(gz, block_bytes=1000)          # lines split across many blocks
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_malformed_line_is_reported_with_its_number(tmp_path):
    p = tmp_path / "bad.log"
    p.write_text("(1.0) can0 0C0#0011\n(1.1) can0 0C0#00112\n(1.2) can0 0C0#00\n")
    with pytest.raises(LogFormatError, match=r"bad\.log:2: .*odd number"):
        list(FrameReader(p))
    p.write_text("(1.0) can0 0C0#0011\nhello world\n")
    with pytest.raises(LogFormatError, match=r":2: not a candump"):
        list(FrameReader(p))
    # no CAN frame carries more than 64 data bytes (CAN FD's largest): 64 is read, 65 is refused
    p.write_text("(1.0) can0 0C0#0011\n(1.1) can0 0C0##1" + "ab" * 64 + "\n(1.2) can0 0C0#" + "cd" * 65 + "\n")
    with pytest.raises(LogFormatError, match=r"bad\.log:3: .*65 data bytes, not 0\.\.64"):
        list(FrameReader(p))
    p.write_text("(1.0) can0 0C0#0011\n(1.1) can0 0C0##1" + "ab" * 64 + "\n")
    assert [int(n) for c in FrameReader(p) for n in c.dlc] == [2, 64]


def test_unreadable_inputs_fail_clearly(tmp_path):
    with pytest.raises(LogFormatError, match="no such log file"):
        FrameReader(tmp_path / "missing.log")
    junk = tmp_path / "x.xyz"
    junk.write_text("1 2 3\n")
    with pytest.raises(LogFormatError, match="python-can cannot read"):
        list(FrameReader(junk))
    gz = tmp_path / "trunc.log.gz"
    gz.write_bytes(gzip.compress(b"(1.0) can0 0C0#00\n" * 1000)[:60])
    with pytest.raises(LogFormatError, match="truncated or corrupt"):
        list(FrameReader(gz))


def test_drive_csv_is_a_series_not_frames(shared_data, tmp_path):
    p = shared_data / "rav4_drive_2020-07-26_1hz.csv"
    assert is_drive_csv(p)
    with pytest.raises(LogFormatError, match="drive CSV"):
        FrameReader(p)
    res = decode_log(p, tmp_path / "d.csv", keep=True)
    assert (tmp_path / "d.csv").is_file()
    s = res.series
    raw = np.genfromtxt(p, delimiter=",", names=True)
    assert len(s["t"]) == len(raw)
    np.testing.assert_array_equal(s["lead_valid"] == 1, np.isfinite(raw["lead_gap_m"]))
    np.testing.assert_allclose(s["ego_speed"], raw["ego_speed_mps"])


def test_empty_log_and_wrong_profile(tmp_path, capsys):
    from fs_ecu.logs.cli import main as logs_main

    empty = tmp_path / "empty.log"
    empty.write_text("")
    with pytest.raises(LogFormatError, match="no CAN frames"):
        decode_log(empty)
    log = write_log(fs_drive(duration=2.0).messages, tmp_path / "fs.log")
    # a log with none of the profile's IDs is bad input (exit 2), not a NaN series
    assert logs_main(["decode", str(log), "-o", str(tmp_path / "o.csv"), "--profile", "toyota_rav4_tssp"]) == 2
    assert "wrong --profile" in capsys.readouterr().err and not (tmp_path / "o.csv").exists()


def test_varying_widths_take_the_token_path_and_match(tmp_path):
    """Timestamps crossing 9.99 -> 10.00 s and channel names of two widths: not one fixed layout."""
    lines = []
    for i in range(400):
        ts = 9.0 + i * 0.01
        ch = "can0" if i % 3 else "vcan12"
        fid = "0D0" if i % 2 else "18DAF110"
        lines.append(f"({ts:.6f}) {ch} {fid}#{i % 256:02X}{(i * 7) % 256:02X}00FF{i % 16:X}A")
    p = tmp_path / "w.log"
    p.write_text("\n".join(lines) + "\n")
    r = _same_as_python_can(p)
    assert r.token_blocks == 1 and r.fast_blocks == 0 and r.slow_blocks == 0
