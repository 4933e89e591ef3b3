"""The car's frames: packed with the ECU's FramePacker, byte-for-byte what cantools' strict encode makes."""

from __future__ import annotations

import copy
import math

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.can.codec import EncodeError, FsCodec
from hil.car_codec import CarCodec
from hil.vehicle_side import BusPair, FsVehicleSide

TX = FsVehicleSide.TX
SIGNALS = {
    "EGO_SPEED": st.fixed_dictionaries({"SPEED": st.floats(0, 70) | st.integers(0, 70)}),
    "RADAR_LEAD": st.fixed_dictionaries({"LEAD_GAP": st.floats(0, 300), "LEAD_REL_SPEED": st.floats(-50, 50),
                                         "LEAD_VALID": st.integers(0, 1) | st.booleans()}),
}


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_car_frames_equal_the_cantools_codec_frame_by_frame(data) -> None:
    # the same stream through both codecs: same bytes, same counters, same CRC, frame after frame
    car, ref = CarCodec(rx=(), tx=TX), FsCodec(rx=(), tx=TX)
    for _ in range(data.draw(st.integers(1, 20))):
        name = data.draw(st.sampled_from(TX))
        sigs = data.draw(SIGNALS[name])
        t = data.draw(st.floats(0, 2000))
        got, want = car.encode(name, sigs, t), ref.encode(name, sigs, t)
        assert bytes(got.data) == bytes(want.data)
        assert (got.arbitration_id, got.is_extended_id, got.timestamp, got.dlc) == \
            (want.arbitration_id, want.is_extended_id, want.timestamp, want.dlc)


def test_the_car_sides_first_frames_are_the_dbcs() -> None:
    # what the demo replay's car sends first (its bus log); fails if the car's frames change
    side = FsVehicleSide(can.Bus(interface="virtual", channel="car-codec-golden"))
    try:
        frames = [side.ego_frame(12.0, 0.0), side.radar_frame(22.0, 0.0, 1, 0.0), side.ego_frame(12.0, 0.02),
                  side.radar_frame(22.0, -0.01, 1, 0.05), side.radar_frame(0.0, 0.0, 0, 0.1)]
    finally:
        side.bus.shutdown()
    assert [f.data.hex(" ").upper() for f in frames] == [
        "B0 04 00 00 00 00 00 86", "98 08 00 00 01 00 00 A5", "B0 04 00 00 00 00 01 9B", "98 08 FF FF 01 00 01 F1",
        "00 00 00 00 00 00 02 D0"]


@pytest.mark.parametrize("sigs", [{"SPEED": 70.5}, {"SPEED": -0.1}, {"SPEED": math.nan}, {"SPEED": math.inf},
                                  {}, {"SPEED": 1.0, "OTHER": 2.0}, {"SPEED": "fast"}])
def test_a_frame_the_dbc_refuses_is_refused_as_cantools_refuses_it(sigs) -> None:
    car, ref = CarCodec(rx=(), tx=TX), FsCodec(rx=(), tx=TX)
    with pytest.raises(EncodeError) as want:
        ref.encode("EGO_SPEED", sigs)
    with pytest.raises(EncodeError) as got:
        car.encode("EGO_SPEED", sigs)
    assert str(got.value) == str(want.value)


def test_what_the_bus_delivers_is_a_plain_copy_of_the_car_frame() -> None:
    with BusPair.open(prefix="car-codec", preserve_timestamps=True) as buses:
        side = FsVehicleSide(buses.car)
        sent = side.send_radar(30.5, -1.25, 1, 0.05)
        got = buses.ecu.recv(timeout=1.0)
    assert sent is not None and got is not None
    assert type(got) is can.Message and type(got.data) is bytearray
    assert (got.arbitration_id, got.data, got.dlc, got.is_extended_id, got.timestamp) == \
        (sent.arbitration_id, sent.data, 8, False, 0.05)
    dup = copy.deepcopy(sent)
    assert type(dup) is can.Message and dup.equals(sent) and dup.data is not sent.data
    sent.data[0] ^= 0xFF                      # each receiver's copy is its own
    assert got.data != sent.data and dup.data != sent.data
