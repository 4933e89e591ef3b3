"""HIL regressions of the supervisor: engaging outside the safe set, and cut-ins into it.

Each drive is replayed in closed loop against the real EcuNode over the virtual bus, with the
shipped paper tables (guarded) and with the FollowerStopper alone (no table, allow-unverified).

* Engagement at V < 0 (close_brake family: a driver ~1 m behind a lead that brakes at d_min).
  The guarded ECU must not engage while the state is outside the safe set, so the driver keeps
  the car (the recording, replayed within 0.1 m), where the FollowerStopper alone engages.
  It first engaged there, braked at 3 m/s^2 and crashed (min gap -2.6 m on that drive).
* A cut-in to a state outside the safe set while engaged (cut_in_close family). The guarded ECU
  never collides where FS alone does not, and its min gap is >= FS alone's - 0.1 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.ecu.guard import GuardState
from hil.harness import ReplayOptions, resolve_ecu, run_replay
from hil.synthetic import close_brake_drive, cut_in_drive

GUARDED = resolve_ecu("paper", "default")
ALONE = resolve_ecu("paper", "none", allow_unverified=True)
pytestmark = pytest.mark.skipif(GUARDED.table is None, reason="no shipped paper table")
RELEASE = GUARDED.config.guard.margin + GUARDED.config.guard.hysteresis


def _min_gap(res) -> float:
    tr = res.trace
    return float(np.nanmin(np.where(tr["present"], tr["gap"], np.nan)))


def _engage_onsets(res) -> np.ndarray:
    eng = res.trace["engaged"].astype(int)
    return np.flatnonzero(np.diff(eng) > 0) + 1


CLOSE = [dict(gap0=g, t_brake=tb, v_lead=v) for g in (0.8, 1.2, 2.0) for tb in (0.3, 0.5, 1.0) for v in (6.0, 10.0)]


@pytest.mark.parametrize("kw", CLOSE, ids=lambda kw: "gap{gap0}-tb{t_brake}-v{v_lead}".format(**kw))
def test_no_engagement_outside_the_safe_set(kw) -> None:
    drive = close_brake_drive(**kw)
    guarded = run_replay(drive, GUARDED)
    alone = run_replay(drive, ALONE)
    table = GUARDED.table
    tr = guarded.trace
    for i in _engage_onsets(guarded):
        # engaged only once the state the ECU saw was inside the safe set with the hysteresis
        assert tr["guard_state"][i] == GuardState.NOMINAL
        v = table.value_at(float(tr["gap"][i]), float(tr["lead_v"][i] - tr["v"][i]), float(tr["v"][i]))
        assert v > RELEASE - 0.3, (kw, float(tr["t"][i]), v)   # 0.3 m: the plant moved on since the ECU's sample
    human = float(np.nanmin(drive.gap))
    assert _min_gap(guarded) > 0.0 and not any(e["event"] == "collision" for e in guarded.events)
    if _min_gap(alone) > 0.0:
        assert _min_gap(guarded) > 0.0
    # not engaged while it mattered: what happened is the driver's recording
    assert _min_gap(guarded) >= min(human, _min_gap(alone)) - 0.1, (kw, _min_gap(guarded), human, _min_gap(alone))
    assert alone.trace["engaged"][int(0.6 / 0.01)] == 1      # FS alone engages at V < 0 within 0.5 s


CUT = [dict(v=v, gap=g, rel=r) for v, g in ((6.0, 2.0), (12.0, 3.0), (12.0, 5.0), (20.0, 4.0), (20.0, 7.0),
                                            (28.0, 5.0), (28.0, 10.0)) for r in (-4.0, 0.0)]


@pytest.mark.parametrize("kw", CUT, ids=lambda kw: "v{v}-gap{gap}-rel{rel}".format(**kw))
def test_cut_in_outside_the_safe_set_is_never_worse_than_fs_alone(kw) -> None:
    assert GUARDED.table.value_at(kw["gap"], kw["rel"], kw["v"]) <= GUARDED.config.guard.margin  # outside
    drive = cut_in_drive(**kw)
    opt = ReplayOptions(acquire="collide")     # the car cuts in where recorded, however close
    guarded = run_replay(drive, GUARDED, opt)
    alone = run_replay(drive, ALONE, opt)
    t_cut = np.searchsorted(guarded.trace["t"], 10.0)
    assert guarded.trace["engaged"][t_cut - 1] == 1          # engaged on the free road before the cut-in
    g_col = any(e["event"] == "collision" for e in guarded.events)
    a_col = any(e["event"] == "collision" for e in alone.events)
    assert not g_col or a_col, kw
    assert _min_gap(guarded) >= _min_gap(alone) - 0.1, (kw, _min_gap(guarded), _min_gap(alone))
    # the guard saw the cut-in outside the safe set and acted on it, engaged
    after = slice(t_cut, t_cut + 50)
    assert set(guarded.trace["guard_state"][after].tolist()) & {GuardState.OVERRIDE, GuardState.OUTSIDE_FS}
    assert guarded.trace["engaged"][after].all()


@pytest.mark.parametrize("name", ["rav4_drive_2020-07-08_1hz.csv", "rav4_drive_2020-07-26_1hz.csv"])
def test_real_drives_have_no_fail_safe_caused_by_the_grid(shared_data, name) -> None:
    """Leads pulling away faster than the grid's +15 m/s, or farther than 160 m, stay verified (clamped)."""
    from hil.drives import load_drive
    res = run_replay(load_drive(str(shared_data / name)), GUARDED)
    tr = res.trace
    engaged_once = np.flatnonzero(tr["engaged"] > 0)
    assert engaged_once.size
    after = slice(int(engaged_once[0]), None)
    assert not (tr["guard_state"][after] == GuardState.UNVERIFIED).any()
    fail_safe = [e for e in res.events if e["event"] == "fail_safe"]
    assert not [e for e in fail_safe if e["fault"] & 0x40], fail_safe     # GUARD_UNVERIFIED
    assert not any(e["event"] == "collision" for e in res.events)
