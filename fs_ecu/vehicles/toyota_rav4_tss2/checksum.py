"""The Toyota frame checksum: an additive byte sum in the frame's last byte.

``(addr & 0xFF) + (addr >> 8) + len + sum(data[:-1])``, modulo 256 (opendbc's
``toyota_checksum`` and panda's ``toyota_compute_checksum``). Unlike our CRC it protects only
against byte corruption, not against a frozen or replayed frame: Toyota powertrain frames
carry no alive counter, so freshness is judged by arrival time alone.
"""

from __future__ import annotations

__all__ = ["toyota_checksum", "checksum_base", "checksum_ok", "with_checksum"]


def checksum_base(frame_id: int, length: int) -> int:
    """The part of the sum fixed by the ID and length: a receiver adds the data bytes to it, per frame."""
    return (frame_id & 0xFF) + ((frame_id >> 8) & 0xFF) + length


def toyota_checksum(frame_id: int, data: bytes | bytearray | memoryview, length: int | None = None) -> int:
    """The checksum byte for `data` (its last byte excluded) of a frame of `length` bytes."""
    n = len(data) if length is None else length
    return (checksum_base(frame_id, n) + sum(data[: n - 1])) & 0xFF


def checksum_ok(frame_id: int, data: bytes | bytearray | memoryview) -> bool:
    """True if the last byte of `data` is its Toyota checksum (an empty frame never is)."""
    n = len(data)
    return n > 0 and toyota_checksum(frame_id, data, n) == data[n - 1]


def with_checksum(frame_id: int, data: bytearray) -> bytearray:
    """`data` with its last byte set to the checksum (in place; returned for chaining)."""
    data[-1] = toyota_checksum(frame_id, data)
    return data
