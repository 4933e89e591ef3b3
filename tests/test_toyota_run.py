"""`fs-ecu run --vehicle toyota_rav4_tss2`: the interface's filters, the merged radar bus (--radar-channel)."""

from __future__ import annotations

import can

from fs_ecu.can.merged_bus import MergedBus
from fs_ecu.cli import main as ecu_main
from fs_ecu.vehicles import default_profile, make_interface
from fs_ecu.model.config import load_config
from hil.vehicle_side import virtual_channel
from toyota_helpers import Car


def test_filters_are_the_interfaces_inputs() -> None:
    itf = make_interface("toyota_rav4_tss2", load_config(default_profile("toyota_rav4_tss2")))
    ids = {f["can_id"] for f in itf.can_filters()}
    assert ids == {0x0B4, 0x0AA, 0x1D2, 0x1D3, 0x226, 0x260} | set(range(0x180, 0x190))


def test_merged_bus_reads_both_and_sends_on_the_car_bus() -> None:
    car_ch, radar_ch = virtual_channel("car"), virtual_channel("radar")
    car_peer, radar_peer = can.Bus(interface="virtual", channel=car_ch), can.Bus(interface="virtual", channel=radar_ch)
    merged = MergedBus(can.Bus(interface="virtual", channel=car_ch), can.Bus(interface="virtual", channel=radar_ch))
    try:
        car = Car()
        car_peer.send(car.frame("SPEED", SPEED=36.0))
        radar_peer.send(car.frame("TRACK_A_0", LONG_DIST=30.0, VALID=1))
        got = {merged.recv(timeout=0.5).arbitration_id for _ in range(2)}
        assert got == {0x0B4, 0x180}
        assert merged.recv(timeout=0.05) is None
        merged.send(can.Message(arbitration_id=0x343, data=bytes(8), is_extended_id=False))
        assert car_peer.recv(timeout=0.5).arbitration_id == 0x343 and radar_peer.recv(timeout=0.05) is None
    finally:
        merged.shutdown()
        car_peer.shutdown()
        radar_peer.shutdown()


def test_run_with_a_radar_channel(capsys) -> None:
    rc = ecu_main(["run", "--vehicle", "toyota_rav4_tss2", "--interface", "virtual", "--channel", virtual_channel("c"),
                   "--radar-channel", virtual_channel("r"), "--duration", "0.3"])
    err = capsys.readouterr().err
    assert rc == 0 and "vehicle=toyota_rav4_tss2 profile=toyota_rav4_tss2" in err and '"ACC_CONTROL"' in err
    assert ecu_main(["run", "--vehicle", "nope", "--interface", "virtual", "--channel", "x", "--duration", "0.1"]) == 2


def test_run_without_a_radar_channel_is_a_clear_error(capsys) -> None:
    rc = ecu_main(["run", "--vehicle", "toyota_rav4_tss2", "--interface", "virtual", "--channel", virtual_channel("c"),
                   "--duration", "0.3"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "--radar-channel" in err, err


def test_run_takes_the_radar_channel_from_the_can_config(tmp_path, capsys) -> None:
    cfg = tmp_path / "can.ini"
    cfg.write_text(f"[default]\ninterface = virtual\nchannel = {virtual_channel('c')}\n"
                   f"radar_channel = {virtual_channel('r')}\n")
    rc = ecu_main(["run", "--vehicle", "toyota_rav4_tss2", "--can-config", str(cfg), "--duration", "0.3"])
    err = capsys.readouterr().err
    assert rc == 0 and '"ACC_CONTROL"' in err, err
    # a vehicle with one bus refuses a radar channel on the command line
    assert ecu_main(["run", "--interface", "virtual", "--channel", virtual_channel("c"), "--radar-channel", "r",
                     "--duration", "0.1"]) == 2


def test_merged_bus_takes_each_id_from_its_own_bus_only() -> None:
    car_ch, radar_ch = virtual_channel("car"), virtual_channel("radar")
    car_peer, radar_peer = can.Bus(interface="virtual", channel=car_ch), can.Bus(interface="virtual", channel=radar_ch)
    itf = make_interface("toyota_rav4_tss2", load_config(default_profile("toyota_rav4_tss2")))
    merged = MergedBus(can.Bus(interface="virtual", channel=car_ch), can.Bus(interface="virtual", channel=radar_ch),
                       channels=("pt", "radar"), secondary_ids=itf.radar_ids)
    try:
        car = Car()
        radar_peer.send(car.frame("PCM_CRUISE", CRUISE_ACTIVE=1, GAS_RELEASED=1, CRUISE_STATE=8))   # wrong bus
        car_peer.send(car.frame("TRACK_A_0", LONG_DIST=30.0, VALID=1))                            # wrong bus
        car_peer.send(car.frame("SPEED", SPEED=36.0))
        radar_peer.send(car.frame("TRACK_A_1", LONG_DIST=40.0, VALID=1))
        got = {(m.arbitration_id, m.channel) for m in (merged.recv(timeout=0.5), merged.recv(timeout=0.5))}
        assert got == {(0x0B4, car_ch), (0x181, radar_ch)}
        assert merged.recv(timeout=0.05) is None and merged.wrong_bus == 2
    finally:
        merged.shutdown()
        car_peer.shutdown()
        radar_peer.shutdown()
