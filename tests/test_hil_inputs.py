"""HIL inputs: drive CSVs, CAN logs, synthetic drives, lead reconstruction, log playback."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from hil.cli import main as hil_main
from fs_ecu.logs.drive import read_drive_csv as load_drive_csv
from hil.drives import DriveError, load_drive, load_drive_canlog
from hil.harness import ReplayOptions, resolve_ecu, run_replay
from hil.lead import LeadTrajectory, ego_position, segment_drive
from hil.play import play_log
from hil.synthetic import BUILTIN, builtin_drive

HEADER = "t_s,ego_speed_mps,lead_gap_m,rel_speed_mps,ego_accel_mps2\n"


def test_drive_csv_roundtrip_and_errors(tmp_path):
    good = tmp_path / "d.csv"
    good.write_text(HEADER + "0.0,10.0,20,0.5,0\n1.0,10.5,,,0.1\n2.0,11.0,21,-0.2,0\n")
    d = load_drive_csv(good)
    assert d.t.tolist() == [0.0, 1.0, 2.0] and math.isnan(d.gap[1]) and d.gap_resolution == 1.0
    cases = {
        "t_s,ego_speed_mps\n0,1\n": "missing column",
        HEADER + "0,1,5,0,0\n0,1,5,0,0\n": "strictly increasing",
        HEADER + "0,1,5,,0\n1,1,5,0,0\n": "both present or both empty",
        HEADER + "0,abc,5,0,0\n1,1,5,0,0\n": "line 2: column 'ego_speed_mps' is not a number",
        HEADER + "0,1,-3,0,0\n1,1,5,0,0\n": "gap must be >= 0",
        HEADER + "0,1,5,0,0\n": "at least 2",
    }
    for i, (text, msg) in enumerate(cases.items()):
        p = tmp_path / f"bad{i}.csv"
        p.write_text(text)
        with pytest.raises(DriveError, match=msg):
            load_drive_csv(p)
    with pytest.raises(DriveError, match="no such file"):
        load_drive(tmp_path / "missing.csv")


def test_builtin_drives_are_deterministic_and_cover_the_scenarios():
    assert {"demo", "stop_and_go", "hard_brake", "cut_in", "lead_lost"} <= set(BUILTIN)
    from hil.synthetic import _SCENARIOS, simulate_human
    again = simulate_human(_SCENARIOS["cut_in"])
    first = builtin_drive("cut_in")
    assert np.array_equal(first.gap, again.gap) and np.array_equal(first.ego_speed, again.ego_speed)
    sg = builtin_drive("stop_and_go")
    assert (sg.ego_speed + sg.rel_speed).min() < 0.5 and sg.ego_speed.max() > 11.0   # the wave stops the lead
    ll = builtin_drive("lead_lost")
    assert np.isnan(ll.gap[(ll.t >= 30) & (ll.t < 38)]).all() and not np.isnan(ll.gap[ll.t < 30]).any()


def test_lead_reconstruction_matches_the_recording():
    d = builtin_drive("cut_in")
    lead = LeadTrajectory(d)
    assert len(segment_drive(d)) == 2          # the cut-in is a jump: a new target
    present, visible, pos, spd, veh = lead.sample(d.t)
    gap = pos - ego_position(d)
    assert np.nanmax(np.abs(gap - d.gap)) < 0.05
    assert np.nanmax(np.abs(spd - (d.ego_speed + d.rel_speed))) < 0.05
    assert set(np.unique(veh)) == {0, 1}
    # between samples: position and speed agree (speed is the derivative of position)
    tq = np.arange(d.t[0], d.t[-1], 0.01)
    _, _, p, v, vid = lead.sample(tq)
    same = vid[1:] == vid[:-1]
    assert np.max(np.abs(np.diff(p)[same] / 0.01 - 0.5 * (v[1:] + v[:-1])[same])) < 0.05


def test_lost_lead_is_bridged_as_the_same_hidden_vehicle():
    d = builtin_drive("lead_lost")
    lead = LeadTrajectory(d)
    assert len(lead.segments) == 2 and len(lead.bridges) == 1
    present, visible, pos, spd, veh = lead.sample(np.array([25.0, 34.0, 45.0]))
    assert present.all() and visible.tolist() == [True, False, True] and veh.tolist() == [0, 0, 0]
    assert 11.0 < spd[1] < 18.5          # slowing down while hidden


def test_real_drive_reconstruction(shared_data):
    d = load_drive(shared_data / "rav4_drive_2020-07-08_1hz.csv")
    assert d.gap_resolution == 1.0 and d.duration > 1600
    lead = LeadTrajectory(d)
    assert len(lead.segments) > 30 and lead.bridges
    present, visible, pos, spd, veh = lead.sample(d.t)
    err = np.abs(pos - ego_position(d) - d.gap)
    assert np.nanpercentile(err, 90) < 1.0     # within the whole-metre quantisation


def test_bus_log_of_a_replay_reads_back_as_a_drive_and_plays(tmp_path):
    log = tmp_path / "replay.log"
    drive = builtin_drive("hard_brake").excerpt(20, 30)
    res = run_replay(drive, resolve_ecu("paper"), ReplayOptions(log_path=str(log)))
    frames = list(can.LogReader(str(log)))
    ids = [f.arbitration_id for f in frames]
    assert ids.count(0x0C0) == res.frames["to_ecu"]["sent"]["EGO_SPEED"]
    assert ids.count(0x1A0) == res.frames["from_ecu"]["sent"]["CRUISE_CMD"]
    # the log is a recorded drive in the fs_ecu DBC format: the simulated ego and its radar
    back = load_drive_canlog(log)
    assert back.t.size == res.frames["to_ecu"]["sent"]["RADAR_LEAD"]
    assert back.info["rejected"].get("counter", 0) == 0
    k = np.searchsorted(res.trace["t"], 25.0 - 20.0 + res.trace["t"][0])
    assert abs(back.ego_speed[np.searchsorted(back.t, 5.0)] - res.trace["v"][k]) < 0.1
    assert isinstance(load_drive(str(log)).gap, np.ndarray)

    # fs-hil play: the same frames on a bus, in order, faster than real time
    rx = can.Bus(interface="virtual", channel="play-test", receive_own_messages=False)
    tx = can.Bus(interface="virtual", channel="play-test", receive_own_messages=False)
    try:
        stats = play_log(log, tx, speed=20.0)
        got = []
        while (m := rx.recv(timeout=0)) is not None:
            got.append(m.arbitration_id)
    finally:
        rx.shutdown()
        tx.shutdown()
    assert stats.sent == len(frames) and stats.errors == 0 and got == ids
    assert 10.0 * 0.9 < stats.log_span_s < 10.0 * 1.1
    assert stats.wall_s < 10.0 / 20.0 * 2 + 0.5        # ~0.5 s at 20x; never the recorded 10 s


def test_play_keeps_original_timing_at_speed_1(tmp_path):
    log = tmp_path / "short.asc"
    with can.Logger(str(log)) as writer:
        for i in range(5):
            writer.on_message_received(can.Message(timestamp=100.0 + 0.1 * i, arbitration_id=0x0C0,
                                                   data=bytes(8), is_extended_id=False))
    bus = can.Bus(interface="virtual", channel="play-timing")
    try:
        stats = play_log(log, bus, speed=1.0)
    finally:
        bus.shutdown()
    assert stats.sent == 5 and 0.38 <= stats.wall_s < 1.5


def test_cli_play_and_drives(tmp_path, capsys):
    assert hil_main(["drives"]) == 0
    assert "stop_and_go" in capsys.readouterr().out
    assert hil_main(["play", str(tmp_path / "nope.log")]) == 2
    assert "no such CAN log" in capsys.readouterr().err


def test_raw_vehicle_log_is_a_drive_via_logdecode(shared_data):
    """The 2017 RAV4 candump (Toyota DBC, not ours) falls back to fs_ecu.logs.decode and replays."""
    d = load_drive(shared_data / "rav4_2017_tssp_60s.candump.log")
    assert "fs_ecu.logs.decode" in d.description and 55 < d.duration < 61
    assert d.has_lead.mean() > 0.9 and 5.0 < d.ego_speed.max() < 30.0
    res = run_replay(d.excerpt(0, 20), resolve_ecu("paper"))
    assert res.frames["lost"] == 0 and res.sim_s > 19.0
