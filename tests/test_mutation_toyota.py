"""The Toyota checksum's rules pinned for mutation testing (benchmarks/mutation): sum, length, last byte."""

from __future__ import annotations

from types import MappingProxyType

from fs_ecu.can.opendbc_dbc import merged_database
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import checksum_ok, toyota_checksum, with_checksum
from fs_ecu.vehicles.toyota_rav4_tss2.txchannel import ToyotaTxChannel
from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC

SPEED = bytes.fromhex("000000001D0B7A5E")   # ID 0x0B4: 0xB4 + 0x00 + 8 + 0x1D + 0x0B + 0x7A = 0x15E -> 0x5E


def test_the_checksum_is_the_byte_sum_of_id_length_and_data() -> None:
    assert toyota_checksum(0x0B4, SPEED) == 0x5E
    assert toyota_checksum(0x2E4, bytes(5)) == (0xE4 + 0x02 + 5) & 0xFF
    assert checksum_ok(0x0B4, SPEED)
    assert not checksum_ok(0x0B4, SPEED[:7] + b"\x5F")


def test_an_explicit_length_sets_both_the_sum_and_the_bytes_counted() -> None:
    data = bytes([1, 2, 3, 4, 5, 6, 7, 8])
    assert toyota_checksum(0x100, data, 5) == (0x00 + 0x01 + 5 + 1 + 2 + 3 + 4) & 0xFF
    assert toyota_checksum(0x100, data) == (0x01 + 8 + sum(data[:7])) & 0xFF


def test_an_empty_frame_never_passes_and_a_one_byte_frame_carries_only_the_base() -> None:
    assert checksum_ok(0x0B4, b"") is False
    assert checksum_ok(0x0B4, bytes([(0xB4 + 1) & 0xFF])) is True
    assert checksum_ok(0x0B4, bytes([0xB4])) is False


def test_with_checksum_writes_the_last_byte_in_place() -> None:
    frame = bytearray(SPEED[:7] + b"\x00")
    out = with_checksum(0x0B4, frame)
    assert out is frame and bytes(frame) == SPEED


# ------------------------------------------------------------------------------------------ transmit

def _channel(name: str) -> ToyotaTxChannel:
    return ToyotaTxChannel(merged_database(PT_DBC, RADAR_DBC).get_message_by_name(name))


def _counter(ch: ToyotaTxChannel, data: bytes) -> int:
    return int(merged_database(PT_DBC, RADAR_DBC).get_message_by_name(ch.name).decode(bytes(data))["COUNTER"])


def test_a_channel_sends_standard_frames_of_its_message_with_the_time_given() -> None:
    ch = _channel("STEERING_LKA")
    assert (ch.name, ch.frame_id, ch.counter, ch.sent) == ("STEERING_LKA", 0x2E4, 0, 0)
    for signals in ({"STEER_REQUEST": 0}, MappingProxyType({"STEER_REQUEST": 0})):
        msg = ch.frame(signals, 1.5)
        assert (msg.arbitration_id, msg.is_extended_id, msg.timestamp, len(msg.data)) == (0x2E4, False, 1.5, 5)
        assert checksum_ok(0x2E4, bytes(msg.data))
    assert ch.frame({"STEER_REQUEST": 0}).timestamp == 0.0


def test_the_counter_advances_on_commit_only_and_wraps_at_its_field() -> None:
    ch = _channel("STEERING_LKA")
    const = MappingProxyType({"STEER_REQUEST": 0})
    first = ch.frame(const)
    assert ch.frame(const).data == first.data                  # a constant signal set: packed once per counter
    assert _counter(ch, first.data) == 0 and _counter(ch, ch.frame({"STEER_REQUEST": 0}).data) == 0
    ch.commit()
    assert (ch.counter, ch.sent) == (1, 1)
    assert _counter(ch, ch.frame(const).data) == 1 and _counter(ch, ch.frame({"STEER_REQUEST": 0}).data) == 1
    for _ in range(63):
        ch.commit()
    assert (ch.counter, ch.sent) == (0, 64)                    # a 6-bit counter wraps after 63
    other = MappingProxyType({"STEER_REQUEST": 1})                # another constant set: its own frames
    assert ch.frame(other).data != ch.frame(const).data


def test_a_message_without_a_counter_keeps_counter_zero() -> None:
    ch = _channel("ACC_CONTROL")
    ch.commit()
    ch.commit()
    assert (ch.counter, ch.sent) == (0, 2)
    assert checksum_ok(0x343, bytes(ch.frame({"ACCEL_CMD": 0.5}).data))
