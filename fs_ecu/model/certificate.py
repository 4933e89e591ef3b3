"""The run-time side of the certificate a table may carry (docs/certify.md): decode it, decide in O(1).

`fs-reach certify --write` stores, in the table's meta, a per-cell action mask (bit0 FS allowed,
bit1 in W, bit2 in F) on the table's grid cells, with the assumptions it holds under. The ECU may
not import the offline tools (numba), so the decision of ``offline_reach.certify.guard.decide`` is
re-stated here in plain Python on two prefix sums (cells not allowing FS, cells not in W): a
handful of comparisons, six bisections and at most two 8-term sums per cycle.

One deliberate difference: a candidate box reaching beyond a far edge of the grid (a lead farther
than the grid's top gap, or pulling away faster than its top rel speed) is OUTSIDE at run time, even
for a state known to be in the invariant, where the offline rule keeps the fallback (such states lie
in F). Braking hard behind a lead 160 m away is no safety gain and was measured to lose the lead
(HIL, drive 2020-07-08); there the supervisor's HJ rule with the build-checked edge clamps decides,
and the claim holds while the lead stays within the grid's far edges. This only says "outside"
more often, never "certified" where the offline rule would not.

A second one: a state "known" to be in W whose candidate box touches no W cell cannot be (the
measurement contradicts the motion bounds: a cut-in, a new target); the run time then forgets
it and answers OUTSIDE, where the offline rule, which assumes the bounds, keeps the fallback.

Which loop a certificate covers (:func:`assumption_mismatches`): the table's hash binds it to the
closed loop (controller, vehicle, disturbance, criterion), but its command period, input ages,
error bounds and fallback offset are run-time settings of the profile it was computed under. A
running loop is covered only if its command period equals T and its freshness limits, error bounds
and fallback command are no worse; otherwise the guard sets the certificate aside (docs/certify.md,
"Which running loop a certificate covers").
"""

from __future__ import annotations

import base64
import math
import zlib
from bisect import bisect_left, bisect_right
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.errors import FsEcuError

__all__ = ["Certificate", "CertificateError", "decode_mask", "DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE",
           "BIT_FS", "BIT_W", "BIT_F", "Mismatch", "assumption_mismatches", "set_aside_note"]

DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE = 0, 1, 2
BIT_FS, BIT_W, BIT_F = 1, 2, 4


class CertificateError(FsEcuError, ValueError):
    """A certificate record that cannot be used (wrong hash, shape or grid)."""


def decode_mask(cert: Mapping[str, Any]) -> np.ndarray:
    """The uint8 mask of a stored certificate record (zlib + base64 in the table's JSON meta)."""
    shape = tuple(int(n) for n in cert["shape"])
    raw = zlib.decompress(base64.b64decode(cert["mask_zlib_b64"]))
    if len(raw) != int(np.prod(shape)):
        raise CertificateError(f"mask of {len(raw)} bytes does not fill the shape {shape}")
    return np.frombuffer(raw, dtype=np.uint8).reshape(shape).copy()


def _prefix(bad: np.ndarray) -> list[int]:
    """S[i, j, k] = bad cells in [0, i) x [0, j) x [0, k), flattened to a list (scalar reads are faster)."""
    s = np.zeros(tuple(n + 1 for n in bad.shape), dtype=np.int64)
    s[1:, 1:, 1:] = bad.astype(np.int64).cumsum(0).cumsum(1).cumsum(2)
    return s.ravel().tolist()


@dataclass
class Certificate:
    """A decoded certificate and the run-time bounds it assumes (input ages, noise, the loop's limits)."""

    gap: tuple[float, ...]
    rel_speed: tuple[float, ...]
    ego_speed: tuple[float, ...]
    mask: np.ndarray
    meta: dict[str, Any]
    u_min: float
    u_max: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        shape = (len(self.gap) - 1, len(self.rel_speed) - 1, len(self.ego_speed) - 1)
        if tuple(self.mask.shape) != shape:
            raise CertificateError(f"mask shape {self.mask.shape} does not match the axes' cells {shape}")
        p = self.meta["params"]
        self.lat_r, self.lat_e = float(p["latency_radar_s"]), float(p["latency_ego_s"])
        self.n_g, self.n_r, self.n_e = float(p["e_gap"]), float(p["e_rel"]), float(p["e_ego"])
        self._s_fs = _prefix((self.mask & BIT_FS) == 0)
        self._s_w = _prefix((self.mask & BIT_W) == 0)
        self._s1 = shape[2] + 1
        self._s0 = (shape[1] + 1) * self._s1

    @classmethod
    def from_table_meta(cls, meta: Mapping[str, Any]) -> "Certificate | None":
        """The certificate in a table's meta (None without one); CertificateError when it is not this
        table's (another closed loop's hash, another grid)."""
        cert = meta.get("certificate")
        if cert is None:
            return None
        cmeta = cert["meta"]
        if cmeta.get("params_sha256") != meta.get("params_sha256"):
            raise CertificateError("the certificate was computed for another closed loop than the table's")
        ax = cert["axes"]
        veh, dist = meta["vehicle"], meta["disturbance"]
        return cls(tuple(float(x) for x in ax["gap"]), tuple(float(x) for x in ax["rel_speed"]),
                   tuple(float(x) for x in ax["ego_speed"]), decode_mask(cert), dict(cmeta),
                   float(veh["u_min"]), float(veh["u_max"]), float(dist["d_min"]), float(dist["d_max"]))

    # ------------------------------------------------------------- decide
    def candidate_box(self, mg: float, mr: float, me: float) -> tuple[float, float, float, float, float, float]:
        """True states consistent with a measurement: moved by every motion in the input age, widened
        by the noise (the same bounds as offline_reach.certify.guard.candidate_box)."""
        umin, umax, ar, ae = self.u_min, self.u_max, self.lat_r, self.lat_e
        fall = umax - self.d_min
        e_lo = me - self.n_e + umin * ae
        e_lo = e_lo if e_lo > 0.0 else 0.0
        e_hi = me + self.n_e + umax * ae
        rp_lo, rp_hi = mr - self.n_r, mr + self.n_r
        top = rp_hi + (self.d_max - umin) * ar
        f1 = rp_lo * ar - 0.5 * fall * ar * ar
        f1 = f1 if f1 < 0.0 else 0.0
        f2 = -(e_hi - umin * ar) * ar
        g_lo = mg - self.n_g + (f1 if f1 > f2 else f2)
        g_hi = mg + self.n_g + ar * (top if top > 0.0 else 0.0)
        return g_lo, g_hi, rp_lo - fall * ar, top, e_lo, e_hi

    def _count(self, s: list[int], i0: int, i1: int, j0: int, j1: int, k0: int, k1: int) -> int:
        s0, s1 = self._s0, self._s1
        a, b, c, d, e, f = i0 * s0, (i1 + 1) * s0, j0 * s1, (j1 + 1) * s1, k0, k1 + 1
        return (s[b + d + f] - s[a + d + f] - s[b + c + f] - s[b + d + e]
                + s[a + c + f] + s[a + d + e] + s[b + c + e] - s[a + c + e])

    def decide(self, mg: float, mr: float, me: float, known_in_invariant: bool) -> int:
        """DECIDE_FS when every candidate cell allows the FollowerStopper; DECIDE_FB while the state is
        known to be in the invariant (or every candidate cell is in W); DECIDE_OUTSIDE otherwise."""
        g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = self.candidate_box(mg, mr, me)
        ga, ra, ea = self.gap, self.rel_speed, self.ego_speed
        if not (g_lo == g_lo and r_lo == r_lo and e_lo == e_lo and g_hi == g_hi and r_hi == r_hi and e_hi == e_hi):
            return DECIDE_OUTSIDE
        i0, i1 = max(bisect_left(ga, g_lo) - 1, 0), min(bisect_right(ga, g_hi) - 1, len(ga) - 2)
        j0, j1 = max(bisect_left(ra, r_lo) - 1, 0), min(bisect_right(ra, r_hi) - 1, len(ra) - 2)
        k0, k1 = max(bisect_left(ea, e_lo) - 1, 0), min(bisect_right(ea, e_hi) - 1, len(ea) - 2)
        if g_hi > ga[-1] or r_hi > ra[-1]:
            return DECIDE_OUTSIDE   # beyond a far edge: the HJ rule (edge clamps), not a braking fallback
        beyond_far = False
        inside = not beyond_far and g_lo >= ga[0] and r_lo >= ra[0] and e_lo >= ea[0] and e_hi <= ea[-1]
        if inside and self._count(self._s_fs, i0, i1, j0, j1, k0, k1) == 0:
            return DECIDE_FS
        not_w = self._count(self._s_w, i0, i1, j0, j1, k0, k1) if i0 <= i1 and j0 <= j1 and k0 <= k1 else 0
        if inside and not_w == 0:
            return DECIDE_FB
        if known_in_invariant and (beyond_far or not_w < (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1)):
            return DECIDE_FB
        return DECIDE_OUTSIDE     # unknown, or "known" but no candidate cell is in W: a cut-in


# ------------------------------------------------------------- which loop it covers
#: Relative slack of the comparisons: the float rounding of deriving the same number twice
#: (3 x 0.05 = 0.15000000000000002). 1e-9 of a 0.15 s age moves a state by < 1e-8 m, far under
#: the 1e-7 by which every bound of the certificate is widened; it admits no other setting.
_ROUND = 1e-9


@dataclass(frozen=True)
class Mismatch:
    """One assumption of a certificate that the running loop does not meet, with both values."""

    key: str            # the certificate's name for it: T, latency_radar_s, e_gap, ..., fallback_offset
    running: float
    certified: float
    text: str           # what to tell the user: the assumption, both values, where the running one comes from

    def __str__(self) -> str:
        return self.text


def assumption_mismatches(cert: Certificate, config: EcuConfig) -> list[Mismatch]:
    """The certificate's assumptions that the loop `config` runs do not meet (empty: covered).

    Covered means: the command period equals T (another period is another sampled system: the
    game's transitions are per T, and no direction of a change of T is proven safe); the freshness
    limits (the largest input age the ECU acts on: ecu.stale_periods x the input's period, as the
    vehicle interfaces test it) are at most the certified ages; the error bounds (one encoding step
    of each input, ecu.*_resolution_*) at most the certified ones; and the fallback's offset
    decel*(tau + guard.fallback_hold_s) at least the certified one (a lower fallback command is
    covered: the proof takes every command in [0, v_fb]; a higher one is not). The running values
    are derived with the same arithmetic as offline_reach.certify.params.CertifyParams.from_config,
    so a certificate computed for this very profile meets them bit for bit.
    """
    ecu = config.ecu
    p = cert.meta["params"]
    out: list[Mismatch] = []

    def le(running: float, certified: float) -> bool:
        return running <= certified * (1.0 + _ROUND)

    t_run, t_cert = 1.0 / ecu.cmd_rate_hz, float(p["T"])
    if abs(t_run - t_cert) > _ROUND * t_cert:
        out.append(Mismatch("T", t_run, t_cert,
                            f"command period: running {t_run:.6g} s (ecu.cmd_rate_hz {ecu.cmd_rate_hz:.6g} Hz), "
                            f"certified T = {t_cert:.6g} s (another period is another sampled system)"))
    for key, what, period_key, period in (("latency_radar_s", "radar", "radar_period_s", ecu.radar_period_s),
                                          ("latency_ego_s", "ego speed", "ego_period_s", ecu.ego_period_s)):
        run, certified = ecu.stale_periods * period, float(p[key])
        if not le(run, certified):
            out.append(Mismatch(key, run, certified,
                                f"{what} input age: running freshness limit {run:.6g} s (ecu.stale_periods "
                                f"{ecu.stale_periods:g} x ecu.{period_key} {period:.6g} s) > certified "
                                f"{key} = {certified:.6g} s"))
    for key, what, ecu_key, unit in (("e_gap", "gap", "gap_resolution_m", "m"),
                                     ("e_rel", "rel speed", "rel_speed_resolution_mps", "m/s"),
                                     ("e_ego", "ego speed", "ego_speed_resolution_mps", "m/s")):
        run, certified = float(getattr(ecu, ecu_key)), float(p[key])
        if not le(run, certified):
            out.append(Mismatch(key, run, certified,
                                f"{what} error bound: running {run:.6g} {unit} (ecu.{ecu_key}) > certified "
                                f"{key} = {certified:.6g} {unit}"))
    fb = config.fallback()
    rec = cert.meta.get("fallback")
    if not isinstance(rec, Mapping) or not all(k in rec for k in ("decel", "tau", "hold_s")):
        out.append(Mismatch("fallback_offset", fb.offset, math.nan,
                            "fallback: the certificate does not record the fallback it was computed with"))
    else:
        certified = float(rec["decel"]) * (float(rec["tau"]) + float(rec["hold_s"]))
        if not fb.offset >= certified * (1.0 - _ROUND):
            out.append(Mismatch("fallback_offset", fb.offset, certified,
                                f"fallback offset decel*(tau + hold_s): running {fb.offset:.6g} m/s "
                                f"(guard.fallback_hold_s {fb.hold_s:.6g} s) < certified {certified:.6g} m/s "
                                f"(hold_s {float(rec['hold_s']):.6g} s): the fallback would command more"))
    return out


def set_aside_note(mismatches: list[Mismatch]) -> str:
    """One line for the user: the certificate is not used, why (every mismatch, both values), what runs instead."""
    return ("the table's certificate does not cover the running loop and is set aside: the guard uses the HJ "
            "table rules only and FAULT OUTSIDE_CERTIFIED (0x400) is set on every cycle; "
            + "; ".join(str(m) for m in mismatches))
