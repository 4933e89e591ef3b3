"""CAN checks the mutation run showed no test noticing (benchmarks/mutation): CRC table, codec, receive state.

Each test states the behaviour a mutant of fs_ecu/can broke without a failing test.
"""

from __future__ import annotations

import math
import struct

import can
import cantools
import pytest

from fs_ecu.can import crc
from fs_ecu.can.codec import CodecStats, EncodeError, FrameRejected, FsCodec, Reject
from fs_ecu.can.rx_state import CounterStatus, MessageState
from fs_ecu.model.errors import FsEcuError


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


def test_frame_rejected_carries_reason_detail_and_source() -> None:
    bare = FrameRejected(Reject.DLC)
    assert (bare.reason, bare.detail, bare.source, str(bare)) == (Reject.DLC, "", "", "dlc")
    full = FrameRejected(Reject.RANGE, "EGO_SPEED.SPEED=71", "bus0")
    assert (full.reason, full.detail, full.source, str(full)) == (Reject.RANGE, "EGO_SPEED.SPEED=71", "bus0",
                                                                  "range: EGO_SPEED.SPEED=71")


def test_the_first_counter_of_a_message_first_built_by_encode_data_is_zero() -> None:
    codec = FsCodec()
    codec.encode_data("EGO_SPEED", {"SPEED": 1.0}, 9)         # builds the spec of a message it does not send
    assert _counter(codec, codec.encode("EGO_SPEED", {"SPEED": 1.0})) == 0


def test_receive_counts_every_accepted_frame_and_every_malformed_object() -> None:
    tx, rx = FsCodec(), FsCodec()
    for _ in range(3):
        assert rx.receive(tx.encode("EGO_SPEED", {"SPEED": 7.0})) is not None
    assert rx.stats.accepted == {"EGO_SPEED": 3}
    assert rx.receive(object()) is None and rx.receive(object()) is None   # no arbitration_id, no data
    assert rx.stats.rejected == {Reject.DECODE: 2}


def test_check_says_which_message_and_what_failed() -> None:
    tx, rx = FsCodec(), FsCodec()
    good = bytes(tx.encode("EGO_SPEED", {"SPEED": 7.0}).data)
    cases = [
        ({"frame_id": 0x123, "data": good}, "unknown_id: 0x123"),
        ({"frame_id": 0x0C0, "data": good, "is_fd": True}, "frame_type: EGO_SPEED"),
        ({"frame_id": 0x0C0, "data": good[:7]}, "dlc: EGO_SPEED: 7 != 8"),
        ({"frame_id": 0x0C0, "data": good[:7] + bytes([good[7] ^ 1])}, "checksum: EGO_SPEED"),
    ]
    for kwargs, message in cases:
        with pytest.raises(FrameRejected) as exc:
            rx.check(**kwargs)
        assert str(exc.value) == message and exc.value.detail == message.split(": ", 1)[1]
    rx.check(0x0C0, good)
    with pytest.raises(FrameRejected, match=r"^counter: EGO_SPEED: 0 -> 0 \(repeated\)$"):
        rx.check(0x0C0, good)


def test_an_out_of_range_signal_is_rejected_with_its_value() -> None:
    body = (7200).to_bytes(2, "little") + bytes(5)                  # SPEED 72.00 m/s, DBC range 0..70
    with pytest.raises(FrameRejected) as exc:
        FsCodec().check(0x0C0, _with_crc(0x0C0, body))
    assert exc.value.reason is Reject.RANGE and str(exc.value) == "range: EGO_SPEED.SPEED=72.0"


def test_a_value_cantools_refuses_to_encode_names_the_message() -> None:
    with pytest.raises(EncodeError) as exc:
        FsCodec().encode("CRUISE_CMD", {"SPEED_CMD": 100.0, "ENGAGED": 1, "REGION": 0, "GUARD_STATE": 0})
    assert exc.value.source == "CRUISE_CMD" and str(exc.value).startswith("CRUISE_CMD: ")


# A DBC with what the fs_ecu one lacks: a counter in the high nibble, a float signal, a multiplexer.
OTHER_DBC = """VERSION ""
BS_:
BU_: A B
BO_ 256 FLOATY: 8 A
 SG_ F : 0|32@1- (1,0) [0|100] "" B
 SG_ COUNTER : 52|4@1+ (1,0) [0|15] "" B
 SG_ CHECKSUM : 56|8@1+ (1,0) [0|255] "" B
BO_ 257 MUXED: 8 A
 SG_ M M : 0|8@1+ (1,0) [0|255] "" B
 SG_ S m1 : 8|8@1+ (1,0) [0|255] "" B
 SG_ COUNTER : 48|4@1+ (1,0) [0|15] "" B
 SG_ CHECKSUM : 56|8@1+ (1,0) [0|255] "" B
SIG_VALTYPE_ 256 F : 1;
"""


def _other_codec() -> FsCodec:
    return FsCodec(cantools.database.load_string(OTHER_DBC, "dbc"), rx=("FLOATY", "MUXED"), tx=())


def _with_crc(frame_id: int, body: bytes) -> bytes:
    return body + bytes([crc.frame_crc(frame_id, body)])


def _floaty(value: float, counter: int) -> bytes:
    return _with_crc(256, struct.pack("<f", value) + b"\0\0" + bytes([counter << 4]))


def test_a_counter_in_the_high_nibble_is_read_from_there() -> None:
    codec = _other_codec()
    assert codec.check(256, _floaty(5.0, 3))[1]["COUNTER"] == 3
    codec.check(256, _floaty(5.0, 4))                                    # 3 -> 4: OK
    with pytest.raises(FrameRejected, match=r"^counter: FLOATY: 4 -> 4 \(repeated\)$"):
        codec.check(256, _floaty(5.0, 4))


def test_lost_frames_add_up_per_message() -> None:
    codec = _other_codec()
    for c in (0, 2, 4, 5):                                               # two jumps of 2: one frame lost each
        codec.check(256, _floaty(5.0, c))
    assert codec.stats.data_lost == {"FLOATY": 2}


def test_a_nan_signal_and_a_frame_cantools_cannot_decode_are_rejected_by_reason() -> None:
    codec = _other_codec()
    with pytest.raises(FrameRejected) as exc:
        codec.check(256, _floaty(math.nan, 1))
    assert exc.value.reason is Reject.NAN and str(exc.value) == "nan: FLOATY.F"
    with pytest.raises(FrameRejected) as exc:
        codec.check(257, _with_crc(257, bytes([7, 1, 0, 0, 0, 0, 0])))   # multiplexer value 7 is not defined
    assert exc.value.reason is Reject.DECODE
    assert str(exc.value) == "decode: MUXED: expected multiplexer id 1, but got 7"


def _one_message_dbc(*signals: str) -> cantools.database.can.Database:
    lines = "\n".join(f" SG_ {sig} \"\" B" for sig in signals)
    return cantools.database.load_string(f'VERSION ""\nBS_:\nBU_: A B\nBO_ 258 ODD: 8 A\n{lines}\n', "dbc")


COUNTER_OK, CHECKSUM_OK = "COUNTER : 48|4@1+ (1,0) [0|15]", "CHECKSUM : 56|8@1+ (1,0) [0|255]"


@pytest.mark.parametrize("signals, message", [
    ((CHECKSUM_OK,), "DBC message ODD lacks E2E signals ['COUNTER']"),
    (("COUNTER : 40|4@1+ (1,0) [0|15]", "CHECKSUM : 48|8@1+ (1,0) [0|255]"), "DBC message ODD: CHECKSUM must be the whole last byte"),
    ((COUNTER_OK, "CHECKSUM : 56|4@1+ (1,0) [0|15]"), "DBC message ODD: CHECKSUM must be the whole last byte"),
    (("COUNTER : 48|3@1+ (1,0) [0|7]", CHECKSUM_OK), "DBC message ODD: COUNTER must be 4 bits inside one byte"),
    (("COUNTER : 45|4@1+ (1,0) [0|15]", CHECKSUM_OK), "DBC message ODD: COUNTER must be 4 bits inside one byte"),
])
def test_a_dbc_message_without_our_e2e_layout_is_refused(signals: tuple[str, ...], message: str) -> None:
    with pytest.raises(ValueError) as exc:
        FsCodec(_one_message_dbc(*signals), rx=("ODD",), tx=())
    assert str(exc.value) == message


def test_a_signal_without_a_dbc_range_is_not_range_checked() -> None:
    codec = FsCodec(_one_message_dbc("X : 0|8@1+ (1,0) [0|0]", "Y : 8|8@1+ (1,0) [0|10]", COUNTER_OK, CHECKSUM_OK),
                    rx=("ODD",), tx=())
    assert codec.rx_specs[258].ranges == (("Y", 0.0, 10.0),)
    assert codec.check(258, _with_crc(258, bytes([200, 3, 0, 0, 0, 0, 0])))[1]["X"] == 200


def test_receive_states_get_their_message_id_timeout_and_counter_rule() -> None:
    codec = FsCodec(max_delta_counter=1, timeouts={"RADAR_LEAD": 0.25})
    ego, radar = codec.rx_states[0x0C0], codec.rx_states[0x0D0]
    assert (ego.name, ego.frame_id, ego.timeout_s, ego.max_delta_counter) == ("EGO_SPEED", 0x0C0, math.inf, 1)
    assert (radar.name, radar.frame_id, radar.timeout_s) == ("RADAR_LEAD", 0x0D0, 0.25)
    with pytest.raises(ValueError) as exc:
        FsCodec(timeouts={"CRUISE_CMD": 1.0, "NOPE": 2.0})
    assert str(exc.value) == "timeouts for messages this codec does not receive: ['CRUISE_CMD', 'NOPE']"


# ------------------------------------------------------------------------------------- rx_state


def test_a_new_receive_state_is_unsynced_never_received_and_valid() -> None:
    st = MessageState("EGO_SPEED", 0x0C0, timeout_s=0.1)
    assert (st.name, st.frame_id, st.timeout_s, st.max_delta_counter) == ("EGO_SPEED", 0x0C0, 0.1, 2)
    assert st.counter is None and st.last_valid_t is None and st.invalid is False
    assert (st.lost, st.rejected) == (0, 0)
    assert st.fresh(0.0) is False


def test_bad_receive_state_settings_say_what_is_allowed() -> None:
    with pytest.raises(ValueError, match=r"^max_delta_counter must be in 1\.\.14, got 15$"):
        MessageState("X", 1, max_delta_counter=15)
    with pytest.raises(ValueError, match=r"^timeout_s must be > 0, got 0$"):
        MessageState("X", 1, timeout_s=0)


def test_fresh_means_a_valid_frame_within_the_timeout() -> None:
    st = MessageState("X", 1, timeout_s=1.0)
    st.accept(10.0)
    assert st.fresh(10.5) and st.fresh(11.0 + 1e-9)      # the timeout itself (with float slack) is still fresh
    assert not st.fresh(11.0 + 1e-8)


def test_staleness_for_the_counter_starts_just_past_the_timeout() -> None:
    st = MessageState("X", 1, timeout_s=1.0)
    st.check_counter(4, now=0.0)
    st.accept(0.0)
    assert st.check_counter(4, now=1.0 + 1e-9) is CounterStatus.REPEATED   # at the limit: fresh, a repeat
    st.accept(0.0)
    assert st.check_counter(4, now=1.0 + 1e-8) is CounterStatus.INITIAL    # past it: re-sync


def test_lost_frames_add_up_and_every_reject_counts_once() -> None:
    st = MessageState("X", 1, max_delta_counter=3)
    for c in (0, 2, 5):                                   # jumps of 2 and 3: 1 + 2 frames lost
        assert st.check_counter(c).accepted
    assert st.lost == 3
    st.reject()
    st.reject()
    assert st.rejected == 2 and st.invalid is True
    st.accept(None)
    assert st.invalid is False and st.last_valid_t is None   # a receiver without a clock keeps no time
    st.reset()
    assert st.counter is None and st.check_counter(5) is CounterStatus.INITIAL
