"""The driver's cruise set speed (PCM_CRUISE_2.SET_SPEED) caps the command, through real RAV4 frames.

The Rig is the RAV4 interface in a lockstep EcuNode with the shipped certified table; every frame
also goes through the panda rules. The car's speed in the frames follows the ACCEL_CMD it receives
(no lag), so "at set speed" is reached by the closed loop itself, not written into the frames.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("opendbc", reason="the RAV4 layouts need opendbc (the `toyota` extra)")

from fs_ecu.ecu.guard import GuardState, load_guard_table
from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.vehicles.toyota_rav4_tss2.interface import ToyotaRav4Tss2Interface
from fs_ecu.model.config import load_config
from fs_ecu.model.controller import follower_stopper
from toyota_helpers import Car, Rig
from panda_helpers import assert_panda_clean

SET_KPH = 60.0
SET_MPS = SET_KPH / 3.6


@pytest.fixture
def rig():
    cfg = load_config("toyota_rav4_tss2")
    r = Rig(allow_unverified=False, table=load_guard_table(cfg, "default"))
    yield r
    r.close()


def _clean(rig: Rig) -> None:
    assert_panda_clean(rig.panda.report(), actuated=None)


def _drive(rig: Rig, seconds: float, kph: float, **state) -> tuple[float, list[float], list[float]]:
    """Ticks with the car's speed following the last ACCEL_CMD; (final kph, ACCEL_CMDs, core commands)."""
    accels, cmds = [], []
    n_acc = len(rig.acc)
    for _ in range(int(round(seconds / 0.01))):
        rig.tick(kph=kph, **state)
        if len(rig.acc) > n_acc:
            n_acc = len(rig.acc)
            accels.append(rig.acc[-1][1]["ACCEL_CMD"])
            cmds.append(rig.node.controls.last.speed_cmd)
        a = rig.acc[-1][1]["ACCEL_CMD"] if rig.acc else 0.0
        kph = max(kph + a * 0.01 * 3.6, 0.0)
    return kph, accels, cmds


def test_no_lead_the_command_stops_at_the_set_speed_and_the_accel_goes_to_zero(rig: Rig) -> None:
    rig.run(0.5, cruise=0, kph=40.0, lead=None, set_kph=0)          # main on, never engaged: SET_SPEED 0
    kph, accels, cmds = _drive(rig, 25.0, 40.0, cruise=1, lead=None, set_kph=SET_KPH)
    assert rig.node.controls.last.guard_state is GuardState.NO_LEAD
    assert max(accels) > 0.5                                        # it did accelerate towards the set speed
    assert max(cmds) <= SET_MPS + 1e-9                              # never above it (r is 30 m/s)
    assert max(cmds) == pytest.approx(SET_MPS)
    assert SET_KPH - 0.5 < kph <= SET_KPH + 0.05
    assert abs(accels[-1]) <= 0.01                                  # at set speed: no more acceleration
    # above the set speed (a downhill, say): the interface asks to slow down
    _, above, _ = _drive(rig, 0.3, SET_KPH + 5.0, cruise=1, lead=None, set_kph=SET_KPH)
    assert above[-1] < -1.0
    _clean(rig)


def test_the_driver_lowering_the_set_speed_lowers_the_command_at_once(rig: Rig) -> None:
    _drive(rig, 0.5, 70.0, cruise=0, lead=None, set_kph=0)
    _drive(rig, 2.0, 70.0, cruise=1, lead=None, set_kph=80.0)
    rig.tick(kph=70.0, cruise=1, lead=None, set_kph=SET_KPH)
    _, accels, cmds = _drive(rig, 0.3, 70.0, cruise=1, lead=None, set_kph=SET_KPH)
    assert max(cmds) <= SET_MPS + 1e-9 and accels[-1] < 0.0
    _clean(rig)


def test_with_a_lead_the_follower_stopper_still_brakes_below_the_set_speed(rig: Rig) -> None:
    rig.run(0.5, cruise=0, kph=50.0, lead=(20.0, 0.0, -1.0), set_kph=0)
    out = rig.run(1.5, cruise=1, kph=50.0, lead=(20.0, 0.0, -1.0), set_kph=SET_KPH)
    c = rig.node.controls
    ego = 50.0 / 3.6
    fs, _ = follower_stopper(20.0, -1.0, ego, c.controller)        # the frames' values are on their encoding steps
    assert c.engaged and c.last.guard_state in (GuardState.NOMINAL, GuardState.OVERRIDE)
    assert c.last.speed_cmd < ego < SET_MPS
    assert c.last.speed_cmd == pytest.approx(c.target)              # the policy's own command: not raised
    if c.last.guard_state is GuardState.NOMINAL:
        assert c.target == pytest.approx(fs)
    assert out[-1][1]["ACCEL_CMD"] < 0.0
    _clean(rig)


def test_with_a_far_fast_lead_the_set_speed_caps_the_follower_stopper(rig: Rig) -> None:
    lead = (90.0, 0.0, 6.0)                                          # pulling away: the FS asks for more
    rig.run(0.5, cruise=0, kph=55.0, lead=lead, set_kph=0)
    rig.run(1.5, cruise=1, kph=55.0, lead=lead, set_kph=SET_KPH)
    c = rig.node.controls
    assert c.engaged and c.last.guard_state is not GuardState.NO_LEAD
    assert c.target > SET_MPS + 1.0                                  # the FollowerStopper's command
    assert c.last.speed_cmd == pytest.approx(SET_MPS)                # what goes out
    _clean(rig)


@pytest.mark.parametrize("cruise, set_kph, expect", [
    (1, SET_KPH, SET_MPS),
    (1, 0, None),          # not set yet (the PCM sends 0 until the first engagement): no cap to 0
    (0, SET_KPH, None),    # cruise not engaged: the driver drives, nothing to cap
])
def test_the_interface_reports_the_set_speed_only_while_cruise_is_engaged(cruise, set_kph, expect) -> None:
    cfg = load_config("toyota_rav4_tss2")
    itf = ToyotaRav4Tss2Interface(cfg)
    for msg in Car().cycle(0.0, cruise=cruise, set_kph=set_kph):
        assert itf.receive(msg, 0.0) is not False
    got = itf.car_state(0.0).set_speed
    assert got == (pytest.approx(expect) if expect is not None else None)


def test_the_fs_ecu_vehicle_has_no_set_speed() -> None:
    assert FsEcuInterface(load_config("paper")).car_state(0.0).set_speed is None


def test_limiter_cap_only_lowers_and_a_raised_cap_is_rate_limited() -> None:
    lim = CommandLimiter(r=30.0, max_accel=2.0, max_jerk=5.0, failsafe_decel=2.0)
    lim.reset(20.0)
    assert lim.engaged(25.0, 0.03, cap=15.0) == 15.0                 # lowered at once (a fall)
    assert lim.engaged(10.0, 0.03, cap=15.0) == 10.0                 # a lower target is kept
    assert lim.engaged(25.0, 0.03, cap=None) < 10.5                  # cap gone: the rise limit applies
    lim.reset(20.0)
    assert lim.engaged(25.0, 0.03, cap=math.nan) > 20.0              # NaN: no cap (never a cap to NaN)
    assert lim.engaged(25.0, 0.03, cap=-1.0) == 0.0                  # never below 0


# ------------------------------------------------------------------------------- the HIL's car
def test_hil_driver_sets_the_speed_at_engagement_and_the_car_never_exceeds_it(tmp_path) -> None:
    import can
    import numpy as np
    from hil.drives import load_drive
    from hil.harness import ReplayOptions, resolve_ecu, run_replay
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript

    log = tmp_path / "bus.asc"
    drive = load_drive("demo@150:200")                               # highway: the recorded car at up to 28 m/s
    res = run_replay(drive, resolve_ecu("toyota_rav4_tss2", "default"),
                     ReplayOptions(vehicle="toyota_rav4_tss2", log_path=str(log),
                                   driver=DriverScript(set_speed_kph=SET_KPH)))
    assert_panda_clean(res.frames["panda"])
    tr = res.trace
    on = tr["engaged"] == 1
    assert drive.ego_speed.max() > SET_MPS + 5.0 and on.mean() > 0.9
    assert tr["v_cmd"][on].max() <= SET_MPS + 1e-9
    reached = int(np.argmax(on & (tr["v"] <= SET_MPS)))            # it engaged faster and slowed down to it
    assert reached > 0 and tr["v"][reached:].max() <= SET_MPS + 1e-3
    # the .asc log's times start at 0 with the drive's first tick
    engaged_t = next(e["t"] for e in res.events if e["event"] == "cruise_engaged") - float(drive.t[0])
    set_frames = [(m.timestamp, m.data[2]) for m in can.LogReader(str(log)) if m.arbitration_id == 0x1D3]
    assert {s for t, s in set_frames if t < engaged_t} == {0}        # not set until the first engagement
    assert {s for t, s in set_frames if t > engaged_t} == {int(SET_KPH)}
    assert res.setup["driver"]["set_speed_kph"] == SET_KPH


def test_hil_default_set_speed_is_the_drives_top_speed_rounded_up() -> None:
    import numpy as np
    from hil.vehicles.toyota_rav4_tss2.loop import DriverScript, default_set_speed_kph

    assert default_set_speed_kph(np.array([0.0, 27.9])) == 105.0     # 100.4 km/h
    assert default_set_speed_kph(np.array([0.0, 25.0])) == 90.0      # exactly 90 km/h stays 90
    assert default_set_speed_kph(np.array([0.0, 0.0])) == 5.0        # never 0 ("not set")
    for bad in (0.0, -5.0, 300.0, math.nan):
        with pytest.raises(ValueError):
            DriverScript(set_speed_kph=bad)


def test_cli_set_speed_needs_the_rav4(tmp_path) -> None:
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "hil.cli", "replay", "demo_braking", "--set-speed", "60",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert out.returncode == 2 and "--set-speed" in out.stderr
