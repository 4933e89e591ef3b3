"""The ECU's contract, one base class subclassed per shipped profile, with and without its table.

In the style of opendbc's safety tests (``safety/tests/common.py``): the base :class:`EcuContract`
states what every configuration must do, the subclasses only set class constants. Every check
runs the real EcuNode on python-can's virtual bus with frames encoded from the DBC:

* no standard ID other than our inputs (all 2048 swept) changes a single output byte;
* a value just outside its DBC range is rejected, one just inside accepted (raw values
  around every limit of every input signal);
* a stale input disengages within ``ceil(stale_after / cmd_period) + 1`` command cycles;
* the ECU engages only inside the safe set: at states dense around V = margin + hysteresis it
  engages exactly where V > margin + hysteresis (without a table: never, unless allowed).
"""

from __future__ import annotations

import math
import random

import can
import numpy as np
import pytest

from fs_ecu.can.codec import Reject
from fs_ecu.can.crc import frame_crc
from fs_ecu.ecu.guard import load_guard_table
from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.model.certificate import DECIDE_FS
from fs_ecu.model.table import SafetyTable

from ecu_helpers import DT, Harness, linear_gap_table

RX = ("EGO_SPEED", "RADAR_LEAD")


class EcuContract:
    """Base: subclasses set PROFILE and WITH_TABLE (and pytest collects only them)."""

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

    def harness(self, allow_unverified: bool | None = None) -> Harness:
        allow = (not self.WITH_TABLE) if allow_unverified is None else allow_unverified
        return Harness(self.config(), table=self.table(), allow_unverified=allow)

    @staticmethod
    def value(table: SafetyTable, gap: float, rel: float, ego: float) -> float:
        g, r = table.clamp_query(gap, rel)
        return float(table.value_at(g, r, ego))

    # ---------------------------------------------------------- contracts
    def test_engages_on_steady_valid_input(self) -> None:
        with self.harness() as h:
            h.drive(self.T_ENGAGED, **self.STEADY)
            assert h.last_cmd()["ENGAGED"] == 1

    def test_unknown_ids_never_change_the_output(self) -> None:
        """All 2048 standard IDs but our inputs, random payloads, interleaved: output bytes identical."""
        ours = {0x0C0, 0x0D0}
        rng = random.Random(2048)
        foreign = [can.Message(arbitration_id=fid, data=rng.randbytes(rng.randint(0, 8)), is_extended_id=False)
                   for fid in range(0x800) if fid not in ours]
        rng.shuffle(foreign)
        runs = []
        for flood in (False, True):
            with self.harness() as h:
                k_end = int(round(1.5 / DT))
                for k in range(k_end):
                    h.t = k * DT
                    if k % 2 == 0:
                        h.send_ego(self.STEADY["ego"])
                    if k % 5 == 0:
                        h.send_radar(self.STEADY["gap"], self.STEADY["rel"])
                    if flood:
                        for msg in foreign[k * 14:(k + 1) * 14]:   # every ID once over the run
                            h.send_raw(msg)
                    h.service(k * DT)
                runs.append([(m.arbitration_id, bytes(m.data)) for m in h.raw_out])
                stats = h.node.codec.stats
                assert stats.unknown_ids == (len(foreign) if flood else 0)
                assert stats.rejected_total == 0
        assert runs[0] == runs[1]

    @pytest.mark.parametrize("message, signal", [("EGO_SPEED", "SPEED"), ("RADAR_LEAD", "LEAD_GAP"),
                                                 ("RADAR_LEAD", "LEAD_REL_SPEED")])
    def test_values_around_the_dbc_limits(self, message: str, signal: str) -> None:
        """Raw values one LSB either side of each DBC limit: outside rejected (RANGE), inside accepted."""
        with self.harness() as h:
            db = h.car.db
            msg = db.get_message_by_name(message)
            sig = msg.get_signal_by_name(signal)
            raw_lo = round((sig.minimum - sig.offset) / sig.scale)
            raw_hi = round((sig.maximum - sig.offset) / sig.scale)
            fits = range(-(1 << (sig.length - 1)), 1 << (sig.length - 1)) if sig.is_signed else range(1 << sig.length)
            raws = [r for r in (raw_lo - 1, raw_lo, raw_lo + 1, raw_hi - 1, raw_hi, raw_hi + 1) if r in fits]
            phys = {"SPEED": 10.0} if message == "EGO_SPEED" else {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0,
                                                                     "LEAD_VALID": 1}
            base = {n: round((v - msg.get_signal_by_name(n).offset) / msg.get_signal_by_name(n).scale)
                    for n, v in phys.items()}
            for raw in raws:
                genuine = h.car.encode(message, phys)     # not sent: it only takes the stream's next counter
                counter = genuine.data[6] & 0x0F
                data = bytearray(msg.encode({**base, signal: raw, "COUNTER": counter, "CHECKSUM": 0},
                                            scaling=False, strict=False, padding=False))
                data[7] = frame_crc(msg.frame_id, data[:7])
                before = h.node.codec.stats.rejected[Reject.RANGE]
                h.send_raw(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
                h.service(h.t)
                rejected = h.node.codec.stats.rejected[Reject.RANGE] - before
                assert rejected == (0 if raw_lo <= raw <= raw_hi else 1), (signal, raw)

    @pytest.mark.parametrize("silent", ["radar", "ego"])
    def test_stale_input_disengages_within_n_cycles(self, silent: str) -> None:
        cfg = self.config()
        ecu = cfg.ecu
        period = ecu.radar_period_s if silent == "radar" else ecu.ego_period_s
        stale_after = ecu.stale_periods * period
        cmd_period = 1.0 / ecu.cmd_rate_hz
        n = math.ceil(stale_after / cmd_period + 1e-9) + 1
        with self.harness() as h:
            h.drive(self.T_ENGAGED, **self.STEADY)
            assert h.last_cmd()["ENGAGED"] == 1
            t_last = h.t
            inputs = dict(self.STEADY)
            inputs["gap" if silent == "radar" else "ego"] = None
            h.drive(self.T_ENGAGED + 1.0, **inputs)
            t_off = next(t for t, s in h.commands if t > t_last and not s["ENGAGED"])
            assert t_off <= t_last + n * cmd_period + 1e-9
            assert all(not s["ENGAGED"] for t, s in h.commands if t >= t_off)

    def test_engages_only_inside_the_safe_set(self) -> None:
        table = self.table()
        cfg = self.config()
        if table is None:   # no table: never engages unless --allow-unverified
            with self.harness(allow_unverified=False) as h:
                h.drive(self.T_ENGAGED, **self.STEADY)
                assert all(s["ENGAGED"] == 0 for _, s in h.commands)
            return
        release = cfg.guard.margin + cfg.guard.hysteresis
        states = self._states_around(table, release)
        assert any(v > release for *_, v in states) and any(v <= release for *_, v in states)
        cert = table.certificate()
        for gap, rel, ego, v in states:
            with self.harness() as h:
                h.drive(self.T_ENGAGED, gap=gap, rel=rel, ego=ego)
                engaged = [s["ENGAGED"] for _, s in h.commands]
                # with a certificate, entering also needs every cell the state may be in to allow FS
                certified = cert is None or cert.decide(gap, rel, ego, False) == DECIDE_FS
                if v > release and certified:
                    assert engaged[-1] == 1, (gap, rel, ego, v)
                else:
                    assert not any(engaged), (gap, rel, ego, v)

    def _states_around(self, table: SafetyTable, release: float) -> list[tuple[float, float, float, float]]:
        """On-grid states (0.01 quantised, as sent) whose V is closest to `release`, from both sides."""
        out = []
        for rel, ego in ((0.0, 10.0), (-2.0, 15.0)):
            gaps = np.round(np.arange(1.0, 80.0, 0.01), 2)
            vals = np.array([self.value(table, float(g), rel, ego) for g in gaps])
            ok = np.isfinite(vals)
            above = np.where(ok & (vals > release))[0]
            below = np.where(ok & (vals <= release))[0]
            if above.size:
                i = above[np.argmin(vals[above])]
                out.append((float(gaps[i]), rel, ego, float(vals[i])))
            if below.size:
                i = below[np.argmax(vals[below])]
                out.append((float(gaps[i]), rel, ego, float(vals[i])))
        return out


class TestPaper(EcuContract):
    PROFILE = "paper"


class TestPaperNoTable(EcuContract):
    PROFILE, WITH_TABLE = "paper", False


class TestOriginalDistance(EcuContract):
    PROFILE = "original_distance"


class TestOriginalDistanceNoTable(EcuContract):
    PROFILE, WITH_TABLE = "original_distance", False


class TestOriginalHeadway(EcuContract):
    PROFILE = "original_headway"


class TestOriginalHeadwayNoTable(EcuContract):
    PROFILE, WITH_TABLE = "original_headway", False


class TestPaperLiteral(EcuContract):
    PROFILE = "paper_literal"


class TestPaperLiteralNoTable(EcuContract):
    PROFILE, WITH_TABLE = "paper_literal", False
