"""The run-time side of the certificate a table may carry (docs/certify.md): decode it, decide in O(1).

`fs-reach certify --write` stores, in the table's meta, a per-cell action mask (bit0 FS allowed,
bit1 in W, bit2 in F) on the table's grid cells, F's bound tabulated on its lattice, and the
assumptions both hold under. The decision is :func:`fs_ecu.model.certified_rule.decide`, the one
definition offline_reach compiles too; :class:`Certificate` decodes the record once and keeps the
decision's data (axes, prefix sums, F's lattice) as lists: per cycle a handful of comparisons, six
index steps, at most two 8-term sums and up to four lattice reads.

A certificate stored without F's lattice (an older record) decides with an F that proves nothing
(:data:`fs_ecu.model.fallback_bound.NO_F`): it only says "outside" more often, never "certified"
where the full rule would not.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from fs_ecu.model.certified_rule import (BIT_F, BIT_FS, BIT_W, DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, candidate_box,
                                         decide, decision_data)
from fs_ecu.model.actuator import INSTANT, ActuatorParams
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.fallback_bound import NO_F, Lattice, lookup
from fs_ecu.model.errors import FsEcuError

if TYPE_CHECKING:
    from fs_ecu.model.lag_certificate import LagCertificate

__all__ = ["Certificate", "CertificateError", "decode_mask", "decode_lattice", "encode_lattice", "DECIDE_FS",
           "DECIDE_FB", "DECIDE_OUTSIDE", "BIT_FS", "BIT_W", "BIT_F", "Mismatch", "assumption_mismatches",
           "set_aside_note"]


class CertificateError(FsEcuError, ValueError):
    """A certificate record that cannot be used (wrong hash, shape or grid)."""


def decode_mask(cert: Mapping[str, Any]) -> np.ndarray:
    """The uint8 mask of a stored certificate record (zlib + base64 in the table's JSON meta)."""
    shape = tuple(int(n) for n in cert["shape"])
    raw = zlib.decompress(base64.b64decode(cert["mask_zlib_b64"]))
    if len(raw) != int(np.prod(shape)):
        raise CertificateError(f"mask of {len(raw)} bytes does not fill the shape {shape}")
    return np.frombuffer(raw, dtype=np.uint8).reshape(shape).copy()


def encode_lattice(lat: Lattice) -> dict[str, Any]:
    """F's lattice as a JSON-able record (float64 bytes, zlib + base64): stored, not rebuilt, so the
    ECU reads the bound the certificate was computed with, bit for bit, without numba."""
    m = np.ascontiguousarray(np.asarray(lat.m, dtype="<f8"))
    if m.size != int(lat.n_lead) * int(lat.n_ego):
        raise CertificateError(f"F lattice of {m.size} values does not fill {lat.n_lead} x {lat.n_ego}")
    return {"n_lead": int(lat.n_lead), "n_ego": int(lat.n_ego), "L0": float(lat.L0), "e0": float(lat.e0),
            "step": float(lat.step), "m_zlib_b64": base64.b64encode(zlib.compress(m.tobytes(), 9)).decode("ascii")}


def decode_lattice(rec: Mapping[str, Any]) -> Lattice:
    """The Lattice of :func:`encode_lattice` (m as a float64 array)."""
    n_l, n_e = int(rec["n_lead"]), int(rec["n_ego"])
    raw = zlib.decompress(base64.b64decode(rec["m_zlib_b64"]))
    if len(raw) != 8 * n_l * n_e:
        raise CertificateError(f"F lattice of {len(raw)} bytes does not fill {n_l} x {n_e} float64")
    return Lattice(np.frombuffer(raw, dtype="<f8").astype(np.float64), n_l, n_e, float(rec["L0"]),
                   float(rec["e0"]), float(rec["step"]))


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
    lattice: Lattice = NO_F     # F's bound as stored (NO_F: a record without it)

    def __post_init__(self) -> None:
        p = self.meta["params"]
        self.lat_r, self.lat_e = float(p["latency_radar_s"]), float(p["latency_ego_s"])
        self.n_g, self.n_r, self.n_e = float(p["e_gap"]), float(p["e_rel"]), float(p["e_ego"])
        try:
            self.data = decision_data((self.gap, self.rel_speed, self.ego_speed), self.mask, self.u_min, self.u_max,
                                      self.d_min, self.d_max, p, self.lattice, seq=_as_list)
        except ValueError as exc:
            raise CertificateError(str(exc)) from None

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
        stored = cert.get("fallback_bound")
        return cls(tuple(float(x) for x in ax["gap"]), tuple(float(x) for x in ax["rel_speed"]),
                   tuple(float(x) for x in ax["ego_speed"]), decode_mask(cert), dict(cmeta),
                   float(veh["u_min"]), float(veh["u_max"]), float(dist["d_min"]), float(dist["d_max"]),
                   decode_lattice(stored) if isinstance(stored, Mapping) else NO_F)

    # ------------------------------------------------------------- decide
    @property
    def has_f(self) -> bool:
        """Whether the record carries F's lattice (else F proves nothing at run time)."""
        return self.lattice is not NO_F

    def candidate_box(self, mg: float, mr: float, me: float) -> tuple[float, float, float, float, float, float]:
        """True states consistent with a measurement: moved by every motion in the input age, widened
        by the noise (fs_ecu.model.certified_rule.candidate_box)."""
        return candidate_box(mg, mr, me, self.data)

    def decide(self, mg: float, mr: float, me: float, known_in_invariant: bool) -> int:
        """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE on I = W u F (fs_ecu.model.certified_rule.decide)."""
        return decide(mg, mr, me, known_in_invariant, self.data)

    def in_f(self, gap: float, rel: float, ego: float) -> bool:
        """Whether a true state is proven in F by the stored lattice."""
        return lookup(gap, rel + ego, ego, self.data.f, False) >= 0.0


def _as_list(a: np.ndarray) -> list:
    return a.tolist()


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


def assumption_mismatches(cert: "Certificate | LagCertificate", config: EcuConfig,
                          car: ActuatorParams | None = None) -> list[Mismatch]:
    """The certificate's assumptions that the loop `config` runs do not meet (empty: covered).

    Covered means: the command period equals T (another period is another sampled system: the
    game's transitions are per T, and no direction of a change of T is proven safe); the freshness
    limits (the largest input age the ECU acts on: ecu.stale_periods x the input's period, as the
    vehicle interfaces test it) are at most the certified ages; the error bounds (one encoding step
    of each input, ecu.*_resolution_*) at most the certified ones; and the fallback's offset
    decel*(tau + guard.fallback_hold_s) at least the certified one (a lower fallback command is
    covered: the proof takes every command in [0, v_fb]; a higher one is not). The running values
    are derived with the same arithmetic as offline_reach.certify.params.CertifyParams.from_config,
    so a certificate computed for this very profile meets them bit for bit. A certificate behind the
    actuator also needs the running profile's lag interval and dead time inside its own.

    `car`: the actuator of the car in the loop where it is known apart from the profile (the HIL's
    simulated car). It must lie inside the certified interval too; a certificate without an actuator
    record certifies the instant one only, so any lag or dead time of the car is outside it.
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
    act = getattr(cert, "actuator", None)
    if act is not None and not act.covers(config.vehicle.actuator_interval):
        run_act = config.vehicle.actuator_interval
        out.append(Mismatch("actuator", run_act.tau_hi, act.tau_hi,
                            f"actuator: running {run_act.describe()} (vehicle.actuator) is not inside the "
                            f"certified {act.describe()}"))
    elif car is not None and not (claim := act if act is not None else INSTANT).covers(car):
        out.append(Mismatch("actuator", car.tau_hi, claim.tau_hi,
                            f"actuator: the car in the loop ({car.describe()}) is not inside the certified "
                            f"{claim.describe()}"))
    return out


def set_aside_note(mismatches: list[Mismatch]) -> str:
    """One line for the user: the certificate is not used, why (every mismatch, both values), what runs instead."""
    return ("the table's certificate does not cover the running loop and is set aside: the guard uses the HJ "
            "table rules only and FAULT OUTSIDE_CERTIFIED (0x400) is set on every cycle; "
            + "; ".join(str(m) for m in mismatches))
