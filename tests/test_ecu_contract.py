"""The ECU's contract, one base class swept over every vehicle x its profiles, with and without a table.

In the style of opendbc's safety tests (``safety/tests/common.py``): the base :class:`EcuContract`
states what every configuration must do, the generated subclasses only set class constants (one
per vehicle of :data:`vehicle_benches.CARS`, per profile that vehicle runs, with its table and
without). Every check runs the real EcuNode with the vehicle's real interface on python-can's
virtual bus, fed frames its car encodes from the vehicle's layouts (tests/vehicle_benches.py):

* no standard ID other than the vehicle's inputs (all 2048 swept) changes a single output byte;
* each of the car's malformed frames is rejected for its reason, each good twin accepted (our
  DBC: raw values one LSB around every limit of every input signal; every vehicle: a wrong DLC,
  an extended ID; the RAV4: its checksum and plausibility checks);
* a stale input disengages within ``ceil(stale_after / cmd_period) + 1`` command cycles;
* the ECU engages only inside the safe set: at states dense around V = margin + hysteresis (as
  the interface receives them, quantised to its layouts) it engages exactly where
  V > margin + hysteresis (and the certificate allows the FollowerStopper); without a table:
  never, unless allowed;
* every guard state gates engagement as the core's rule says: NO_LEAD and NOMINAL engage,
  UNVERIFIED (off the table's grid) never; DISABLED only where allowed; closing on the lead once
  engaged gives OVERRIDE or OUTSIDE_FS (engaged) or UNVERIFIED (disengaged, for good).
"""

from __future__ import annotations

import math
import random
from collections import Counter

import can
import numpy as np
import pytest

from fs_ecu.ecu.guard import GuardState, load_guard_table
from fs_ecu.ecu.states import EcuState
from fs_ecu.model.certificate import DECIDE_FS
from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.model.table import SafetyTable
from fs_ecu.vehicles import vehicle_names

from ecu_helpers import linear_gap_table
from vehicle_benches import CARS, DT, VehicleBench

class EcuContract:
    """Base: subclasses set VEHICLE, PROFILE and WITH_TABLE (and pytest collects only them)."""

    VEHICLE: str = ""
    PROFILE: str = ""
    WITH_TABLE: bool = True
    STEADY = dict(gap=120.0, rel=0.0, ego=10.0)  # a free-enough road: inside the safe set of every table
    T_ENGAGED = 1.0                               # s of steady inputs after which the ECU is engaged

    # ------------------------------------------------------------ fixtures
    @classmethod
    def config(cls) -> EcuConfig:
        return load_config(cls.PROFILE)

    @classmethod
    def table(cls) -> SafetyTable | None:
        if not cls.WITH_TABLE:
            return None
        cfg = cls.config()
        # the shipped table; a profile that ships none (paper_literal) gets a small exact one
        return load_guard_table(cfg, "default") or linear_gap_table(cfg, offset=5.0, gap_max=160.0)

    def bench(self, allow_unverified: bool | None = None) -> VehicleBench:
        allow = (not self.WITH_TABLE) if allow_unverified is None else allow_unverified
        return VehicleBench(self.VEHICLE, self.config(), self.table(), allow)

    @staticmethod
    def value(table: SafetyTable, gap: float, rel: float, ego: float) -> float:
        g, r = table.clamp_query(gap, rel)
        return float(table.value_at(g, r, ego))

    # ---------------------------------------------------------- contracts
    def test_engages_on_steady_valid_input(self) -> None:
        with self.bench() as b:
            b.drive(self.T_ENGAGED, **self.STEADY)
            assert b.engaged()[-1]

    def test_unknown_ids_never_change_the_output(self) -> None:
        """All 2048 standard IDs but the vehicle's inputs, random payloads, interleaved: output bytes identical."""
        runs = []
        for flood in (False, True):
            with self.bench() as b:
                ours = set(b.interface.rx_ids)
                rng = random.Random(2048)
                foreign = [can.Message(arbitration_id=fid, data=rng.randbytes(rng.randint(0, 8)), is_extended_id=False)
                           for fid in range(0x800) if fid not in ours]
                rng.shuffle(foreign)
                k_end = int(round(1.5 / DT))
                per_tick = math.ceil(len(foreign) / k_end)
                b.drive(1.5, **self.STEADY,
                        extra=(lambda k: foreign[k * per_tick:(k + 1) * per_tick]) if flood else None)
                runs.append([(m.arbitration_id, bytes(m.data)) for m in b.raw_out])
                assert b.stats.unknown_ids == (len(foreign) if flood else 0)
                assert b.stats.rejected_total == 0
        assert runs[0] == runs[1] and runs[0]

    def test_malformed_frames_are_rejected_for_their_reason(self) -> None:
        """The car's cases, one at a time after a steady drive: the rejection counted by its reason, or none."""
        with self.bench() as b:
            b.drive(0.3, **self.STEADY)
            cases = list(b.car.cases(b.t))
            assert any(r is None for *_, r in cases) and any(r is not None for *_, r in cases)
            for label, msg, reason in cases:
                before = Counter(b.stats.rejected)
                b.send(msg)
                b.service(b.t)
                delta = Counter(b.stats.rejected)
                delta.subtract(before)
                assert +delta == (Counter({reason: 1}) if reason is not None else Counter()), label

    @pytest.mark.parametrize("silent", ["radar", "ego"])
    def test_stale_input_disengages_within_n_cycles(self, silent: str) -> None:
        cfg = self.config()
        ecu = cfg.ecu
        period = ecu.radar_period_s if silent == "radar" else ecu.ego_period_s
        stale_after = ecu.stale_periods * period
        cmd_period = 1.0 / ecu.cmd_rate_hz
        n = math.ceil(stale_after / cmd_period + 1e-9) + 1
        with self.bench() as b:
            b.drive(self.T_ENGAGED, **self.STEADY)
            assert b.engaged()[-1]
            t_last = b.t
            inputs = dict(self.STEADY)
            inputs["gap" if silent == "radar" else "ego"] = None
            b.drive(self.T_ENGAGED + 1.0, **inputs)
            t_off = next(t for t, cc in b.cycles if t > t_last and not cc.engaged)
            assert t_off <= t_last + n * cmd_period + 1e-9
            assert all(not cc.engaged for t, cc in b.cycles if t >= t_off)

    def test_engages_only_inside_the_safe_set(self) -> None:
        table = self.table()
        cfg = self.config()
        if table is None:   # no table: never engages unless --allow-unverified
            with self.bench(allow_unverified=False) as b:
                b.drive(self.T_ENGAGED, **self.STEADY)
                assert not any(b.engaged())
            return
        release = cfg.guard.margin + cfg.guard.hysteresis
        states = self._states_around(table, release)
        assert any(v > release for *_, v in states) and any(v <= release for *_, v in states)
        cert = table.certificate()
        for gap, rel, ego, _v in states:
            with self.bench() as b:
                b.drive(self.T_ENGAGED, gap=gap, rel=rel, ego=ego)
                cs = b.car_state()   # the state as received (the layouts quantise it)
                assert cs.lead_valid and abs(cs.lead_gap - gap) < 0.1, (gap, cs)
                v = self.value(table, cs.lead_gap, cs.lead_rel_speed, cs.ego_speed)
                # with a certificate, entering also needs every cell the state may be in to allow FS
                certified = cert is None or cert.decide(cs.lead_gap, cs.lead_rel_speed, cs.ego_speed,
                                                        False) == DECIDE_FS
                engaged = b.engaged()
                if v > release and certified:
                    assert engaged[-1], (cs, v)
                else:
                    assert not any(engaged), (cs, v)

    def _states_around(self, table: SafetyTable, release: float) -> list[tuple[float, float, float, float]]:
        """On-grid states (0.01 quantised) whose V is closest to `release`, from both sides."""
        out = []
        for rel, ego in ((0.0, 10.0), (-2.0, 15.0)):
            gaps = np.round(np.arange(1.0, 80.0, 0.01), 2)
            vals = np.array([self.value(table, float(g), rel, ego) for g in gaps])
            ok = np.isfinite(vals)
            above = np.where(ok & (vals > release))[0]
            below = np.where(ok & (vals <= release))[0]
            # a few steps away from the boundary too: a layout coarser than 0.01 may move a state across it
            for idx, pick in ((above, np.argsort(vals[above])[:1]), (below, np.argsort(-vals[below])[:1]),
                              (above, np.argsort(vals[above])[8:9]), (below, np.argsort(-vals[below])[8:9])):
                for i in idx[pick] if idx.size else ():
                    out.append((float(gaps[i]), rel, ego, float(vals[i])))
        return out

    # ------------------------------------------------------- guard states
    def test_no_lead_engages_only_with_a_table_or_allowed(self) -> None:
        with self.bench(allow_unverified=False) as b:
            b.drive(self.T_ENGAGED, gap=math.inf, ego=10.0)
            states = {cc.guard_state for _t, cc in b.cycles[-20:]}
            assert states == {GuardState.NO_LEAD}
            assert b.engaged()[-1] == self.WITH_TABLE

    def test_off_the_grid_never_engages(self) -> None:
        table = self.table()
        with self.bench(allow_unverified=False) as b:
            if table is None:
                b.drive(self.T_ENGAGED, **self.STEADY)
                assert {cc.guard_state for _t, cc in b.cycles[-20:]} == {GuardState.UNVERIFIED}
            else:
                ego = float(table.ego_speed[-1]) + 2.0        # above the table's ego axis
                b.drive(self.T_ENGAGED, gap=60.0, rel=0.0, ego=ego)
                assert {cc.guard_state for _t, cc in b.cycles[-20:]} == {GuardState.UNVERIFIED}
            assert not any(b.engaged())

    def test_without_a_table_allowed_is_disabled_and_engages(self) -> None:
        if self.WITH_TABLE:
            pytest.skip("a table is loaded: DISABLED is the state of no table")
        with self.bench(allow_unverified=True) as b:
            b.drive(self.T_ENGAGED, **self.STEADY)
            assert {cc.guard_state for _t, cc in b.cycles[-20:]} == {GuardState.DISABLED}
            assert b.engaged()[-1]

    def test_closing_on_the_lead_once_engaged(self) -> None:
        """Engaged on a free road, the lead suddenly close: the guard leaves NOMINAL at once; engaged unless off the grid."""
        if not self.WITH_TABLE:
            pytest.skip("no table: no guard states but DISABLED / UNVERIFIED")
        with self.bench() as b:
            b.drive(self.T_ENGAGED, **self.STEADY)
            assert b.engaged()[-1] and b.cycles[-1][1].guard_state in (GuardState.NOMINAL, GuardState.NO_LEAD)
            n0 = len(b.cycles)
            b.drive(self.T_ENGAGED + 0.5, gap=2.0, rel=-3.0, ego=10.0)
            phase = [cc for _t, cc in b.cycles[n0:]]
            seen_unverified = False
            for cc in phase[3:]:   # the first cycles may still see the free road (frames in flight, selection)
                assert cc.guard_state in (GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.UNVERIFIED), cc
                seen_unverified |= cc.guard_state is GuardState.UNVERIFIED
                assert cc.engaged == (not seen_unverified), cc
                if seen_unverified:
                    assert cc.state is EcuState.FAIL_SAFE


def test_every_vehicle_has_a_contract_car() -> None:
    assert set(CARS) == set(vehicle_names())


# one contract class per vehicle x profile x (table, no table)
for _vehicle, _car in CARS.items():
    for _profile in _car.PROFILES:
        for _with in (True, False):
            _name = f"Test_{_vehicle}_{_profile}" + ("" if _with else "_no_table")
            globals()[_name] = type(_name, (EcuContract,), {"VEHICLE": _vehicle, "PROFILE": _profile,
                                                            "WITH_TABLE": _with})
