"""`fs-hil replay --vehicle toyota_rav4_tss2`: the RAV4's bus in closed loop, through the panda rules."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from hil.drives import load_drive
from hil.harness import ReplayOptions, resolve_ecu, run_replay
from hil.metrics import replay_metrics
from hil.panda_safety import judge_log
from hil.quality import limit_cycle_metrics
from hil.synthetic import builtin_drive, close_brake_drive
from hil.vehicles.toyota_rav4_tss2.loop import DriverScript
from panda_helpers import assert_panda_clean, panda_or_skip

REAL = "rav4_drive_2020-07-08_1hz.csv"
REAL_DRIVES = (REAL, "rav4_drive_2020-07-26_1hz.csv")


def _setup():
    return resolve_ecu("toyota_rav4_tss2", "default")


def _clean(res) -> None:
    # it did actuate; panda's own code (live, both buses) passed every frame, controls allowed >= 99 %
    # of the frames sent under the driver's cruise, RX checks valid from the first tick on
    assert_panda_clean(res.frames["panda"], allowed_share=0.99)
    assert res.frames["buses"] == {"0": "powertrain", "1": "radar"}
    acc = res.frames["acc_control"]           # lockstep: 33.3 Hz, no gap over 60 ms
    assert abs(acc["rate_hz"] - 100.0 / 3.0) <= 0.05 and acc["max_gap_ms"] <= 60.0, acc
    assert res.frames["lost"] == 0


def test_scenario_replay_logged_and_replayed_through_panda(tmp_path: Path) -> None:
    log = tmp_path / "bus.asc"
    drive = load_drive("demo@0:90")
    res = run_replay(drive, _setup(), ReplayOptions(vehicle="toyota_rav4_tss2", log_path=str(log),
                                                    driver=DriverScript(gas=((30.0, 32.0),), brake=(60.0,))))
    _clean(res)
    events = [e["event"] for e in res.events]
    assert events.count("cruise_engaged") == 2 and "driver_brake" in events and "collision" not in events
    # the log holds both buses and directions; replayed through a fresh panda: nothing blocked, no RX fault
    frames = list(can.LogReader(str(log)))
    ids = {m.arbitration_id for m in frames}
    acc = [(m.timestamp, int.from_bytes(m.data[:2], "big", signed=True) / 1000.0)
           for m in frames if m.arbitration_id == 0x343 and not m.is_rx]
    assert_panda_clean(judge_log(frames, panda_or_skip()).as_dict(), actuated=None, allowed_share=0.99)
    assert {0x343, 0x2E4, 0x412, 0x0AA, 0x0B4, 0x1D2, 0x1D3, 0x226, 0x260, 0x180, 0x190} <= ids
    # gas from 30 s: ACCEL_CMD 0 from the first ACC_CONTROL after it until released
    assert all(a == 0.0 for t, a in acc if 30.0 + 0.03 <= t < 32.0)
    # brake at 60 s: 0 until the driver engages again 3 s after releasing (61 s)
    assert all(a == 0.0 for t, a in acc if 60.0 + 0.03 <= t < 64.0)
    assert any(a != 0.0 for t, a in acc if t > 65.0)
    assert res.ecu_stats["toyota"]["zero_reasons"]["gas"] > 0


def test_comfort_with_the_cars_lag() -> None:
    """No low-speed limit cycle, jerk per band <= 1.5 m/s^3, with a 0.3 s actuator lag."""
    drive = builtin_drive("stop_and_go")
    res = run_replay(drive, _setup(), ReplayOptions(vehicle="toyota_rav4_tss2", lag_s=0.3))
    _clean(res)
    t, v = res.trace["t"], res.trace["v"]
    q = limit_cycle_metrics(t, v, drive.t[(drive.t >= t[0]) & (drive.t <= t[-1])])
    assert q["limit_cycle_share_1_5hz"] < 0.1
    for band in ("0-5", "5-15", "15+"):
        assert q[f"rms_jerk_{band}_mps3"] is None or q[f"rms_jerk_{band}_mps3"] <= 1.5, (band, q)
    assert not [e for e in res.events if e["event"] == "collision"]


def test_engaging_cruise_where_the_ecu_cannot_hands_the_car_back() -> None:
    """The driver engages cruise 1.2 m behind a lead that then brakes: outside the safe set the core
    does not engage. ACCEL_CMD 0 under the engaged PCM held the speed and collided (before
    "cannot_engage"); now the ECU cancels within two of its periods and the driver keeps the car."""
    drive = close_brake_drive(gap0=1.2, v_lead=6.0, t_brake=1.0)
    res = run_replay(drive, _setup(), ReplayOptions(vehicle="toyota_rav4_tss2", driver=DriverScript(engage_at=0.1)))
    assert_panda_clean(res.frames["panda"], actuated=False)   # never actuated: the core never engaged
    ev = [(e["t"], e["event"]) for e in res.events]
    engaged = [t for t, e in ev if e == "cruise_engaged"]
    cancels = [t for t, e in ev if e == "cancel_req"]
    assert engaged and all(any(0.0 <= c - t <= 2 * 0.03 + 0.01 for c in cancels) for t in engaged), ev
    assert res.ecu_stats["toyota"]["faults"]["cannot_engage"] >= 1
    assert replay_metrics(res, drive)["collisions"] == 0


@pytest.mark.slow
def test_real_28_minute_drive_rate_and_panda(shared_data: Path) -> None:
    drive = load_drive(str(shared_data / REAL))
    assert drive.duration > 27 * 60
    _real_drive_checks(drive)


@pytest.mark.slow
def test_the_other_real_drive_on_two_buses_through_panda(shared_data: Path) -> None:
    path = shared_data / REAL_DRIVES[1]
    if not path.exists():
        pytest.skip(f"{REAL_DRIVES[1]} not in the shared data")
    res = run_replay(load_drive(str(path)), _setup(), ReplayOptions(vehicle="toyota_rav4_tss2"))
    _clean(res)
    assert replay_metrics(res, load_drive(str(path)))["collisions"] == 0


def _real_drive_checks(drive) -> None:
    res = run_replay(drive, _setup(), ReplayOptions(vehicle="toyota_rav4_tss2"))
    _clean(res)
    acc = res.frames["acc_control"]
    assert abs(acc["rate_hz"] - 100.0 / 3.0) <= 0.05 * 100.0 / 3.0 and acc["max_gap_ms"] <= 60.0, acc
    assert acc["frames"] >= 0.95 * drive.duration / 0.03
    m = replay_metrics(res, drive)
    assert m["collisions"] == 0, m
    # the comfort bounds on the real drive too, with the default 0.3 s lag
    assert m["limit_cycle_share_1_5hz"] < 0.1, m
    for band in ("0-5", "5-15", "15+"):
        assert m[f"rms_jerk_{band}_mps3"] is None or m[f"rms_jerk_{band}_mps3"] <= 1.5, (band, m)
    assert res.setup["table"] is not None                    # the shipped toyota_rav4_tss2 table guarded it
    tr = res.trace
    ok = np.isfinite(tr["gap"]) & (tr["engaged"] == 1)
    assert np.min(tr["gap"][ok] - 0.4 * tr["v"][ok]) > -2.0  # see docs/toyota_rav4.md for the lag table


def test_the_replay_command_reports_pandas_figures(tmp_path: Path) -> None:
    """`fs-hil replay --vehicle toyota_rav4_tss2`: panda's own figures in metrics.json and report.txt."""
    import json

    from hil.cli import main

    out = tmp_path / "out"
    assert main(["replay", "hard_brake@20:32", "--vehicle", "toyota_rav4_tss2", "--no-plots", "--quiet",
                 "--out", str(out)]) == 0
    data = json.loads((out / "metrics.json").read_text())
    col = data["columns"]["modified_fs"]
    assert col["panda_blocked"] == 0 and col["panda_invalid_rx"] == 0 and col["panda_relay_malfunction"] is False
    assert col["panda_rx_checks_invalid_ticks"] == 0 and col["panda_rx_checks_valid_from_s"] == 1.0
    assert col["panda_controls_allowed_while_cruise_share"] >= 0.99 and col["acc_control_max_gap_ms"] <= 60.0
    assert data["frames"]["modified_fs"]["panda"]["mode"] == "toyota"
    report = (out / "report.txt").read_text()
    assert "panda: TX blocked" in report and "panda: relay malfunction" in report
