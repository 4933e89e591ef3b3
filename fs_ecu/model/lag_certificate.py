"""The run-time side of a certificate behind the actuator (a 4-D table's): decode it, decide in O(1).

``fs-reach certify --write`` on a 4-D table stores F's lattice over (lead, ego, accel), the per-cell
mask its figures count, and the assumptions (command period, input ages, error bounds, the lag
interval and dead time). The decision is :func:`fs_ecu.model.lag_certified_rule.lag_decide`, the one
definition offline_reach compiles too: per cycle a few comparisons, three exponentials and up to
three lattice reads.
"""

from __future__ import annotations

import base64
import math
import zlib
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.certificate import CertificateError
from fs_ecu.model.lag_certified_rule import LagDecisionData, lag_candidate, lag_decide
from fs_ecu.model.lag_fallback_bound import LagLattice, lag_lookup

__all__ = ["LagCertificate", "decode_lag_lattice", "is_lag_record"]


def is_lag_record(cert: Mapping[str, Any]) -> bool:
    """Whether a stored certificate record is one behind the actuator."""
    return "lag_fallback_bound" in cert


def decode_lag_lattice(rec: Mapping[str, Any]) -> LagLattice:
    """The LagLattice of a stored record (m as a list of floats: plain-Python reads per cycle)."""
    n_l, n_e, n_a = int(rec["n_lead"]), int(rec["n_ego"]), int(rec["n_acc"])
    raw = zlib.decompress(base64.b64decode(rec["m_zlib_b64"]))
    if len(raw) != 8 * n_l * n_e * n_a:
        raise CertificateError(f"F lattice of {len(raw)} bytes does not fill {n_l} x {n_e} x {n_a} float64")
    m = np.frombuffer(raw, dtype="<f8").astype(np.float64).tolist()
    return LagLattice(m, n_l, n_e, n_a, float(rec["L0"]), float(rec["e0"]), float(rec["a0"]), float(rec["step"]),
                      float(rec["a_step"]))


@dataclass
class LagCertificate:
    """A decoded certificate behind the actuator and the run-time bounds it assumes."""

    meta: dict[str, Any]
    data: LagDecisionData
    actuator: ActuatorParams

    @classmethod
    def from_record(cls, cert: Mapping[str, Any], table_meta: Mapping[str, Any]) -> "LagCertificate":
        cmeta = dict(cert["meta"])
        if cmeta.get("params_sha256") != table_meta.get("params_sha256"):
            raise CertificateError("the certificate was computed for another closed loop than the table's")
        p = cmeta["params"]
        veh, dist = table_meta["vehicle"], table_meta["disturbance"]
        act = ActuatorParams.from_mapping(cmeta["actuator"], where="certificate.meta.actuator")
        data = LagDecisionData(float(veh["u_min"]), float(veh["u_max"]), float(dist["d_min"]), float(dist["d_max"]),
                               float(p["latency_radar_s"]), float(p["latency_ego_s"]), float(p["e_gap"]),
                               float(p["e_rel"]), float(p["e_ego"]), float(p["T"]), act.tau_lo, act.tau_hi,
                               act.dead_time_max, float(veh["tau"]),
                               decode_lag_lattice(cert["lag_fallback_bound"]))
        return cls(cmeta, data, act)

    @property
    def has_f(self) -> bool:
        return True

    @property
    def n_g(self) -> float:
        return self.data.n_g

    @property
    def n_r(self) -> float:
        return self.data.n_r

    @property
    def n_e(self) -> float:
        return self.data.n_e

    def decide(self, mg: float, mr: float, me: float, known: bool, accel_hi: float | None = None,
               v_fs: float = math.nan) -> int:
        """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE; accel_hi: an upper bound of the measured actual
        acceleration (None: u_max, nothing known); v_fs: the command FS would send (NaN: any)."""
        a = self.data.u_max if accel_hi is None else accel_hi
        return lag_decide(mg, mr, me, a, v_fs, known, self.data)

    def candidate_box(self, mg: float, mr: float, me: float) -> tuple:
        return lag_candidate(mg, mr, me, self.data.u_max, self.data)[:6]

    def in_f(self, gap: float, rel: float, ego: float, accel: float | None = None) -> bool:
        a = self.data.u_max if accel is None else accel
        return lag_lookup(gap, rel + ego, ego, a, self.data.f, False) >= 0.0
