"""The transmit-path FramePacker produces exactly the bytes of the cantools-based codec."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.can.codec import EncodeError, FsCodec
from fs_ecu.can.packer import FramePacker

CODEC = FsCodec(tx=("CRUISE_CMD", "ECU_STATUS", "EGO_SPEED", "RADAR_LEAD"))
PACKERS = {n: FramePacker(s.msg) for n, s in CODEC.tx_specs.items()}

SIGNALS = {
    "CRUISE_CMD": st.fixed_dictionaries({"SPEED_CMD": st.floats(0, 60), "ENGAGED": st.integers(0, 1),
                                         "REGION": st.integers(0, 3), "GUARD_STATE": st.integers(0, 5)}),
    "ECU_STATUS": st.fixed_dictionaries({"STATE": st.integers(0, 3), "FAULT": st.integers(0, 4095),
                                         "GUARD_VALUE": st.floats(-327.68, 327.67), "TABLE_ID": st.integers(0, 65535), "INHIBIT": st.integers(0, 6)}),
    "EGO_SPEED": st.fixed_dictionaries({"SPEED": st.floats(0, 70)}),
    "RADAR_LEAD": st.fixed_dictionaries({"LEAD_GAP": st.floats(0, 300), "LEAD_REL_SPEED": st.floats(-50, 50),
                                         "LEAD_VALID": st.integers(0, 1)}),
}


@pytest.mark.parametrize("name", list(SIGNALS))
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_packer_matches_codec_bytes(name, data) -> None:
    sigs = data.draw(SIGNALS[name])
    counter = data.draw(st.integers(0, 40))
    assert PACKERS[name].pack(sigs, counter) == CODEC.encode_data(name, sigs, counter)


@pytest.mark.parametrize("bad", [61.0, -0.5, math.nan, math.inf])
def test_packer_refuses_out_of_range(bad) -> None:
    with pytest.raises(EncodeError, match="SPEED_CMD"):
        PACKERS["CRUISE_CMD"].pack({"SPEED_CMD": bad, "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0}, 0)
    with pytest.raises(EncodeError, match="missing signal REGION"):
        PACKERS["CRUISE_CMD"].pack({"SPEED_CMD": 1.0, "ENGAGED": 0, "GUARD_STATE": 0}, 0)


def test_a_sent_frame_reaches_a_virtual_bus_receiver_as_a_plain_message_with_its_own_data() -> None:
    """SentFrame's one-call deep copy: what python-can's virtual bus hands each receiver."""
    import copy

    import can

    from fs_ecu.can.frame import SentFrame
    from fs_ecu.can.tx_channel import TxChannel

    channel = TxChannel(CODEC.tx_specs["CRUISE_CMD"].msg)
    frame = channel.frame({"SPEED_CMD": 12.34, "ENGAGED": 1, "REGION": 2, "GUARD_STATE": 0}, 5.0)
    assert isinstance(frame, SentFrame)
    dup = copy.deepcopy(frame)
    assert type(dup) is can.Message and dup.equals(frame, timestamp_delta=None)
    assert dup.data == frame.data and dup.data is not frame.data
    with can.Bus("sent-frame-test", interface="virtual") as tx, can.Bus("sent-frame-test", interface="virtual") as rx:
        tx.send(frame)
        got = rx.recv(timeout=1.0)
    assert got is not None and type(got) is can.Message and bytes(got.data) == bytes(frame.data)
    assert got.arbitration_id == frame.arbitration_id == 0x1A0 and got.data is not frame.data
