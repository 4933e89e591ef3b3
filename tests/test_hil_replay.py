"""Closed-loop HIL replay against the real EcuNode: determinism, frame accounting, fail-safe, collisions."""

from __future__ import annotations

import json

from dataclasses import replace

import numpy as np
import pytest

from hil.cli import main as hil_main
from hil.drives import load_drive
from hil.harness import HarnessError, ReplayOptions, resolve_ecu, run_replay
from hil.metrics import replay_metrics
from hil.report import format_table, run_comparison
from hil.sensors import RadarModel
from hil.synthetic import builtin_drive


def _trace_equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


def test_lockstep_is_bit_identical_with_noise_and_corruption():
    drive = builtin_drive("cut_in")
    opt = ReplayOptions(radar=RadarModel(gap_quant=0.1, gap_noise=0.3, rel_noise=0.1), corrupt_prob=0.01, seed=7)
    runs = [run_replay(drive, resolve_ecu("paper"), opt) for _ in range(2)]
    m = [replay_metrics(r, drive) for r in runs]
    for x in m:
        x.pop("wall_s"), x.pop("sim_per_wall")
    assert m[0] == m[1]
    assert _trace_equal(runs[0].trace, runs[1].trace)
    assert runs[0].events == runs[1].events
    assert runs[0].frames == runs[1].frames
    # and the seed matters: another seed is another noise draw
    other = run_replay(drive, resolve_ecu("paper"), ReplayOptions(radar=opt.radar, corrupt_prob=0.01, seed=8))
    assert not np.array_equal(other.trace["v"], runs[0].trace["v"])


def test_every_frame_is_received_or_counted_as_rejected():
    drive = builtin_drive("stop_and_go").excerpt(0, 60)
    res = run_replay(drive, resolve_ecu("paper"), ReplayOptions(corrupt_prob=0.02, seed=3))
    fr = res.frames
    to_ecu, from_ecu = fr["to_ecu"], fr["from_ecu"]
    # 60 s: EGO_SPEED at 50 Hz, RADAR_LEAD at 20 Hz, both sent on the first tick too
    assert to_ecu["sent"] == {"EGO_SPEED": 3001, "RADAR_LEAD": 1201}
    assert to_ecu["corrupted"] > 20
    assert to_ecu["rejected_total"] >= to_ecu["corrupted"]         # a flipped bit always fails the CRC
    assert to_ecu["rejected"]["checksum"] == to_ecu["corrupted"]
    assert to_ecu["sent_total"] == to_ecu["accepted_total"] + to_ecu["rejected_total"]
    assert to_ecu["lost"] == 0
    # the ECU side: CRUISE_CMD at 20 Hz + ECU_STATUS at 10 Hz + the two shutdown frames
    assert from_ecu["sent"] == {"CRUISE_CMD": 1201 + 1, "ECU_STATUS": 601 + 1}
    assert from_ecu["sent_total"] == from_ecu["accepted_total"] + from_ecu["rejected_total"]
    assert from_ecu["lost"] == 0 and fr["lost"] == 0
    assert fr["sent"] == fr["received"] + fr["rejected"]
    assert res.ecu_stats["codec"]["accepted"]["RADAR_LEAD"] + res.ecu_stats["codec"]["accepted"]["EGO_SPEED"] \
        == to_ecu["accepted_total"]


def test_radar_dropout_puts_the_ecu_in_fail_safe_and_it_recovers():
    drive = builtin_drive("cut_in").excerpt(0, 30)
    opt = ReplayOptions(radar=RadarModel(dropouts=((12.0, 13.0),)))
    res = run_replay(drive, resolve_ecu("paper"), opt)
    ev = [(e["event"], e["t"]) for e in res.events]
    fs = [t for name, t in ev if name == "fail_safe"]
    back = [t for name, t in ev if name == "re_engaged"]
    assert len(fs) == 1 and 12.0 < fs[0] < 12.5, ev
    assert len(back) == 1 and 13.0 < back[0] < 14.5, ev
    tr = res.trace
    during = (tr["t"] > 12.3) & (tr["t"] < 13.0)
    after = tr["t"] > 14.5
    assert np.all(tr["engaged"][during] == 0) and np.all(tr["ecu_state"][during] == 2)
    assert np.all(tr["engaged"][after] == 1) and np.all(tr["ecu_state"][after] == 1)
    # fail-safe ramps SPEED_CMD down at ecu.failsafe_decel (2 m/s^2) from where it was
    cmd = tr["v_cmd"][during]
    assert np.all(np.diff(cmd) <= 1e-9) and cmd[0] - cmd[-1] > 0.8
    trans = res.ecu_stats["core"]["transitions"]
    assert trans["ACTIVE->FAIL_SAFE"] == 1 and trans["FAIL_SAFE->ACTIVE"] == 1, trans
    m = replay_metrics(res, drive)
    assert m["failsafe_events"] == 1 and m["collisions"] == 0 and m["frames_lost"] == 0


def test_collision_in_the_plant_is_detected_and_reported():
    # the original FollowerStopper at ~5 m behind a lead braking at 9 m/s^2 from 30 m/s, no guard
    drive = builtin_drive("emergency_brake")
    setup = resolve_ecu("original_distance", "none", allow_unverified=True)
    assert setup.table is None and setup.allow_unverified
    res = run_replay(drive, setup)
    coll = [e for e in res.events if e["event"] == "collision"]
    assert len(coll) == 1 and not coll[0]["at_acquisition"] and coll[0]["closing_speed"] > 1.0
    m = replay_metrics(res, drive)
    assert m["collisions"] == 1 and m["min_gap_m"] < 0 and m["collision_time_s"] > 0
    # the harness keeps the contact physical: the gap the plant saw is <= 0 right there
    k = np.searchsorted(res.trace["t"], coll[0]["t"])
    assert res.trace["collision"][k] and res.trace["gap"][k] <= 0
    # stop_on_collision ends the run at the contact
    short = run_replay(drive, setup, ReplayOptions(stop_on_collision=True))
    assert short.sim_s < res.sim_s and abs(short.trace["t"][-1] - coll[0]["t"]) < 1e-9
    # the modified FollowerStopper keeps 0.4 s more headway: with the study's 0.1 s lag it stops in
    # time; through the shipped velocity loop (tau = 1.0 s) its braking builds up later and this
    # 9 m/s^2 stop (beyond the tables' d_min = -3.5 m/s^2) ends in a touch below 1 m/s
    # (docs/hil.md, "Drive quality": the trade-off)
    paper = resolve_ecu("paper", "none", allow_unverified=True)
    fast = replace(paper, config=replace(paper.config, vehicle=replace(paper.config.vehicle, tau=0.1)))
    assert replay_metrics(run_replay(drive, fast), drive)["collisions"] == 0
    slow = run_replay(drive, paper)
    touch = [e for e in slow.events if e["event"] == "collision"]
    assert len(touch) == 1 and touch[0]["closing_speed"] < 1.5


def test_comparison_table_and_json_have_all_columns(tmp_path):
    cmp = run_comparison(builtin_drive("hard_brake"))
    assert list(cmp.metrics) == ["human", "original_fs", "modified_fs"]
    text = format_table(cmp)
    for label in ("min gap (m)", "share of time headway < 0.4 s", "collisions", "guard overrides",
                  "fail-safe events", "RMS jerk (m/s^3)", "frames rejected"):
        assert label in text
    blob = json.dumps(cmp.as_json(), allow_nan=False)
    assert "modified_fs" in blob


def test_options_are_validated():
    with pytest.raises(HarnessError, match="acquire"):
        ReplayOptions(acquire="maybe")
    with pytest.raises(HarnessError, match="realtime"):
        ReplayOptions(interface="socketcan", channel="vcan0")
    with pytest.raises(HarnessError, match="dt"):
        run_replay(builtin_drive("hard_brake"), resolve_ecu("paper", cmd_rate_hz=30.0))


def test_cli_main_job_writes_report_and_plots(tmp_path, capsys):
    out = tmp_path / "out"
    rc = hil_main(["replay", "--out", str(out), "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "modified_fs" in printed and "original_fs" in printed
    for name in ("metrics.json", "report.txt", "overview.png", "excerpt_low_speed.png",
                 "excerpt_high_speed.png", "headway_vs_speed.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    data = json.loads((out / "metrics.json").read_text())
    mod, orig, human = (data["columns"][k] for k in ("modified_fs", "original_fs", "human"))
    assert mod["collisions"] == 0 and mod["frames_lost"] == 0
    # the finding on the demo: the original follows at a short time headway, the modified does not
    assert orig["share_headway_below_1.0s"] > 0.5 > mod["share_headway_below_1.0s"]
    assert human["min_time_headway_s"] > 1.0


def test_cli_errors_are_one_line(capsys):
    assert hil_main(["replay", "no_such_drive", "--quiet"]) == 2
    assert "no such file, and not a built-in drive" in capsys.readouterr().err
    assert hil_main(["replay", "hard_brake", "--config", "nope", "--quiet"]) == 2
    assert "no such profile" in capsys.readouterr().err


def test_real_drive_excerpt(shared_data, tmp_path):
    drive = load_drive(shared_data / "rav4_drive_2020-07-08_1hz.csv").excerpt(1150, 1300)  # 22 m/s, cut-ins
    cmp = run_comparison(drive)
    mod, orig = cmp.metrics["modified_fs"], cmp.metrics["original_fs"]
    for m in (mod, orig):
        assert m["frames_lost"] == 0 and m["time_with_lead_s"] > 100
    assert mod["collisions"] == 0
    # the paper's finding: the original follows closely at high speed, the modified keeps more headway
    hw_o = orig["median_headway_by_speed_s"]["20-25 m/s"]
    hw_m = mod["median_headway_by_speed_s"]["20-25 m/s"]
    assert hw_o < 0.5 < 1.0 < hw_m      # original: 0.44 s through the velocity loop (0.25 s at the study's 0.1 s lag)
    # below 0.4 s: the original 35 % of the time through the velocity loop (over 50 % at the 0.1 s lag)
    assert orig["share_headway_below_0.4s"] > 0.25 > 0.01 > mod["share_headway_below_0.4s"]
    human = cmp.metrics["human"]
    assert orig["min_time_headway_s"] < human["min_time_headway_s"] < mod["min_time_headway_s"]


def test_guard_overrides_are_counted_from_the_bus(tmp_path):
    """A hand-made (not HJ) table whose V is low on a closing cut-in: the guard overrides, the HIL counts it."""
    from fs_ecu.model.config import load_config
    from fs_ecu.model.table import SafetyTable

    cfg = load_config("paper")
    gap, rel, ego = np.linspace(0, 300, 61), np.linspace(-50, 50, 41), np.linspace(0, 40, 21)
    G, R, E = np.meshgrid(gap, rel, ego, indexing="ij")
    value = (G - 0.4 * E - 2.0 * np.maximum(-R, 0.0) - 3.0).astype(np.float32)   # margin in m, crude
    path = tmp_path / "crude.npz"
    SafetyTable.from_config(cfg, gap, rel, ego, value, horizon_s=5.0, scheme="hand-made test table",
                            solver_version="test", created="2026-01-01T00:00:00Z").save(path)
    setup = resolve_ecu("paper", str(path))
    assert setup.table is not None and not setup.allow_unverified
    drive = builtin_drive("cut_in")
    res = run_replay(drive, setup)
    m = replay_metrics(res, drive)
    assert m["guard_overrides"] >= 1 and m["guard_override_time_s"] > 0
    assert m["guard_overrides"] == res.ecu_stats["core"]["overrides"]
    assert m["collisions"] == 0 and m["frames_lost"] == 0
    assert "crude.npz" in m["guard"]


def test_replay_at_another_rate_loses_the_certificate_and_says_so(tmp_path, capsys):
    """paper's certificate is for T = 0.05 s: at --cmd-rate 50 the replay runs the HJ rule alone, its report
    names both periods, and every ECU_STATUS on its bus carries OUTSIDE_CERTIFIED."""
    out = tmp_path / "out"
    assert hil_main(["replay", "hard_brake", "--cmd-rate", "50", "--original", "none", "--no-plots",
                     "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if x.startswith("modified_fs: guard table"))
    assert "set aside" in line and "running 0.02 s" in line and "certified T = 0.05 s" in line
    data = json.loads((out / "metrics.json").read_text())
    assert "set aside" in data["columns"]["modified_fs"]["guard"]
    setup = resolve_ecu("paper", cmd_rate_hz=50.0)
    res = run_replay(builtin_drive("hard_brake"), setup)
    assert res.setup["certificate"] == "set aside"
    assert res.trace["engaged"].any()
    fault = res.trace["fault"][res.trace["t"] >= 0.1]        # from the first ECU_STATUS on
    assert fault.size and np.all(fault.astype(int) & 0x400)
    own = resolve_ecu("paper")
    assert own.table_note.endswith("certificate used")


def test_sensor_models_beyond_the_certificates_error_bounds_are_said():
    # the ECU cannot tell that its inputs are noisier than certified; the replay's setup says so
    from hil.harness import sensor_note
    from hil.sensors import SpeedSensorModel

    setup = resolve_ecu("paper")
    assert setup.table is not None and setup.table.certificate() is not None
    assert sensor_note(ReplayOptions(), setup.table) is None                          # the DBC's resolution
    assert sensor_note(ReplayOptions(radar=RadarModel(gap_quant=0.01)), setup.table) is None   # half a step: 0.005 m
    noisy = sensor_note(ReplayOptions(radar=RadarModel(gap_noise=0.3)), setup.table)
    assert noisy is not None and "unbounded" in noisy
    coarse = sensor_note(ReplayOptions(radar=RadarModel(gap_quant=1.0), speed=SpeedSensorModel(quant=0.1)),
                         setup.table)
    assert coarse is not None and "gap quantisation errs by up to 0.5 m > certified 0.01 m" in coarse
    assert "ego speed quantisation errs by up to 0.05 m/s" in coarse
    assert sensor_note(ReplayOptions(radar=RadarModel(gap_noise=0.3)), None) is None  # no certificate: nothing
    res = run_replay(builtin_drive("hard_brake").excerpt(20, 24), setup, ReplayOptions(radar=RadarModel(gap_quant=1.0)))
    assert "gap quantisation" in res.setup["sensor_note"]
