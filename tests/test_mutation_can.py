"""CAN checks the mutation run showed no test noticing (benchmarks/mutation): CRC table, codec, receive state.

Each test states the behaviour a mutant of fs_ecu/can broke without a failing test.
"""

from __future__ import annotations

from fs_ecu.can import crc


def _crc_byte_bitwise(byte: int) -> int:
    """CRC-8 poly 0x1D of one byte from a zero register, bit by bit (the table's definition)."""
    reg = byte
    for _ in range(8):
        reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg


def test_the_crc_table_generator_builds_the_sae_j1850_table() -> None:
    table = crc._make_table()   # built again here: the module's table is built once, at import
    assert isinstance(table, tuple) and len(table) == 256
    assert table == tuple(_crc_byte_bitwise(b) for b in range(256))
    assert table == crc.CRC_TABLE
    assert (table[0x00], table[0x01], table[0x80], table[0xFF]) == (0x00, 0x1D, 0x26, 0xC4)
