"""Vectorized bit extraction against cantools' own decoder, for every signal of both DBCs and
for random Intel/Motorola, signed/unsigned, scaled layouts."""

from __future__ import annotations

import cantools
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from fs_ecu.can.dbc import dbc_path, load_dbc
from fs_ecu.logs.decode import get_profile
from fs_ecu.logs.decode.layout import LayoutError, MessageLayout


def _db(name):
    """fs_ecu's own DBC file, or a decode profile's (opendbc) database."""
    return load_dbc(dbc_path(name)) if name.endswith(".dbc") else get_profile(name).db


@pytest.mark.parametrize("dbc", ["fs_ecu.dbc", "toyota_rav4_tssp", "toyota_rav4_tss2"])
def test_every_shipped_signal_matches_cantools(dbc):
    db = _db(dbc)
    rng = np.random.default_rng(7)
    data = rng.integers(0, 256, (300, 8), dtype=np.uint8)
    # our DBC: every message; opendbc's: the messages the profile decodes
    msgs = db.messages if dbc.endswith(".dbc") else [db.get_message_by_name(n) for n in get_profile(dbc).messages]
    for msg in msgs:
        got = MessageLayout.from_cantools(msg).decode(data)
        for i in range(0, 300, 7):
            want = msg.decode(bytes(data[i]), decode_choices=False, scaling=True, allow_truncated=True)
            for name, v in want.items():
                assert got[name][i] == pytest.approx(v, abs=1e-9), (msg.name, name)


def test_hand_computed_frames():
    db = _db("toyota_rav4_tssp")
    speed = MessageLayout.from_cantools(db.get_message_by_name("SPEED"))
    frame = np.frombuffer(bytes.fromhex("000000001D0B7A5E"), np.uint8).reshape(1, 8)
    # SPEED: Motorola start 47 = byte 5 bit 7, 16 bits -> bytes 5..6 = 0x0B7A = 2938 -> 29.38 km/h
    assert speed.decode(frame)["SPEED"][0] == pytest.approx(29.38)
    track = MessageLayout.from_cantools(db.get_message_by_name("TRACK_A_2"))
    f = np.frombuffer(bytes.fromhex("8D149807E0F8B9ED"), np.uint8).reshape(1, 8)
    v = {k: x[0] for k, x in track.decode(f).items()}
    # LONG_DIST: bytes 1..2 = 0x1498, top 15 bits = 0x1498 >> 1 = 2636 -> 26.36 m
    assert v["LONG_DIST"] == pytest.approx(26.36)
    # LAT_DIST: byte 3 + top 3 bits of byte 4: (0x07E0 >> 5) = 63 -> 2.52 m
    assert v["LAT_DIST"] == pytest.approx(2.52)
    # REL_SPEED: byte 5 + high nibble of byte 6: 0xF8B = 3979 -> 3979 - 4096 = -117 -> -2.925 m/s
    assert v["REL_SPEED"] == pytest.approx(-2.925)
    assert v["VALID"] == 1                         # byte 6 bit 0 of 0xB9


_LAYOUTS = st.tuples(st.integers(0, 63), st.integers(1, 32), st.booleans(), st.booleans(),
                     st.sampled_from([1.0, 0.01, 0.025, 0.5]), st.sampled_from([0.0, -67.67, 10.0]))


@settings(max_examples=60, deadline=None)
@given(_LAYOUTS, st.binary(min_size=8 * 16, max_size=8 * 16))
def test_random_layouts_match_cantools(layout, payload):
    start, length, motorola, signed, scale, offset = layout
    order = "big_endian" if motorola else "little_endian"
    sig = cantools.database.can.Signal("S", start=start, length=length, byte_order=order, is_signed=signed,
                                       conversion=cantools.database.conversion.BaseConversion.factory(scale, offset))
    try:
        msg = cantools.database.can.Message(0x123, "M", 8, [sig], strict=True)
    except Exception:
        assume(False)                              # layout does not fit in 8 bytes: cantools refuses too
    try:
        lay = MessageLayout.from_cantools(msg)
    except LayoutError:
        pytest.fail(f"valid layout refused: {layout}")
    data = np.frombuffer(payload, np.uint8).reshape(16, 8)
    got = lay.decode(data)["S"]
    for i in range(16):
        want = msg.decode(bytes(data[i]), decode_choices=False, scaling=True)["S"]
        assert got[i] == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_unsupported_signals_are_refused_by_name():
    conv = cantools.database.conversion.BaseConversion.factory(1.0, 0.0, is_float=True)
    sig = cantools.database.can.Signal("F", start=0, length=32, conversion=conv)
    msg = cantools.database.can.Message(0x10, "M", 8, [sig])
    with pytest.raises(LayoutError, match="F"):
        MessageLayout.from_cantools(msg)
