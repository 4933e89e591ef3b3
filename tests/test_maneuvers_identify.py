"""Identification recovers the HIL's known actuator; the whole chain maneuvers -> log -> identify -> profile.

Kept affordable: each grid case drives a reduced maneuver set (a brake and a gas step from 20 mph,
twice each: four runs, ~90 s simulated) and the chain test three maneuvers twice; the full set is
what the commands run by default.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest
import yaml

from fs_ecu.cli import main as fs_ecu_main
from fs_ecu.ecu.maneuvers import maneuver_set
from fs_ecu.logs.identify.cli import identify_log
from fs_ecu.model.config import load_config
from hil.cli import main as fs_hil_main
from hil.harness import ReplayOptions, resolve_ecu
from hil.maneuvers import run_maneuvers
from hil.sensors import SpeedSensorModel

RAV4 = "toyota_rav4_tss2"
ENCODING_STEP = 0.01      # m/s, EGO_SPEED's resolution in our DBC


@pytest.mark.parametrize("tau_a", [0.2, 0.4, 0.6])
@pytest.mark.parametrize("theta", [0.0, 0.1])
def test_identification_recovers_the_hils_actuator(tmp_path: Path, tau_a: float, theta: float) -> None:
    setup = resolve_ecu("paper")
    log = tmp_path / "m.asc"
    opt = ReplayOptions(vehicle="fs_ecu", lag_s=tau_a, dead_time_s=theta, log_path=str(log), seed=3,
                        speed=SpeedSensorModel(quant=ENCODING_STEP, noise=0.02))
    run = run_maneuvers(setup, opt, maneuver_set(["brake_step_1", "gas_step_1"], repeat=2))
    assert run.program.done and len(run.program.runs) == 4
    ident, vehicle = identify_log(log, setup.config)
    assert vehicle == "fs_ecu" and len(ident.cuts) == 4
    f = ident.fit
    assert f.tau == pytest.approx(tau_a, abs=0.05) and f.theta == pytest.approx(theta, abs=0.05)
    assert f.tau_interval[0] <= tau_a <= f.tau_interval[1]
    assert f.theta_interval[0] <= theta <= f.theta_interval[1]
    block = ident.block
    assert block["tau_lo"] <= tau_a <= block["tau_hi"] and theta <= block["dead_time_max"]


def _copy(src: Path, dst: Path, keep) -> None:
    with can.LogReader(str(src)) as reader:
        frames = [m for m in reader if keep(m)]
    with can.Logger(str(dst)) as out:
        for m in frames:
            out.on_message_received(m)


@pytest.fixture(scope="module")
def rav4_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`fs-hil maneuvers --lag 0.4 --dead-time 0.1 --log m.asc` on the RAV4 (three maneuvers, twice)."""
    d = tmp_path_factory.mktemp("chain")
    log = d / "m.asc"
    rc = fs_hil_main(["maneuvers", "--vehicle", RAV4, "--lag", "0.4", "--dead-time", "0.1", "--log", str(log),
                      "--maneuver", "start_from_stop", "--maneuver", "brake_step_4", "--maneuver", "gas_step_1",
                      "--repeat", "2", "--out", str(d / "report"), "-q"])
    assert rc == 0
    return log


def test_the_chain_maneuvers_identify_profile(rav4_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    _identified_profile(rav4_log, tmp_path, capsys)


def _identified_profile(rav4_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> tuple[Path, dict]:
    """maneuvers -> log -> identify -> a profile with the fitted block: (its path, the block)."""
    report = rav4_log.parent / "report"
    assert {"start_from_stop.png", "brake_step_4.png", "gas_step_1.png", "report.md"} <= {p.name for p in report.iterdir()}
    text = (report / "report.md").read_text()
    assert "the fitted interval contains the truth" in text and "clipped to what panda and the profile allow" in text
    act = tmp_path / "act.yaml"
    capsys.readouterr()
    assert fs_ecu_main(["identify", str(rav4_log), "-o", str(act)]) == 0
    printed = capsys.readouterr().out
    assert printed == act.read_text()
    block = yaml.safe_load(act.read_text())["vehicle"]["actuator"]
    profile = yaml.safe_load(Path(load_config(RAV4 + "_lag").source).read_text())
    profile["vehicle"]["actuator"] = block
    profile["name"] = "rav4_identified"
    path = tmp_path / "rav4_identified.yaml"
    path.write_text(yaml.safe_dump(profile))
    interval = load_config(str(path)).vehicle.actuator
    assert interval.tau_lo <= 0.4 <= interval.tau_hi and 0.1 <= interval.dead_time_max
    assert interval.tau_hi - interval.tau_lo <= 0.1     # a measurement, not a blanket
    return path, block


@pytest.mark.slow
def test_the_chain_goes_on_to_a_certificate_and_a_replay_of_the_same_car(
        rav4_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture, shared_data: Path) -> None:
    """... -> a 4-D table for the fitted interval (a small grid: 41 x 21 x 21 x 7, 6 s) -> `fs-reach
    certify` -> a replay of a real drive with the same car (lag 0.4 s, dead time 0.1 s): the
    certificate used, 0 collisions, and every OUTSIDE_CERTIFIED episode an entry (a new start)."""
    path, block = _identified_profile(rav4_log, tmp_path, capsys)
    build = tmp_path / "identified_table.yaml"
    build.write_text(yaml.safe_dump({
        "name": "rav4_identified", "profile": RAV4, "actuator": block,
        "grid": {"gap": [0.0, 160.0, 41], "rel_speed": [-20.0, 15.0, 21], "ego_speed": [0.0, 35.0, 21],
                 "ego_accel": [-3.0, 1.5, 7]},
        "horizon_s": 6.0}))
    from offline_reach.cli import main as fs_reach_main
    from offline_reach.tables.build import BuildSettings, build_table
    table = tmp_path / "identified.npz"
    assert build_table(build, table, BuildSettings(verify_samples=500, samples_per_round=500, certify=False),
                       quiet=True).written
    capsys.readouterr()
    assert fs_reach_main(["certify", str(table), "--write", "--soundness-states", "300", "--data"]) == 0
    out = capsys.readouterr().out
    assert "0 violations, 0 periods flagged outside" in out, out
    setup = resolve_ecu(str(path), str(table))
    assert setup.table is not None and "certificate used" in setup.table_note
    from hil.drives import load_drive
    from hil.harness import run_replay
    from hil.metrics import replay_metrics
    from hil.vehicles.toyota_rav4_tss2.lag import outside_episodes
    drive = load_drive(str(shared_data / "rav4_drive_2020-07-26_1hz.csv"))
    res = run_replay(drive, setup, ReplayOptions(vehicle=RAV4, lag_s=0.4, dead_time_s=0.1))
    m = replay_metrics(res, drive)
    assert m["collisions"] == 0 and m["engaged_share"] > 0.5, m
    entries, from_certified = outside_episodes(res.trace)
    assert from_certified == 0, (entries, from_certified)


def test_the_maneuvers_log_passes_pandas_toyota_safety(rav4_log: Path) -> None:
    from panda_helpers import panda_or_skip

    from hil.panda_safety import judge_log
    with can.LogReader(str(rav4_log)) as reader:
        frames = list(reader)
    # the HIL's log carries each frame's bus (channel) and direction (is_rx False: the ECU's), as on the car
    v = judge_log(frames, panda_or_skip())
    assert v.tx_frames > 0 and v.blocked_total == 0 and not v.relay_malfunction
    assert v.tx_allowed_after_engaged > 0


def _identify_rc(log: Path, capsys: pytest.CaptureFixture) -> tuple[int, str]:
    capsys.readouterr()
    rc = fs_ecu_main(["identify", str(log)])
    return rc, capsys.readouterr().err.strip()


def test_identify_refuses_a_log_without_the_request_or_the_response_or_excitation(
        rav4_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    no_req = tmp_path / "no_request.asc"
    _copy(rav4_log, no_req, lambda m: m.arbitration_id != 0x343)
    rc, err = _identify_rc(no_req, capsys)
    assert rc == 2 and "no request" in err and len(err.splitlines()) == 1
    no_resp = tmp_path / "no_response.asc"
    _copy(rav4_log, no_resp, lambda m: m.arbitration_id != 0xB4)
    rc, err = _identify_rc(no_resp, capsys)
    assert rc == 2 and "no response" in err and len(err.splitlines()) == 1
    idle = tmp_path / "idle.asc"
    _copy(rav4_log, idle, lambda m: m.timestamp < 3.2)     # engaged at 2 s, standing: before the first maneuver
    rc, err = _identify_rc(idle, capsys)
    assert rc == 2 and "too little excitation" in err and len(err.splitlines()) == 1
    rc, err = _identify_rc(tmp_path / "missing.asc", capsys)
    assert rc == 2 and "no such log" in err


def test_the_driver_pressing_the_gas_aborts_the_program_in_one_line(tmp_path: Path) -> None:
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript
    lines: list[str] = []
    setup = resolve_ecu(RAV4)
    opt = ReplayOptions(vehicle=RAV4, lag_s=0.3, driver=DriverScript(engage_at=2.0, gas=((12.0, 13.0),),
                                                                       set_speed_kph=80.0))
    run = run_maneuvers(setup, opt, maneuver_set(["start_from_stop"], repeat=3), say=lines.append)
    assert run.program.aborted == "gas pressed"
    assert lines[-1].startswith("maneuvers aborted at t=") and lines[-1].endswith("gas pressed")
    assert run.result.sim_s < 15.0                       # the run ends with the program
    assert all(r.t_end is not None for r in run.program.runs)
