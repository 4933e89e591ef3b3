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


# ------------------------------------------------------------------------------------------ codec
import can  # noqa: E402
import pytest  # noqa: E402

from fs_ecu.can.codec import CodecStats, EncodeError, FsCodec, Reject  # noqa: E402
from fs_ecu.model.errors import FsEcuError  # noqa: E402


def test_codec_stats_as_dict_names_every_counter() -> None:
    stats = CodecStats()
    stats.accepted["EGO_SPEED"] += 2
    stats.rejected[Reject.CHECKSUM] += 1
    stats.sent["CRUISE_CMD"] += 3
    stats.data_lost["RADAR_LEAD"] += 1
    assert stats.as_dict() == {"accepted": {"EGO_SPEED": 2}, "rejected": {"checksum": 1},
                               "sent": {"CRUISE_CMD": 3}, "data_lost": {"RADAR_LEAD": 1}}


def test_encode_error_carries_message_signal_and_reason() -> None:
    with pytest.raises(EncodeError) as exc:
        FsCodec().encode("CRUISE_CMD", {"SPEED_CMD": float("nan"), "ENGAGED": 1, "REGION": 0, "GUARD_STATE": 0})
    err = exc.value
    assert isinstance(err, FsEcuError) and isinstance(err, ValueError)
    assert (err.source, err.key, err.reason) == ("CRUISE_CMD", "SPEED_CMD", "CRUISE_CMD.SPEED_CMD is nan")
    assert str(err) == "CRUISE_CMD.SPEED_CMD is nan"     # the message is the reason alone
    bare = EncodeError("why")
    assert (bare.source, bare.key, str(bare)) == ("", "", "why")


def _counter(codec: FsCodec, msg: can.Message) -> int:
    return int(codec.db.get_message_by_frame_id(msg.arbitration_id).decode(bytes(msg.data))["COUNTER"])


def test_encode_sets_id_standard_frame_timestamp_and_counts_from_zero() -> None:
    codec = FsCodec()
    first = codec.encode("CRUISE_CMD", {"SPEED_CMD": 5.0, "ENGAGED": 1, "REGION": 0, "GUARD_STATE": 0})
    assert first.arbitration_id == 416 and first.is_extended_id is False and first.timestamp == 0.0
    assert _counter(codec, first) == 0
    second = codec.encode("CRUISE_CMD", {"SPEED_CMD": 5.0, "ENGAGED": 1, "REGION": 0, "GUARD_STATE": 0}, 2.5)
    assert second.timestamp == 2.5 and _counter(codec, second) == 1


def test_encoding_a_message_the_codec_does_not_send_uses_its_own_id_and_counter() -> None:
    codec = FsCodec()                       # transmits CRUISE_CMD / ECU_STATUS; the HIL sends EGO_SPEED with it
    msgs = [codec.encode("EGO_SPEED", {"SPEED": 7.0}) for _ in range(3)]
    assert [m.arbitration_id for m in msgs] == [192] * 3
    assert [_counter(codec, m) for m in msgs] == [0, 1, 2]
    assert codec.tx_specs["EGO_SPEED"].frame_id == 192
    rx = FsCodec()
    assert [rx.receive(m) is not None for m in msgs] == [True, True, True]   # CRC and counter as received
    with pytest.raises(EncodeError) as exc:
        codec.encode("NO_SUCH_MESSAGE", {})
    assert exc.value.source == "NO_SUCH_MESSAGE" and str(exc.value) == "no message 'NO_SUCH_MESSAGE' in the DBC"


@pytest.mark.parametrize("flag", ["is_error_frame", "is_fd", "is_remote_frame", "is_extended_id"])
def test_receive_rejects_each_frame_type_flag_of_a_valid_frame(flag: str) -> None:
    tx, rx = FsCodec(), FsCodec()
    good = tx.encode("EGO_SPEED", {"SPEED": 7.0})
    bad = can.Message(arbitration_id=good.arbitration_id, data=good.data, is_extended_id=flag == "is_extended_id",
                      is_remote_frame=flag == "is_remote_frame", is_error_frame=flag == "is_error_frame",
                      is_fd=flag == "is_fd", check=False)
    assert rx.receive(bad) is None
    assert rx.stats.rejected == {Reject.FRAME_TYPE: 1}
    assert rx.rx_states[good.arbitration_id].invalid


def test_receive_passes_the_time_so_a_stale_input_resyncs() -> None:
    tx = FsCodec()
    a = tx.encode("EGO_SPEED", {"SPEED": 7.0})
    rx = FsCodec(timeouts={"EGO_SPEED": 0.1})
    assert rx.receive(a, now=0.0) is not None
    assert rx.receive(a, now=0.05) is None            # fresh: the same counter again is a repeat
    assert rx.stats.rejected == {Reject.COUNTER: 1}
    assert rx.receive(a, now=1.0) is not None         # stale: the counter re-syncs
    assert rx.rx_states[a.arbitration_id].last_valid_t == 1.0
