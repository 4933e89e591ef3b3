"""Invariant oracle: what the ECU may do, re-derived from the raw frames it was given.

The oracle reads every frame delivered to the ECU and every frame the ECU sent,
and checks after each service:

* ``limits``: SPEED_CMD finite, in [0, r]; engaged, never above the
  controller's (or, in OVERRIDE, the fallback's) target and rising no faster
  than max_accel; disengaged, never rising;
* ``engaged_bad_input``: ENGAGED=1 only if both inputs are fresh (a valid
  frame within stale_periods of their period) and valid (the newest frame on
  the ID was not rejected), the state is on the table grid, read beyond a
  clamped far edge at the edge (or no lead) and the table is present (or
  --allow-unverified); a 0 -> 1 transition only after reengage_cycles cycles
  that were also inside the safe set with the hysteresis (V > margin +
  hysteresis, or no lead);
* outside the safe set (V <= margin) the guard must say OVERRIDE (the
  fallback's target) or OUTSIDE_FS (the FollowerStopper's, allowed only where
  the fallback's own table gives the fallback the worse worst case), or, with
  a certified table, NOMINAL where the certificate's own (offline, numba)
  decision certifies the FollowerStopper for this measurement; with a
  certificate, engaging also needs that certified decision (inside W). A
  certificate whose assumptions the loop does not meet (:func:`covers`: another
  command period, older inputs, larger errors) is not used, and then every
  ECU_STATUS must carry OUTSIDE_CERTIFIED (``fault_hidden`` otherwise);
* ``fault_hidden``: each ECU_STATUS carries the stale / invalid bits of every
  command cycle since the last ECU_STATUS (a fault that has already cleared
  included) and FRAME_REJECTED for every rejected input frame since then
  (LATE_CYCLE / TX_ERROR likewise from the node's counts);
* ``encode_error``: the ECU never produced a frame it could not encode.

Frame validity is decided here from the bytes, with our own CRC and bit
layout, following the DBC and the codec's documented rules (DLC 8, CRC-8
SAE-J1850, the AUTOSAR E2E counter rule: a step of +1 mod 16 is OK, a jump of
up to ecu.max_delta_counter is "OK, data lost", a repeat or a larger jump is an
error, every CRC-correct frame re-syncs it and a stale input forgets it; DBC
ranges), not by calling the codec.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import can

from fs_ecu.model.certified_rule import DECIDE_OUTSIDE
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import fallback_brake, follower_stopper
from fs_ecu.ecu.guard import load_fallback_table
from fs_ecu.model.table import SafetyTable

__all__ = ["Oracle", "covers", "crc8_j1850", "EGO_ID", "RADAR_ID", "CMD_ID", "STATUS_ID"]

EGO_ID, RADAR_ID, CMD_ID, STATUS_ID = 0x0C0, 0x0D0, 0x1A0, 0x1B0
_Q = 0.0105          # SPEED_CMD quantisation slack (0.01 m/s resolution, rounding)
_EPS = 1e-6


def _crc_table() -> list[int]:
    out = []
    for b in range(256):
        c = b
        for _ in range(8):
            c = ((c << 1) ^ 0x1D) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        out.append(c)
    return out


_CRC = _crc_table()


def crc8_j1850(frame_id: int, payload: bytes | bytearray) -> int:
    """CRC-8/SAE-J1850 over the 11-bit ID (2 bytes LE) then `payload` (an independent implementation)."""
    c = 0xFF
    for b in (frame_id & 0xFF, (frame_id >> 8) & 0xFF, *payload):
        c = _CRC[c ^ b]
    return c ^ 0xFF


def covers(cert_meta: dict[str, Any], config: EcuConfig) -> bool:
    """Whether a certificate's assumptions cover the loop `config` runs (docs/certify.md), re-derived
    here from the offline side's own record of them (CertifyParams), not by the ECU's comparison: the
    same period, input ages and error bounds no larger, the fallback's offset no smaller."""
    from offline_reach.certify.params import CertifyParams
    run, c = CertifyParams.from_config(config), cert_meta["params"]
    slack = 1 + 1e-9    # float rounding of the same derivation
    fb = cert_meta["fallback"]
    return (math.isclose(run.T, c["T"], rel_tol=1e-9)
            and all(getattr(run, k) <= c[k] * slack
                    for k in ("latency_radar_s", "latency_ego_s", "e_gap", "e_rel", "e_ego"))
            and config.fallback().offset * slack >= fb["decel"] * (fb["tau"] + fb["hold_s"]))


@dataclass
class _Input:
    last_counter: int | None = None
    last_valid_t: float | None = None
    invalid: bool = False


@dataclass
class Oracle:
    config: EcuConfig
    table: SafetyTable | None
    allow_unverified: bool
    violations: Counter = field(default_factory=Counter)
    examples: list[str] = field(default_factory=list)
    rejected: int = 0
    accepted: int = 0
    cycles: int = 0
    engaged_cycles: int = 0
    good_cycles: int = 0

    def __post_init__(self) -> None:
        ecu = self.config.ecu
        self.stale_after = {RADAR_ID: ecu.stale_periods * ecu.radar_period_s,
                            EGO_ID: ecu.stale_periods * ecu.ego_period_s}
        self.r = float(self.config.controller.r)
        self.max_accel = float(ecu.max_accel)
        self.max_jerk = float(ecu.max_jerk)
        self.cmd_period = 1.0 / ecu.cmd_rate_hz
        self.reengage = int(ecu.reengage_cycles)
        self.margin = float(self.config.guard.margin)
        self.release = self.margin + float(self.config.guard.hysteresis)
        self.fallback = self.config.fallback()
        self.fallback_table = load_fallback_table(self.config, "default") if self.table is not None else None
        self.cert = None
        self.cert_set_aside = False     # the table is certified, but not for this loop: every status says so
        if self.table is not None and "certificate" in self.table.meta:
            from offline_reach.certify.core import read_certificate   # an independent implementation of the rule
            cert = read_certificate(self.table)
            if covers(cert.meta, self.config):
                self.cert = cert
            else:
                self.cert_set_aside = True
        self.max_delta_counter = int(ecu.max_delta_counter)
        self.data_lost = 0   # frames skipped by accepted counter jumps
        self.inputs = {EGO_ID: _Input(), RADAR_ID: _Input()}
        self.ego = 0.0
        self.gap, self.rel, self.lead_valid = math.inf, 0.0, False
        self.streak = 0
        self.last_flags = 0
        self.flags_since_status = 0
        self.last_good = False
        self.rejected_since_status = False
        self.flags_since_status = 0
        self.prev_cmd: tuple[float, float, int] | None = None   # (t, speed_cmd, engaged)
        self.late_seen = 0
        self.tx_err_seen = 0

    # ------------------------------------------------------------ helpers
    def fail(self, kind: str, t: float, detail: str) -> None:
        self.violations[kind] += 1
        if len(self.examples) < 20:
            self.examples.append(f"t={t:.4f} {kind}: {detail}")

    def value(self, table: SafetyTable, gap: float, rel: float, ego: float) -> float:
        """V as the guard reads it: beyond a clamped far edge, at the edge; NaN off the grid."""
        g, r = table.clamp_query(gap, rel)
        return table.value_at(g, r, ego)

    def fresh(self, fid: int, now: float) -> bool:
        last = self.inputs[fid].last_valid_t
        return last is not None and now - last <= self.stale_after[fid] + 1e-9

    # ------------------------------------------------------------- frames in
    def on_frame(self, msg: can.Message, now: float) -> bool | None:
        """A frame delivered to the ECU at `now`: True accepted, False rejected, None not ours."""
        fid = msg.arbitration_id
        st = self.inputs.get(fid)
        if st is None:
            return None
        if not self.fresh(fid, now):
            st.last_counter = None
        data = bytes(msg.data)
        ok = self._valid(fid, msg, data, st)
        if ok:
            st.last_valid_t = now
            st.invalid = False
            self.accepted += 1
        else:
            st.invalid = True
            self.rejected += 1
            self.rejected_since_status = True
        return ok

    def _valid(self, fid: int, msg: can.Message, data: bytes, st: _Input) -> bool:
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
            return False
        if len(data) != 8 or crc8_j1850(fid, data[:7]) != data[7]:
            return False
        counter = data[6] & 0x0F
        prev, st.last_counter = st.last_counter, counter
        if prev is not None:
            delta = (counter - prev) % 16
            if delta == 0 or delta > self.max_delta_counter:   # a repeat, or more lost than tolerated
                return False
            self.data_lost += delta - 1
        if fid == EGO_ID:
            speed = (data[0] | data[1] << 8) * 0.01
            if not 0.0 <= speed <= 70.0:
                return False
            self.ego = speed
            return True
        gap = (data[0] | data[1] << 8) * 0.01
        raw = data[2] | data[3] << 8
        rel = (raw - 0x10000 if raw & 0x8000 else raw) * 0.01
        if not (0.0 <= gap <= 300.0 and -50.0 <= rel <= 50.0):
            return False
        if data[4] & 1:
            self.gap, self.rel, self.lead_valid = gap, rel, True
        else:
            self.gap, self.rel, self.lead_valid = math.inf, 0.0, False
        return True

    # ---------------------------------------------------------- the step
    def on_step(self, now: float) -> None:
        """The ECU ran a command cycle at `now` (a CRUISE_CMD is due)."""
        flags = 0
        if not self.fresh(RADAR_ID, now):
            flags |= 0x1
        if not self.fresh(EGO_ID, now):
            flags |= 0x2
        if self.inputs[RADAR_ID].invalid:
            flags |= 0x4
        if self.inputs[EGO_ID].invalid:
            flags |= 0x8
        good = flags == 0
        may_engage = good
        if good and self.lead_valid:
            if self.table is not None:
                v = self.value(self.table, self.gap, self.rel, self.ego)
                # off the HJ grid a certified table still decides: the proof's invariant I = W u F is
                # grid-free, so a state the certificate keeps (FS, or the fallback) is a good cycle; the
                # oracle does not track the guard's certified history and admits the decision with it
                good = v == v or (self.cert is not None and self.cert.decide(self.gap, self.rel, self.ego, True) != DECIDE_OUTSIDE)
                may_engage = v > self.release and (self.cert is None or self._certified_fs())
            else:
                good = may_engage = self.allow_unverified
        elif good and self.table is None:
            good = may_engage = self.allow_unverified
        self.last_flags = flags
        self.flags_since_status |= flags
        self.last_good = good
        self.streak = self.streak + 1 if may_engage else 0
        self.cycles += 1
        self.good_cycles += good

    def on_command(self, sig: dict[str, float], now: float) -> None:
        cmd = float(sig["SPEED_CMD"])
        eng = int(sig["ENGAGED"])
        if not (math.isfinite(cmd) and -_EPS <= cmd <= self.r + _Q):
            self.fail("limits", now, f"SPEED_CMD {cmd} outside [0, {self.r}]")
        prev = self.prev_cmd
        if eng:
            self.engaged_cycles += 1
            if not self.last_good:
                self.fail("engaged_bad_input", now, f"ENGAGED=1 with flags 0x{self.last_flags:X} lead_valid="
                          f"{self.lead_valid} state=({self.gap}, {self.rel}, {self.ego})")
            elif (prev is None or not prev[2]) and self.streak < self.reengage:
                self.fail("engaged_bad_input", now, f"engaged after {self.streak} good cycles inside the safe set "
                                                    f"< {self.reengage}")
            gstate = int(sig["GUARD_STATE"])
            if gstate == 2:
                self.fail("engaged_bad_input", now, "ENGAGED=1 with GUARD_STATE UNVERIFIED")
            target = self._target(gstate, now)
            if target is not None and cmd > target + _Q:
                self.fail("limits", now, f"SPEED_CMD {cmd} above the target {target:.3f} (guard {gstate})")
            if prev is not None and prev[2]:
                dt = now - prev[0]
                if cmd > prev[1] + self.max_accel * max(dt, 0.0) + 2 * _Q:
                    self.fail("limits", now, f"SPEED_CMD rose {cmd - prev[1]:.3f} m/s in {dt:.3f} s")
            else:   # engaging starts from the ego speed, with zero rise rate (jerk-limited first step)
                dt = self.cmd_period if prev is None else max(now - prev[0], 0.0)
                rise = min(self.max_jerk * dt, self.max_accel) * dt
                if cmd > min(self.ego, self.r) + rise + 2 * _Q:
                    self.fail("limits", now, f"engaging at {cmd} above the ego speed {self.ego} + {rise:.3f}")
        elif prev is not None and cmd > prev[1] + 2 * _Q:
            self.fail("limits", now, f"disengaged SPEED_CMD rose {prev[1]} -> {cmd}")
        self.prev_cmd = (now, cmd, eng)

    def _certified_fs(self) -> bool:
        """The certificate allows the FollowerStopper for the current measurement (every candidate cell)."""
        return self.cert is not None and self.cert.decide(self.gap, self.rel, self.ego, False) == 0

    def _target(self, gstate: int, now: float) -> float | None:
        gap, rel, ego = self.gap, self.rel, self.ego
        u = follower_stopper(gap, rel, ego, self.config.controller)[0]
        if self.lead_valid and self.table is not None:
            v = self.value(self.table, gap, rel, ego)
            if v == v and v <= self.margin and not (gstate == 0 and self._certified_fs()):
                if gstate == 5:
                    vf = self.value(self.fallback_table, gap, rel, ego) if self.fallback_table is not None else math.nan
                    if not vf < v:
                        self.fail("limits", now, f"OUTSIDE_FS at V={v:.3f} although the fallback's V={vf:.3f} "
                                                 "is not worse")
                    return u
                if gstate != 1:
                    self.fail("limits", now, f"V={v:.3f} <= margin but GUARD_STATE={gstate}, not OVERRIDE/OUTSIDE_FS")
                return fallback_brake(gap, rel, ego, self.fallback)[0]
        if gstate == 1:
            return fallback_brake(gap, rel, ego, self.fallback)[0]
        return u

    def on_status(self, sig: dict[str, float], now: float, node_stats: Any = None) -> None:
        fault = int(sig["FAULT"])
        need = self.flags_since_status | (0x10 if self.rejected_since_status else 0)
        if node_stats is not None:
            if node_stats.late_cycles > self.late_seen:
                need |= 0x200
            if node_stats.tx_errors > self.tx_err_seen:
                need |= 0x100
            self.late_seen, self.tx_err_seen = node_stats.late_cycles, node_stats.tx_errors
        if self.cert_set_aside:
            need |= 0x400           # OUTSIDE_CERTIFIED: the state is never known to be in W
        if fault & need != need:
            self.fail("fault_hidden", now, f"FAULT 0x{fault:X} lacks 0x{need & ~fault:X}")
        prev = self.prev_cmd
        if prev is not None and int(sig["STATE"]) == 1 and not prev[2]:
            self.fail("fault_hidden", now, "STATE ACTIVE while the last CRUISE_CMD was disengaged")
        self.rejected_since_status = False
        self.flags_since_status = 0
