"""The Toyota checksum's rules pinned for mutation testing (benchmarks/mutation): sum, length, last byte."""

from __future__ import annotations

from fs_ecu.can.toyota_checksum import checksum_ok, toyota_checksum, with_checksum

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
