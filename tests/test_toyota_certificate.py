"""The RAV4 table's certificate: bound to its loop, on the RAV4's own bus
timing, and the certified guard in the RAV4 HIL (lockstep, every frame through the panda rules).

The certificate's claim is for the modelled loop: the velocity law applied at once (no actuator
lag), the lead's acceleration within [d_min, d_max]. So the HIL checks here run with ``lag_s = 0``
(the default 0.3 s lag is docs/toyota_rav4.md's lag study, outside the claim); what they apply is
the interface's ACCEL_CMD held for a cycle, which the proof does not cover: these are checks of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fs_ecu.ecu.guard import Guard, GuardState
from fs_ecu.ecu.states import EcuState, Fault
from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.model.table import SafetyTable, default_table_path
from hil.drives import load_drive
from hil.harness import ReplayOptions, resolve_ecu, run_replay
from hil.metrics import replay_metrics
from hil.synthetic import builtin_drive
from offline_reach.certify.core import BIT_W, certify, config_of_table, read_certificate
from offline_reach.certify.params import CertifyParams
from panda_helpers import assert_panda_clean

pytest.importorskip("opendbc", reason="the RAV4 layouts need opendbc (the `toyota` extra)")

NAME = "toyota_rav4_tss2"
REAL = "rav4_drive_2020-07-08_1hz.csv"
CFG = load_config(NAME)
TABLE = SafetyTable.load(default_table_path(NAME))
OC = int(Fault.OUTSIDE_CERTIFIED)
CERTIFIED_STATES = (int(GuardState.NOMINAL), int(GuardState.OVERRIDE))
SETUP = resolve_ecu(NAME, "default")     # the shipped table and fallback, as fs-hil replay --vehicle uses them


@pytest.fixture(scope="module")
def offline():
    """The stored certificate with its F bound rebuilt (offline): membership of I = W cells u F."""
    return read_certificate(TABLE)


def _rav4_steps() -> tuple[float, float, float]:
    """One encoding step of gap, rel speed and ego speed on the RAV4's bus, from the opendbc layouts."""
    from fs_ecu.can.opendbc_dbc import merged_database
    from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC
    db = merged_database(PT_DBC, RADAR_DBC)
    track = db.get_message_by_name("TRACK_A_0")
    speed = db.get_message_by_name("SPEED").get_signal_by_name("SPEED")
    assert speed.unit == "km/h"
    return (float(track.get_signal_by_name("LONG_DIST").scale), float(track.get_signal_by_name("REL_SPEED").scale),
            float(speed.scale) / 3.6)


# ------------------------------------------------------------------ the stored certificate
def test_shipped_table_carries_the_certificate_of_its_own_loop() -> None:
    from fs_ecu.vehicles.toyota_rav4_tss2.carstate import ToyotaReceiver
    cert = TABLE.certificate()
    assert cert is not None
    meta = cert.meta
    # bound to the closed loop the profile runs (the table's hash, and so the TABLE_ID, unchanged)
    assert meta["params_sha256"] == TABLE.params_sha256 == CFG.params_sha256()
    assert meta["profile"] == NAME
    # T is ACC_CONTROL's period, not the fs_ecu DBC's 20 Hz
    assert meta["T"] == pytest.approx(1.0 / CFG.ecu.cmd_rate_hz, abs=1e-12) and meta["T"] == pytest.approx(0.03)
    # the input ages are exactly the receiver's freshness limits (3 periods of SPEED and of TRACK_A)
    rx = ToyotaReceiver(CFG)
    assert meta["latency_ego_s"] == pytest.approx(rx.by_name["SPEED"].timeout_s, abs=1e-12) == pytest.approx(0.06)
    tracks = {rx.by_name[f"TRACK_A_{i}"].timeout_s for i in range(16)}
    assert len(tracks) == 1 and meta["latency_radar_s"] == pytest.approx(tracks.pop(), abs=1e-12)
    # the error bounds are one step of the RAV4's own encoding
    eg, er, ee = _rav4_steps()
    bounds = meta["error_bounds"]
    assert (bounds["gap"], bounds["rel_speed"]) == pytest.approx((eg, er)) and bounds["ego_speed"] == pytest.approx(ee)
    assert (cert.n_g, cert.n_r, cert.n_e) == pytest.approx((eg, er, ee))
    # the fallback it certifies is the one the guard runs: full braking held through 30 ms
    assert meta["fallback"] == CFG.fallback().to_meta() and meta["fallback"]["hold_s"] == pytest.approx(0.03)
    snd = meta["soundness_tests"]
    assert snd["one_period"]["samples"] > 100_000 and snd["one_period"]["escapes"] == 0
    assert snd["one_period"]["criterion_violations"] == 0
    assert snd["closed_loop"]["criterion_violations"] == 0 and snd["closed_loop"]["exits_from_invariant"] == 0
    assert meta["coverage"]["in_W"] >= 0.9              # the certificate's coverage target, on this loop too
    assert Guard(CFG, TABLE).certificate is not None     # the ECU's guard uses it


def test_certify_takes_the_rav4_assumptions_from_its_profile() -> None:
    cp = CertifyParams.from_config(CFG)
    assert (cp.T, cp.latency_radar_s, cp.latency_ego_s) == pytest.approx((0.03, 0.15, 0.06))
    assert (cp.e_gap, cp.e_rel, cp.e_ego) == pytest.approx(_rav4_steps())
    # the table's build record names its profile: its ecu/guard settings, not EcuConfig()'s 20 Hz
    found = config_of_table(TABLE)
    assert found.ecu == CFG.ecu and found.guard == CFG.guard
    assert CertifyParams.from_config(config_of_table(TABLE, EcuConfig())).T == pytest.approx(0.05)
    # the stored mask is what certify derives from the profile today
    res = certify(TABLE)
    stored = TABLE.certificate()
    assert res.meta["T"] == stored.meta["T"] and np.array_equal(res.mask, stored.mask)


# ------------------------------------------------------------------ the certified guard in the HIL
def _inside_i(off, tr: dict) -> np.ndarray:
    """The true state in I = (W's cells) u F, per trace row (False without a lead)."""
    g, e = tr["gap"], tr["v"]
    r = tr["lead_v"] - e
    ok = np.isfinite(g) & np.isfinite(r)
    g0, r0 = np.where(ok, g, 0.0), np.where(ok, r, 0.0)
    in_w = (off.mask_at(np.where(ok, g, -1.0), r0, e) & BIT_W) > 0
    return ok & (in_w | off.in_f(g0, r0, e))


def _engaged(tr: dict) -> np.ndarray:
    """The car follows ACC_CONTROL and the core is engaged."""
    return (tr["engaged"] == 1) & (tr["ecu_state"] == int(EcuState.ACTIVE))


def _oc_episodes(off, tr: dict, inside: np.ndarray) -> dict[str, int]:
    """Each run of OUTSIDE_CERTIFIED rows while engaged, by its cause at its first row.

    The run-time rule says "outside" (docs/certify.md) where the claim does not reach:
    * entry: the state has not been certified on this lead since the ECU engaged or the lead
      appeared (the claim starts at a certified entry; a cut-in is not one);
    * left_i: the true state is, or just was, outside I (only an input or lead outside the
      model's bounds moves a certified state out);
    * far_edge: the candidate box reaches a far edge of the grid (the HJ rule decides there);
    * lead_bounds: the lead's acceleration over the last 0.1 s is beyond [d_min, d_max].
    Anything else is 'unexplained'.
    """
    eng, gs = _engaged(tr), tr["guard_state"].astype(int)
    oc = (tr["fault"].astype(int) & OC) > 0
    seg, t = tr["segment"].astype(int), tr["t"]
    lead = np.isfinite(tr["gap"]) & (gs != int(GuardState.NO_LEAD))
    rel = tr["lead_v"] - tr["v"]
    d_lo, d_hi = CFG.disturbance.d_min, CFG.disturbance.d_max
    g_top, r_top = float(off.gap[-1]), float(off.rel_speed[-1])
    out = {"entry": 0, "left_i": 0, "far_edge": 0, "lead_bounds": 0, "unexplained": 0}
    known = False
    for i in range(1, len(t)):
        if not (eng[i] and lead[i]) or seg[i] != seg[i - 1]:
            known = False
        if not (eng[i] and oc[i]) or (eng[i - 1] and oc[i - 1]):
            if eng[i] and lead[i] and not oc[i] and gs[i] in CERTIFIED_STATES:
                known = True
            continue
        j = max(i - 10, 0)
        acc = (tr["lead_v"][i] - tr["lead_v"][j]) / max(t[i] - t[j], 1e-9)
        box = off.candidate_box(tr["gap"][i], rel[i], tr["v"][i]) if lead[i] else (0, np.inf, 0, np.inf, 0, 0)
        if not known:
            out["entry"] += 1
        elif not (inside[i] and inside[i - 1]):
            out["left_i"] += 1
        elif box[1] > g_top - 0.5 or box[3] > r_top - 0.1:   # the ECU's measurement is within ~a step of this
            out["far_edge"] += 1
        elif not (d_lo - 0.1 <= acc <= d_hi + 0.1):
            out["lead_bounds"] += 1
        else:
            out["unexplained"] += 1
        known = False
    return out


def _replay(drive):
    res = run_replay(drive, SETUP, ReplayOptions(vehicle=NAME, lag_s=0.0))
    assert_panda_clean(res.frames["panda"])
    assert res.frames["lost"] == 0
    assert replay_metrics(res, drive)["collisions"] == 0
    return res, res.trace


def test_certified_guard_keeps_the_lagless_loop_inside_i(offline) -> None:
    """A lead braking at 3.5 m/s^2 (= d_min): the certified loop stays in I, never 'outside', and uses
    the certified fallback."""
    assert SETUP.table is not None and SETUP.table.certificate() is not None
    res, tr = _replay(builtin_drive("demo_braking"))
    eng = _engaged(tr) & np.isfinite(tr["gap"])
    inside = _inside_i(offline, tr)
    assert eng.sum() > 1000
    assert inside[eng].all(), tr["t"][eng & ~inside][:5]
    assert not ((tr["fault"].astype(int) & OC) > 0)[_engaged(tr)].any()
    gs = tr["guard_state"].astype(int)[eng]
    assert (gs == int(GuardState.OVERRIDE)).sum() > 10 and set(gs) <= set(CERTIFIED_STATES)
    assert np.min(tr["gap"][eng] - CFG.criterion.h * tr["v"][eng]) > 0.0


def test_a_cut_in_is_outside_until_certified_then_never_again(offline) -> None:
    """A lead cutting in 20 m ahead of 25 m/s: OUTSIDE_CERTIFIED at the cut-in (the certificate is in
    use and the entry is not certified), then certified for the rest of the drive."""
    res, tr = _replay(builtin_drive("demo_cut_in"))
    eng = _engaged(tr)
    oc = ((tr["fault"].astype(int) & OC) > 0) & eng
    assert oc.any()
    causes = _oc_episodes(offline, tr, _inside_i(offline, tr))
    assert causes == {"entry": 1, "left_i": 0, "far_edge": 0, "lead_bounds": 0, "unexplained": 0}, causes
    last = int(np.flatnonzero(oc)[-1])
    after = eng & (np.arange(len(oc)) > last)
    assert after.sum() > 500 and _inside_i(offline, tr)[after].all()


@pytest.mark.slow
def test_real_drive_certified_guard(shared_data: Path, offline) -> None:
    """The 28-minute drive, lagless: 0 collisions, 0 panda-blocked frames, and every OUTSIDE_CERTIFIED
    episode while engaged has one of the run-time rule's causes (none while certified inside I)."""
    drive = load_drive(str(shared_data / REAL))
    res, tr = _replay(drive)
    inside = _inside_i(offline, tr)
    causes = _oc_episodes(offline, tr, inside)
    assert causes["unexplained"] == 0, causes
    eng = _engaged(tr) & np.isfinite(tr["gap"])
    oc = (tr["fault"].astype(int) & OC) > 0
    assert (eng & inside & ~oc).sum() > 0.9 * eng.sum(), causes


def test_the_lag_study_says_a_car_outside_the_interval_and_every_cycle_is_flagged() -> None:
    """toyota_rav4_tss2_lag on its certified 4-D guard: a car inside [0.2, 0.6] s (dead time 0.1 s) keeps the
    certificate; a 1.0 s car is said before the run, the certificate is set aside and every cycle carries
    OUTSIDE_CERTIFIED; the RAV4 profile without the block (the 3-D table) is uncertified for any lag."""
    from hil.vehicles.toyota_rav4_tss2.lag import lag_row

    said: list[str] = []
    inside = lag_row("hard_brake@0:25", 0.4, "toyota_rav4_tss2_lag", 0.1, say=said.append)
    assert not said and inside["certificate"] == "used" and inside["actuator_note"] is None
    assert inside["outside_share"] < 1.0 and inside["collisions"] == 0
    outside = lag_row("hard_brake@0:25", 1.0, "toyota_rav4_tss2_lag", 0.1, say=said.append)
    assert len(said) == 1 and "lag 1 s" in said[0] and "tau_a in [0.2, 0.6] s" in said[0]
    assert outside["certificate"] == "set aside" and outside["outside_share"] == 1.0
    flat = lag_row("hard_brake@0:25", 0.3, "toyota_rav4_tss2", 0.0, say=said.append)
    assert len(said) == 2 and flat["certificate"] == "set aside" and flat["outside_share"] == 1.0
    at_zero = lag_row("hard_brake@0:25", 0.0, "toyota_rav4_tss2", 0.0, say=said.append)
    assert len(said) == 2 and at_zero["certificate"] == "used"
