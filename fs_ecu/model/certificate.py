"""The run-time side of the certificate a table may carry (docs/certify.md): decode it, decide in O(1).

`fs-reach certify --write` stores, in the table's meta, a per-cell action mask (bit0 FS allowed,
bit1 in W, bit2 in F) on the table's grid cells, with the assumptions it holds under. The ECU may
not import the offline tools (numba), so the decision of ``offline_reach.certify_guard.decide`` is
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
"""

from __future__ import annotations

import base64
import zlib
from bisect import bisect_left, bisect_right
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from fs_ecu.model.errors import FsEcuError

__all__ = ["Certificate", "CertificateError", "decode_mask", "DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE",
           "BIT_FS", "BIT_W", "BIT_F"]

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
        by the noise (the same bounds as offline_reach.certify_guard.candidate_box)."""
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
