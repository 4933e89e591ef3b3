"""The RAV4 interface's reactions on a real python-can virtual bus, every frame checked by the panda rules."""

from __future__ import annotations

import pytest

from fs_ecu.can.codec import Reject
from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.states import EcuState, Inhibit
from fs_ecu.vehicles.toyota_rav4_tss2.carcontroller import AccelLimits, ToyotaAccel
from toyota_helpers import Rig
from panda_helpers import assert_panda_clean

PERIOD = 0.03


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def _engaged(rig: Rig, seconds: float = 1.5, **state) -> list:
    rig.run(0.3, cruise=0, **state)                  # cruise off: the driver drives
    out = rig.run(seconds, cruise=1, **state)        # the driver engages: rising edge of CRUISE_ACTIVE
    assert out[-1][1]["ACCEL_CMD"] > 0.0, out[-1]
    return out


def _clean(rig: Rig) -> None:
    assert_panda_clean(rig.panda.report(), actuated=None)


def test_zero_until_the_driver_engages_then_the_vehicle_law(rig: Rig) -> None:
    off = rig.run(1.0, cruise=0)
    assert off and all(s["ACCEL_CMD"] == 0.0 and s["CANCEL_REQ"] == 0 for _, s in off)
    assert rig.itf.accel.zero_reasons["not_allowed"] > 0
    on = rig.run(2.0, cruise=1)
    acc = [s["ACCEL_CMD"] for _, s in on]
    # the law: gap 30 m at 10 m/s -> v_cmd rises to r; a = clip((v_cmd - v)/tau, -3.0, 1.5), rise <= 4 m/s^3
    assert max(acc) <= 1.5 and max(acc) > 0.5
    rises = [b - a for a, b in zip(acc, acc[1:])]
    assert max(rises) <= 4.0 * PERIOD + 1e-3
    assert all(s["ACC_TYPE"] == 1 and s["ALLOW_LONG_PRESS"] == 1 and s["MINI_CAR"] == 1 for _, s in on)
    assert all(s["RELEASE_STANDSTILL"] == 1 for _, s in on)
    _clean(rig)


def test_acc_control_every_30_ms_and_keepalive_rates(rig: Rig) -> None:
    rig.run(3.0, cruise=1)
    ts = [t for t, _ in rig.acc]
    gaps = [round(b - a, 6) for a, b in zip(ts, ts[1:])]
    assert set(gaps) == {0.03}
    sent = rig.itf.stats.sent
    # openpilot's rates: STEERING_LKA 100 Hz, STEERING_LTA 50 Hz, LKAS_HUD 5 Hz
    assert abs(sent["STEERING_LKA"] - 300) <= 1 and abs(sent["STEERING_LTA"] - 150) <= 1 and sent["LKAS_HUD"] in (15, 16)


def test_gas_press_zeroes_accel_within_one_period(rig: Rig) -> None:
    _engaged(rig)
    t_gas = rig.t
    out = rig.run(0.5, cruise=1, gas=1)
    first = next(t for t, s in out if s["ACCEL_CMD"] == 0.0)
    assert first - t_gas <= PERIOD + 1e-9
    assert all(s["ACCEL_CMD"] == 0.0 for t, s in out if t >= first)
    back = rig.run(1.0, cruise=1, gas=0)              # gas released: controls were never cleared
    assert back[-1][1]["ACCEL_CMD"] > 0.0
    _clean(rig)


@pytest.mark.parametrize("how", ["brake", "cruise_off"])
def test_brake_or_cruise_off_disengage_until_cruise_rises_again(rig: Rig, how: str) -> None:
    _engaged(rig)
    if how == "brake":
        rig.run(0.2, cruise=1, brake=1)
        held = rig.run(1.0, cruise=1, brake=0)       # CRUISE_ACTIVE stays 1, but no new rising edge
    else:
        rig.run(0.2, cruise=0)
        held = rig.run(1.0, cruise=0)
    assert all(s["ACCEL_CMD"] == 0.0 for _, s in held[1:])
    assert not rig.itf.accel.allowed
    rig.run(0.1, cruise=0)
    again = rig.run(1.5, cruise=1)                    # the driver engages again
    assert again[-1][1]["ACCEL_CMD"] > 0.0
    _clean(rig)


def test_bad_checksum_cancels_and_is_counted(rig: Rig) -> None:
    _engaged(rig)
    bad = rig.car.frame("PCM_CRUISE", rig.t, bad_checksum=True, CRUISE_ACTIVE=1, GAS_RELEASED=1, CRUISE_STATE=8)
    rig.tick(cruise=1, skip=("PCM_CRUISE",), extra=[bad])
    out = rig.run(0.3, cruise=1)
    assert rig.itf.stats.rejected[Reject.CHECKSUM] == 1
    assert out[0][1]["ACCEL_CMD"] == 0.0 and out[0][1]["CANCEL_REQ"] == 1
    assert rig.itf.accel.faults["inputs"] == 1
    # the panda itself saw the corrupt PCM_CRUISE: an RX fault on its side too (expected here)
    assert rig.panda.verdict.invalid_rx == {0x1D2: 1}


def test_stale_pcm_cruise_cancels(rig: Rig) -> None:
    _engaged(rig)
    n0 = len(rig.acc)
    for _ in range(20):                                # 200 ms without PCM_CRUISE (> 3 periods of 30 ms)
        rig.tick(cruise=1, skip=("PCM_CRUISE",))
    out = rig.acc[n0:]
    stale = [s for t, s in out if t > out[0][0] + 0.1]   # the frames after the 91 ms timeout
    assert stale and all(s["ACCEL_CMD"] == 0.0 and s["CANCEL_REQ"] == 1 for s in stale)
    assert rig.itf.accel.faults["inputs"] == 1 and rig.itf.accel.zero_reasons["cancel"] >= 1


def test_a_rejected_track_cancels(rig: Rig) -> None:
    """A track the interface rejects (the reasons: the contract's cases) makes the radar invalid: cancel."""
    _engaged(rig)
    inside = rig.car.frame("TRACK_A_3", rig.t, LONG_DIST=0.2, VALID=1)   # a target inside the bumper
    rig.tick(cruise=1, extra=[inside])
    rig.run(0.1, cruise=1)
    assert rig.itf.stats.rejected[Reject.RANGE] == 1
    assert rig.acc[-1][1]["ACCEL_CMD"] == 0.0 and rig.itf.accel.faults["inputs"] >= 1


def _cc(accel: float, engaged: bool = True, guard: GuardState = GuardState.NOMINAL) -> CarControl:
    return CarControl(10.0, accel, engaged, 3, guard, EcuState.ACTIVE, 0, Inhibit.NONE)


def _cmd(acc: ToyotaAccel, a: float, t: float, state: int = 8, **kw) -> tuple[float, int, int, int]:
    kw = {"gas_released": True, "brake_pressed": False, "acc_faulted": False, "inputs_ok": True,
          "fault_reason": None, **kw}
    return acc.command(_cc(a, **{k: kw.pop(k) for k in ("engaged", "guard") if k in kw}), t, 0.03,
                       cruise_state=state, **kw)


def test_permit_braking_hysteresis_standstill_and_bounds() -> None:
    acc = ToyotaAccel(AccelLimits())
    acc.observe(True, False, True)
    seq = [0.25] * 10 + [0.35] * 10 + [0.25] * 10 + [0.15] * 10 + [0.25] * 10
    out = [_cmd(acc, a, 0.03 * k) for k, a in enumerate(seq)]
    pb = [o[1] for o in out]
    # 1 below 0.2, 0 only above 0.3, held in between
    assert set(pb[:10]) == {1} and pb[19] == 0 and set(pb[20:30]) == {0} and set(pb[30:]) == {1}
    acc = ToyotaAccel(AccelLimits())
    acc.observe(True, False, False)
    assert _cmd(acc, -0.5, 0.0, state=7)[:3] == (0.0, 1, 0)      # standstill, request <= 0: hold
    assert _cmd(acc, 0.8, 0.03, state=7)[2] == 1                 # wants to go: release standstill
    acc = ToyotaAccel(AccelLimits())
    acc.observe(True, False, True)
    assert _cmd(acc, -9.0, 0.0)[0] == -3.0                       # the profile's u_min; falls unlimited
    ups = [_cmd(acc, 9.0, 10.0 + 0.03 * k)[0] for k in range(60)]
    assert ups[0] == pytest.approx(-3.0 + 0.12) and ups[-1] == 1.5  # rises limited (4 m/s^3), to u_max
    assert _cmd(acc, 1.0, 12.0, guard=GuardState.UNVERIFIED)[0] == 0.0
    assert _cmd(acc, 1.0, 12.03, acc_faulted=True)[0] == 0.0
    with pytest.raises(ValueError):
        AccelLimits(u_min=-4.0)                                   # outside panda's [-3.5, 2.0]
    with pytest.raises(ValueError):
        AccelLimits(u_max=2.5)
