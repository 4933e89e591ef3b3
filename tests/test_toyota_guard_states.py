"""ACCEL_CMD per guard state x ECU state x the car's conditions, through the real RAV4 interface.

The rule (docs/toyota_rav4.md "ACCEL_CMD per guard state"): ACCEL_CMD may be
non-zero only while the driver has engaged cruise (a rising edge of CRUISE_ACTIVE), CRUISE_STATE >=
8, gas released, brake not pressed, ACC_FAULTED = 0, every input fresh and valid, the core engaged
(ACTIVE) and the guard in NOMINAL, OVERRIDE, OUTSIDE_FS, NO_LEAD or DISABLED; otherwise exactly 0.
Every member of GuardState and EcuState is swept (a new member joins the sweep by itself and
fails it until the rule below classifies it). The car's frames are real (opendbc layouts, Toyota
checksums); the ACC_CONTROL frame is the interface's own, decoded from its bytes and passed through
the panda rules.
"""

from __future__ import annotations

import itertools

import pytest

from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.states import EcuState, Inhibit
from fs_ecu.model.config import load_config

pytest.importorskip("opendbc", reason="the RAV4 layouts need opendbc (the `toyota` extra)")

from fs_ecu.vehicles.toyota_rav4_tss2.carcontroller import ACTUATING_GUARD_STATES, GUARD_ACTUATION  # noqa: E402
from fs_ecu.vehicles.toyota_rav4_tss2.interface import ToyotaRav4Tss2Interface  # noqa: E402
from panda_helpers import PandaFeed  # noqa: E402
from toyota_helpers import Car  # noqa: E402

#: the rule, written out here (not read from the code): the states whose command goes out
EXPECTED_ACTUATING = {GuardState.NOMINAL, GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.NO_LEAD,
                      GuardState.DISABLED}
#: the car's conditions: name -> (frame options held over the last 0.18 s, which frames to corrupt)
CONDITIONS = {
    "ok": {},
    "cruise_never_engaged": {"cruise_never": True},
    "cruise_off": {"cruise": 0},
    "standstill": {"state": 7},
    "cruise_state_below_8": {"state": 6},
    "gas": {"gas": 1},
    "brake": {"brake": 1},
    "acc_faulted": {"faulted": 1},
    "radar_stale": {"skip": "TRACK_A"},
    "speed_invalid": {"bad": "SPEED"},
}
PERIOD = 0.03
CFG = load_config("toyota_rav4_tss2")
CAR = Car()


def _cc(accel: float, guard: GuardState, state: EcuState, engaged: bool,
        inhibit: Inhibit = Inhibit.NONE) -> CarControl:
    return CarControl(10.0, accel, engaged, 3, guard, state, 0, inhibit)


def _frames(t: float, skip: str | None = None, bad: str | None = None, **state) -> list:
    out = []
    for msg in CAR.cycle(t, **state):
        name = CAR.layouts_by_id.get(msg.arbitration_id, "")
        if skip and name.startswith(skip):
            continue
        if bad and name == bad:
            msg.data[-1] ^= 0x01             # a corrupt checksum: the receiver must reject it
        out.append(msg)
    return out


def _accel_cmd(guard: GuardState, state: EcuState, engaged: bool, condition: str, request: float,
               inhibit: Inhibit = Inhibit.NONE) -> tuple[float, int]:
    """(ACCEL_CMD, CANCEL_REQ) of the one command cycle at the end of: the driver engaging with every
    condition fine (the core NOMINAL, braking at 1 m/s^2), then 0.18 s of `condition`'s frames."""
    itf = ToyotaRav4Tss2Interface(CFG)
    panda = PandaFeed()
    acc = itf.output("ACC_CONTROL")
    opts = dict(CONDITIONS[condition])
    never = opts.pop("cruise_never", False)
    skip, bad = opts.pop("skip", None), opts.pop("bad", None)
    t = 0.0

    def cycle(cc: CarControl | None, **frame_opts) -> tuple[float, int] | None:
        for msg in _frames(t, **frame_opts):
            itf.receive(msg, t)
            panda.rx(msg)
        itf.car_state(t)
        if cc is None:
            return None
        frame = acc.channel.frame(acc.signals(cc), t)
        acc.channel.commit()
        assert panda.tx(frame), panda.report()
        sig = CAR.layouts["ACC_CONTROL"].unpack(frame.data)
        return sig["ACCEL_CMD"], int(sig["CANCEL_REQ"])

    warm = _cc(-1.0, GuardState.NOMINAL, EcuState.ACTIVE, True)
    for k in range(12):                      # cruise off, then the rising edge of CRUISE_ACTIVE
        t = round(k * PERIOD, 6)
        got = cycle(warm, cruise=0 if (k < 4 or never) else 1)
    if not never:
        assert got == (pytest.approx(-1.0), 0)    # engaged: the request goes out
    for k in range(12, 18):                  # the condition, long enough for a stale input
        t = round(k * PERIOD, 6)
        cycle(None, skip=skip, cruise=0 if never else opts.get("cruise", 1),
              **{k2: v for k2, v in opts.items() if k2 != "cruise"})
    t = round(18 * PERIOD, 6)
    return cycle(_cc(request, guard, state, engaged, inhibit), skip=skip, bad=bad, cruise=0 if never else opts.get("cruise", 1),
                 **{k2: v for k2, v in opts.items() if k2 != "cruise"})


def test_the_code_table_is_the_rule_and_covers_every_guard_state() -> None:
    assert set(GUARD_ACTUATION) == set(GuardState)
    assert ACTUATING_GUARD_STATES == EXPECTED_ACTUATING
    assert all(why for _on, why in GUARD_ACTUATION.values())


CASES = [(g, s, eng) for g in GuardState for s in EcuState for eng in (True, False)]


@pytest.mark.parametrize("guard,state,engaged", CASES,
                         ids=[f"{g.name}-{s.name}-{'eng' if e else 'diseng'}" for g, s, e in CASES])
def test_accel_cmd_is_zero_exactly_where_the_rule_says(guard: GuardState, state: EcuState, engaged: bool) -> None:
    for condition, request in itertools.product(CONDITIONS, (-1.0, 1.0)):
        a, _cancel = _accel_cmd(guard, state, engaged, condition, request)
        may = (condition == "ok" and engaged and state is EcuState.ACTIVE and guard in EXPECTED_ACTUATING)
        if may:
            # braking passes at once; a rise from -1.0 is limited to 4 m/s^3 over the 0.21 s since
            assert a == pytest.approx(-1.0 if request < 0 else -1.0 + 4.0 * 0.21, abs=1e-3), (condition, request, a)
        else:
            assert a == 0.0, (condition, request, a)


@pytest.mark.parametrize("inhibit", list(Inhibit))
def test_a_core_that_cannot_engage_cancels_the_hand_over(inhibit: Inhibit) -> None:
    """The driver engaged cruise, the core is not engaged: ACCEL_CMD 0 would ask the PCM to hold the
    speed, so unless the core is only settling (or engaged) the ECU cancels (CANCEL_REQ 1)."""
    cancel_expected = inhibit not in (Inhibit.NONE, Inhibit.SETTLING)
    for guard in GuardState:
        a, cancel = _accel_cmd(guard, EcuState.INIT, False, "ok", -1.0, inhibit)
        assert a == 0.0 and cancel == int(cancel_expected), (guard, inhibit, a, cancel)
    # not while the driver drives: nothing to cancel
    a, cancel = _accel_cmd(GuardState.NOMINAL, EcuState.INIT, False, "cruise_never_engaged", -1.0, inhibit)
    assert (a, cancel) == (0.0, 0)
