"""DBC layout and round trips, CRC-8/SAE-J1850 vectors, alive-counter logic, rejection reasons."""

from __future__ import annotations

import can
import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.can.codec import EncodeError, FrameRejected, FsCodec, Reject
from fs_ecu.can.dbc import dbc_path, load_dbc
from fs_ecu.can.crc import crc8_sae_j1850, frame_crc


def _crc_bitwise(data: bytes) -> int:
    """Reference CRC-8/SAE-J1850, bit by bit (independent of the table-driven one)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


# ------------------------------------------------------------------- CRC
def test_crc_check_value() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert _crc_bitwise(b"123456789") == 0x4B


@pytest.mark.parametrize("data, crc", [  # AUTOSAR SWS CRC Library, SAE J1850 test vectors
    ([0x00, 0x00, 0x00, 0x00], 0x59),
    ([0xF2, 0x01, 0x83], 0x37),
    ([0x0F, 0xAA, 0x00, 0x55], 0x79),
    ([0x00, 0xFF, 0x55, 0x11], 0xB8),
    ([0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF], 0xCB),
    ([0x92, 0x6B, 0x55], 0x8C),
    ([0xFF, 0xFF, 0xFF, 0xFF], 0x74),
])
def test_crc_autosar_vectors(data, crc) -> None:
    assert crc8_sae_j1850(bytes(data)) == crc


def test_frame_vector_ego_speed() -> None:
    """Worked example (docs/fs_ecu.md): EGO_SPEED, SPEED = 10.00 m/s, COUNTER = 5."""
    codec = FsCodec(tx=("EGO_SPEED",))
    data = codec.encode_data("EGO_SPEED", {"SPEED": 10.0}, 5)
    # raw 1000 = 0x03E8 little-endian, counter in the low nibble of byte 6
    assert bytes(data[:7]) == bytes([0xE8, 0x03, 0x00, 0x00, 0x00, 0x00, 0x05])
    # CRC over ID 0x0C0 as two bytes LE (C0 00) followed by bytes 0..6
    assert data[7] == crc8_sae_j1850(bytes([0xC0, 0x00]) + bytes(data[:7])) == 0x95
    assert data[7] == _crc_bitwise(bytes([0xC0, 0x00, 0xE8, 0x03, 0, 0, 0, 0, 0x05]))


@given(st.integers(0, 0x7FF), st.binary(max_size=7))
def test_frame_crc_equals_crc_over_id_and_payload(fid, payload) -> None:
    assert frame_crc(fid, payload) == _crc_bitwise(bytes([fid & 0xFF, fid >> 8]) + payload)


# ------------------------------------------------------------------- DBC
def test_dbc_layout_ids_cycle_times_and_ranges() -> None:
    db = cantools.database.load_file(str(dbc_path()), strict=True)
    msgs = {m.name: m for m in db.messages}
    assert {n: m.frame_id for n, m in msgs.items()} == {
        "EGO_SPEED": 0x0C0, "RADAR_LEAD": 0x0D0, "CRUISE_CMD": 0x1A0, "ECU_STATUS": 0x1B0}
    assert {n: m.cycle_time for n, m in msgs.items()} == {
        "EGO_SPEED": 20, "RADAR_LEAD": 50, "CRUISE_CMD": 50, "ECU_STATUS": 100}
    for m in msgs.values():
        assert m.length == 8 and not m.is_extended_frame
        cnt, crc = m.get_signal_by_name("COUNTER"), m.get_signal_by_name("CHECKSUM")
        assert (cnt.start, cnt.length, crc.start, crc.length) == (48, 4, 56, 8)
    sig = lambda m, s: msgs[m].get_signal_by_name(s)  # noqa: E731
    assert sig("RADAR_LEAD", "LEAD_GAP").maximum >= 250 and sig("RADAR_LEAD", "LEAD_GAP").minimum == 0
    assert sig("RADAR_LEAD", "LEAD_REL_SPEED").minimum <= -40 and sig("RADAR_LEAD", "LEAD_REL_SPEED").maximum >= 40
    assert sig("EGO_SPEED", "SPEED").maximum >= 60
    assert msgs["CRUISE_CMD"].senders == ["FS_ECU"] and msgs["ECU_STATUS"].senders == ["FS_ECU"]
    gs = sig("CRUISE_CMD", "GUARD_STATE").choices
    assert {int(k): str(v) for k, v in gs.items()} == {0: "NOMINAL", 1: "OVERRIDE", 2: "UNVERIFIED", 3: "NO_LEAD",
                                                       4: "DISABLED", 5: "OUTSIDE_FS"}
    inhibit = {int(k): str(v) for k, v in sig("ECU_STATUS", "INHIBIT").choices.items()}
    assert inhibit == {0: "NONE", 1: "SETTLING", 2: "INPUTS", 3: "OUTSIDE_SAFE_SET", 4: "UNVERIFIED", 5: "NO_TABLE",
                       6: "SHUTDOWN"}


def _q(x: float, scale: float = 0.01) -> float:
    return round(x / scale) * scale


MESSAGES = {
    "EGO_SPEED": st.fixed_dictionaries({"SPEED": st.floats(0, 70).map(_q)}),
    "RADAR_LEAD": st.fixed_dictionaries({"LEAD_GAP": st.floats(0, 300).map(_q),
                                         "LEAD_REL_SPEED": st.floats(-50, 50).map(_q),
                                         "LEAD_VALID": st.integers(0, 1)}),
    "CRUISE_CMD": st.fixed_dictionaries({"SPEED_CMD": st.floats(0, 60).map(_q), "ENGAGED": st.integers(0, 1),
                                         "REGION": st.integers(0, 3), "GUARD_STATE": st.integers(0, 5)}),
    "ECU_STATUS": st.fixed_dictionaries({"STATE": st.integers(0, 3), "FAULT": st.integers(0, 4095),
                                         "GUARD_VALUE": st.floats(-327.68, 327.67).map(_q),
                                         "TABLE_ID": st.integers(0, 65535), "INHIBIT": st.integers(0, 6)}),
}


@pytest.mark.parametrize("name", list(MESSAGES))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_dbc_round_trip(name, data) -> None:
    sigs = data.draw(MESSAGES[name])
    counter = data.draw(st.integers(0, 15))
    tx = FsCodec(tx=(name,))
    rx = FsCodec(rx=(name,), tx=())
    frame = tx.encode_data(name, sigs, counter)
    fid = tx.frame_id(name)
    got_name, got = rx.check(fid, frame)
    assert got_name == name and got["COUNTER"] == counter and got["CHECKSUM"] == frame[7]
    for k, v in sigs.items():
        assert got[k] == pytest.approx(v, abs=0.0051)
    # and cantools alone agrees (the codec adds nothing to the layout)
    plain = load_dbc().get_message_by_name(name).decode(bytes(frame), decode_choices=False)
    assert plain == got


def test_encode_refuses_out_of_range_and_nan() -> None:
    tx = FsCodec()
    with pytest.raises(EncodeError, match="SPEED_CMD"):
        tx.encode("CRUISE_CMD", {"SPEED_CMD": 61.0, "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0})
    with pytest.raises(EncodeError, match="GUARD_VALUE"):
        tx.encode("ECU_STATUS", {"STATE": 0, "FAULT": 0, "GUARD_VALUE": float("nan"), "TABLE_ID": 0})
    with pytest.raises(EncodeError, match="NOPE"):
        tx.encode("NOPE", {})


# --------------------------------------------------------------- counter
def _ego_frames(n: int, start: int = 0) -> list[bytearray]:
    tx = FsCodec(tx=("EGO_SPEED",))
    return [tx.encode_data("EGO_SPEED", {"SPEED": 5.0}, (start + i) & 0xF) for i in range(n)]


def test_counter_wraps_mod_16() -> None:
    rx = FsCodec()
    for i, f in enumerate(_ego_frames(40)):
        assert rx.check(0x0C0, f)[1]["COUNTER"] == i % 16
    tx = FsCodec()
    msgs = [tx.encode("CRUISE_CMD", {"SPEED_CMD": 1.0, "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0})
            for _ in range(18)]
    assert [m.data[6] & 0xF for m in msgs] == [i % 16 for i in range(18)]


def test_counter_repeat_and_jump_rejected_then_resync() -> None:
    rx = FsCodec()
    f = _ego_frames(16)
    rx.check(0x0C0, f[0])
    with pytest.raises(FrameRejected) as exc:
        rx.check(0x0C0, f[0])                 # repeat
    assert exc.value.reason is Reject.COUNTER
    rx.check(0x0C0, f[1])                     # the stream continues
    with pytest.raises(FrameRejected, match="counter"):
        rx.check(0x0C0, f[5])                 # jump 1 -> 5
    rx.check(0x0C0, f[6])                     # re-synced on the jumped frame: one glitch costs one frame
    rx.reset_counter(0x0C0)
    rx.check(0x0C0, f[12])                    # after reset (staleness) any counter is accepted
    rx.check(0x0C0, f[13])
    rx.reset_counter()
    rx.check(0x0C0, f[3])
    # a CRC failure does not touch the counter state
    bad = bytearray(f[4])
    bad[7] ^= 0xFF
    with pytest.raises(FrameRejected, match="checksum"):
        rx.check(0x0C0, bad)
    rx.check(0x0C0, f[4])
    # counters are per ID
    radar = FsCodec(tx=("RADAR_LEAD",)).encode_data("RADAR_LEAD", {"LEAD_GAP": 1.0, "LEAD_REL_SPEED": 0.0,
                                                                    "LEAD_VALID": 1}, 9)
    rx.check(0x0D0, radar)
    rx.check(0x0C0, f[5])


def test_receive_counts_every_rejection_by_reason_and_never_raises() -> None:
    rx = FsCodec()
    good = _ego_frames(3)
    frames = [
        can.Message(arbitration_id=0x0C0, data=good[0], is_extended_id=False),                 # accepted
        can.Message(arbitration_id=0x0C0, data=good[0], is_extended_id=False),                 # counter
        can.Message(arbitration_id=0x0C0, data=good[1][:6], is_extended_id=False),             # dlc
        can.Message(arbitration_id=0x0C0, data=bytes(good[1][:7]) + b"\x00", is_extended_id=False),  # checksum
        can.Message(arbitration_id=0x0C0, data=good[1], is_extended_id=True),                  # frame type
        can.Message(arbitration_id=0x0C0, is_remote_frame=True, dlc=8, is_extended_id=False),  # frame type
        can.Message(arbitration_id=0x321, data=b"\x01", is_extended_id=False),                 # unknown id
    ]
    oor = bytearray(8)
    oor[0] = oor[1] = 0xFF
    oor[6] = 1  # the next counter after the accepted frame 0
    oor[7] = frame_crc(0x0C0, oor[:7])
    frames.append(can.Message(arbitration_id=0x0C0, data=oor, is_extended_id=False))           # range
    out = [rx.receive(m) for m in frames]
    assert out[0] is not None and all(o is None for o in out[1:])
    assert rx.stats.rejected == {Reject.COUNTER: 1, Reject.DLC: 1, Reject.CHECKSUM: 1, Reject.FRAME_TYPE: 2,
                                 Reject.UNKNOWN_ID: 1, Reject.RANGE: 1}
    assert rx.stats.rejected_total == 6 and rx.stats.unknown_ids == 1
    assert rx.stats.accepted == {"EGO_SPEED": 1}
    assert rx.receive(object()) is None  # type: ignore[arg-type]  # a non-Message on purpose: counted as a decode reject
    assert rx.stats.rejected[Reject.DECODE] == 1
