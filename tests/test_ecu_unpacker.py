"""The receive-path FrameUnpacker decodes exactly as cantools does, on every message of our DBC."""

from __future__ import annotations

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.dbc import load_dbc
from fs_ecu.can.unpacker import FrameUnpacker

DB = load_dbc()
MESSAGES = {m.name: m for m in DB.messages}


def _cantools(msg, data: bytes) -> dict:
    return msg.decode(data, decode_choices=False, scaling=True)


@pytest.mark.parametrize("name", sorted(MESSAGES))
@settings(max_examples=300, deadline=None)
@given(payload=st.binary(min_size=8, max_size=8))
def test_every_payload_decodes_to_cantools_values(name: str, payload: bytes) -> None:
    msg = MESSAGES[name]
    got, want = FrameUnpacker(msg).unpack(payload), _cantools(msg, payload)
    assert got == want
    assert [type(v) for v in got.values()] == [type(v) for v in want.values()]   # an int stays an int


@pytest.mark.parametrize("name", sorted(MESSAGES))
def test_every_raw_value_of_every_signal_at_its_place(name: str) -> None:
    """Each signal alone over its whole raw range (signed ones through their sign bit), others zero."""
    msg = MESSAGES[name]
    unpack = FrameUnpacker(msg).unpack
    for sig in msg.signals:
        for raw in range(0, 1 << sig.length, max(1, (1 << sig.length) // 4096)):
            data = (raw << sig.start).to_bytes(msg.length, "little")
            assert unpack(data) == _cantools(msg, data), (sig.name, raw)


def test_the_codec_receives_through_it_and_a_foreign_layout_through_cantools() -> None:
    codec = FsCodec()
    for spec in codec.rx_specs.values():
        assert isinstance(getattr(spec.decode, "__self__", None), FrameUnpacker)
    # a big-endian signal: the unpacker refuses the layout, the codec decodes it through cantools itself
    db = cantools.database.load_string(
        'VERSION ""\nBU_: A\nBO_ 100 BE: 8 A\n SG_ X : 7|16@0+ (0.5,0) [0|1000] "" A\n'
        ' SG_ MODE : 16|3@1+ (1,0) [0|7] "" A\n'
        ' SG_ COUNTER : 48|4@1+ (1,0) [0|15] "" A\n SG_ CHECKSUM : 56|8@1+ (1,0) [0|255] "" A\n'
        'VAL_ 100 MODE 0 "OFF" 1 "ON" 2 "AUTO" ;\n')
    msg = db.get_message_by_name("BE")
    with pytest.raises(ValueError, match="little-endian integer signals only"):
        FrameUnpacker(msg)
    foreign = FsCodec(db=db, rx=("BE",), tx=("BE",))
    data = foreign.encode_data("BE", {"X": 300.5, "MODE": 2}, 3)
    name, signals = foreign.check(100, data)
    assert name == "BE" and signals["X"] == 300.5 and signals == _cantools(msg, bytes(data))
    assert type(signals["MODE"]) is int and signals["MODE"] == 2      # the number, not the value name


def test_a_float_signal_is_refused() -> None:
    db = cantools.database.load_string(
        'VERSION ""\nBU_: A\nBO_ 100 F: 8 A\n SG_ X : 0|32@1- (1,0) [0|0] "" A\nSIG_VALTYPE_ 100 X : 1;\n')
    with pytest.raises(ValueError, match="little-endian integer signals only"):
        FrameUnpacker(db.get_message_by_name("F"))


def test_an_offset_a_fraction_and_value_names_decode_as_cantools_does() -> None:
    """Our DBC has no offset; a foreign little-endian layout with one (and a signal with value names,
    decoded to its number) through the unpacker and through the codec's cantools path, both cantools'."""
    db = cantools.database.load_string(
        'VERSION ""\nBU_: A\nBO_ 100 T: 8 A\n SG_ TEMP : 0|12@1- (0.5,-40) [-1064|983.5] "C" A\n'
        ' SG_ MODE : 12|3@1+ (1,0) [0|7] "" A\n SG_ K : 16|8@1+ (2,3) [3|513] "" A\n'
        ' SG_ COUNTER : 48|4@1+ (1,0) [0|15] "" A\n SG_ CHECKSUM : 56|8@1+ (1,0) [0|255] "" A\n'
        'VAL_ 100 MODE 0 "OFF" 1 "ON" 2 "AUTO" ;\n')
    msg = db.get_message_by_name("T")
    unpack = FrameUnpacker(msg).unpack
    for raw in range(0, 1 << 16, 7):
        data = raw.to_bytes(8, "little")
        got, want = unpack(data), _cantools(msg, data)
        assert got == want and type(got["MODE"]) is int and type(got["K"]) is int, (raw, got, want)
    assert unpack((100).to_bytes(8, "little"))["TEMP"] == 100 * 0.5 - 40
