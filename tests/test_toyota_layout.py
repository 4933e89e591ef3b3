"""The RAV4 TSS2 layouts come from the pinned opendbc and produce the study's frames byte for byte."""

from __future__ import annotations

from importlib import metadata

import cantools
import pytest

from fs_ecu.can.motorola import MotorolaLayout
from fs_ecu.can.opendbc_dbc import OPENDBC_VERSION, merged_database, opendbc_text
from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import checksum_ok, toyota_checksum
from fs_ecu.vehicles.toyota_rav4_tss2.txchannel import ToyotaTxChannel
from toyota_helpers import USED, layout_digest

#: the layouts of opendbc 0.3.1 that the interface, the HIL and the decoder use: a change of any
#: ID, length, start bit, width, order, sign, scale or offset fails here (re-check the car, then update)
LAYOUT_SHA256 = "372e5a90a1c5d423c9b4faf33da269697772fc64daafef0288462bf72f9fca46"
GOLDEN = {-1.0: "fc 18 61 c0 00 00 00 83", 0.5: "01 f4 61 c0 00 00 00 64", 0.0: "00 00 61 c0 00 00 00 6f"}


def test_pinned_opendbc_version_is_installed() -> None:
    assert metadata.version("opendbc") == OPENDBC_VERSION == "0.3.1"


def test_used_layouts_are_pinned() -> None:
    assert layout_digest() == LAYOUT_SHA256


def test_layout_digest_sees_a_moved_bit() -> None:
    db = merged_database(PT_DBC, RADAR_DBC)
    sig = db.get_message_by_name("ACC_CONTROL").get_signal_by_name("PERMIT_BRAKING")
    old = sig.start
    try:
        sig.start = old - 1
        assert layout_digest() != LAYOUT_SHA256
    finally:
        sig.start = old
    assert layout_digest() == LAYOUT_SHA256


@pytest.mark.parametrize("accel", sorted(GOLDEN))
def test_acc_control_golden_frames(accel: float) -> None:
    ch = ToyotaTxChannel(merged_database(PT_DBC, RADAR_DBC).get_message_by_name("ACC_CONTROL"))
    msg = ch.frame({"ACCEL_CMD": accel, "PERMIT_BRAKING": 1, "RELEASE_STANDSTILL": 1, "ACC_TYPE": 1,
                    "ALLOW_LONG_PRESS": 1, "MINI_CAR": 1})
    assert msg.arbitration_id == 0x343 and msg.data.hex(" ") == GOLDEN[accel]


def test_speed_golden_frame() -> None:
    lay = MotorolaLayout(merged_database(PT_DBC, RADAR_DBC).get_message_by_name("SPEED"))
    data = lay.pack({"SPEED": 72.0})
    data[-1] = toyota_checksum(0xB4, data)
    assert data.hex(" ") == "00 00 00 00 00 1c 20 f8"
    assert checksum_ok(0xB4, data) and not checksum_ok(0xB4, data[:-1] + b"\x00")


def test_packer_matches_cantools_for_every_used_message() -> None:
    """Our compiled layout against cantools' own encode/decode of the same opendbc text."""
    db = cantools.database.load_string(opendbc_text(PT_DBC) , database_format="dbc", strict=False)
    radar = cantools.database.load_string(opendbc_text(RADAR_DBC), database_format="dbc", strict=False)
    for name in USED:
        msg = (radar if name.startswith("TRACK") else db).get_message_by_name(name)
        lay = MotorolaLayout(msg)
        values = {}
        for i, s in enumerate(msg.signals):
            if s.name == "CHECKSUM":
                values[s.name] = 0
                continue
            hi = (1 << (s.length - (1 if s.is_signed else 0))) - 1
            raw = (37 * (i + 3)) % (hi + 1)
            values[s.name] = raw * s.scale + s.offset
        ours = lay.pack(values)
        theirs = msg.encode(values, strict=False, scaling=True)
        assert bytes(ours) == bytes(theirs), name
        back = lay.unpack(ours)
        for k, v in back.items():
            assert v == pytest.approx(values[k]), (name, k)


def test_steering_lka_counter_rolls_over_six_bits() -> None:
    ch = ToyotaTxChannel(merged_database(PT_DBC, RADAR_DBC).get_message_by_name("STEERING_LKA"))
    seen = []
    for _ in range(70):
        msg = ch.frame({"SET_ME_1": 1, "STEER_REQUEST": 0, "STEER_TORQUE_CMD": 0, "LKA_STATE": 0})
        assert len(msg.data) == 5 and checksum_ok(0x2E4, msg.data)
        seen.append((msg.data[0] >> 1) & 0x3F)
        ch.commit()
    assert seen[:3] == [0, 1, 2] and seen[63] == 63 and seen[64] == 0


def test_constant_frames_packed_once_per_counter_are_the_packed_frames() -> None:
    # the keep-alive frames come from a per-counter cache when given read-only signals: byte for byte
    # what packing each time gives, over a full counter cycle and after the mapping changes
    from types import MappingProxyType

    msg = merged_database(PT_DBC, RADAR_DBC).get_message_by_name("STEERING_LKA")
    cached, packed = ToyotaTxChannel(msg), ToyotaTxChannel(msg)
    sig = {"SET_ME_1": 1, "STEER_REQUEST": 0, "STEER_TORQUE_CMD": 0, "LKA_STATE": 0}
    ro = MappingProxyType(dict(sig))
    for k in range(140):
        if k == 100:                                 # another constant mapping: the cache follows it
            sig = {**sig, "LKA_STATE": 5}
            ro = MappingProxyType(dict(sig))
        a, b = cached.frame(ro), packed.frame(sig)
        assert bytes(a.data) == bytes(b.data), k
        cached.commit()
        packed.commit()


def test_no_hand_written_toyota_layout_ships() -> None:
    from pathlib import Path
    dbc_dir = Path(__file__).resolve().parents[1] / "dbc"
    assert sorted(p.name for p in dbc_dir.glob("*.dbc")) == ["fs_ecu.dbc"]
