"""CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected).

Check value: crc8_sae_j1850(b"123456789") == 0x4B. Table-driven: one lookup
per byte, which keeps the per-frame cost near a microsecond in CPython.
"""

from __future__ import annotations

__all__ = ["crc8_sae_j1850", "frame_crc", "CRC_TABLE"]

_POLY = 0x1D


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ _POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC_TABLE = _make_table()


def crc8_sae_j1850(data: bytes | bytearray | memoryview, init: int = 0xFF) -> int:
    crc = init
    table = CRC_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ 0xFF


def frame_crc(frame_id: int, payload: bytes | bytearray | memoryview) -> int:
    """The fs_ecu E2E checksum: CRC over the 11-bit ID as 2 bytes LE, then `payload`.

    `payload` is every data byte except the checksum byte (the last one).
    """
    table = CRC_TABLE
    crc = table[0xFF ^ (frame_id & 0xFF)]
    crc = table[crc ^ ((frame_id >> 8) & 0x07)]
    for b in payload:
        crc = table[crc ^ b]
    return crc ^ 0xFF
