"""`certify` on a 4-D table: the sampled loop's invariant behind the actuator (lag interval, dead time).

The certificate is F behind the actuator (:mod:`fs_ecu.model.lag_fallback_bound`), tabulated on a
lattice over (lead, ego, accel), and the decision that reads it (:mod:`fs_ecu.model.lag_certified_rule`);
both are the ECU's own functions, compiled here (``offline_reach.certify.shared``). The per-cell mask
on the table's 4-D cells is what the figures count (coverage of the HJ safe set, show): bit2 the whole
cell lies in F, bit0 one period of any request from anywhere in the cell ends in F (FS allowed
whatever FS commands: a lower bound of where the rule, which knows the command, allows it), bit1
either (the cell is certified). The decision itself is grid-free.
"""

from __future__ import annotations

import base64
import json
import math
import time
import zlib
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numba import njit, prange

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.certificate import BIT_F, BIT_FS, BIT_W, decode_mask
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.controller import FollowerStopperParams
from fs_ecu.model.lag_certified_rule import LagDecisionData
from fs_ecu.model.lag_fallback_bound import LagFallbackModel, LagLattice, lag_fallback_model
from fs_ecu.model.lag_fallback_bound import lag_lookup as point_lookup   # plain Python: one state at a time
from fs_ecu.model.table import SafetyTable, table_actuator
from offline_reach.certify.params import CertifyParams
from offline_reach.certify.shared import (lag_decide_jit, lag_lookup, lag_terms, lookahead_box, m_from_terms,
                                          max_steps_for)

__all__ = ["LagCertifyResult", "certify_lagged", "lag_model_of", "tabulate", "attach_lag_certificate",
           "read_lag_certificate", "nominal_commands", "decision_for", "METHOD_LAG", "LEAD_STEP", "ACCEL_STEP"]

METHOD_LAG = "fallback-behind-actuator/closed-form-envelope/one-period-lookahead"
LEAD_STEP = 0.25      # m/s, the lattice's lead and ego step (a power of 2: exact sums)
ACCEL_STEP = 0.5      # m/s^2, its accel step


def lag_model_of(cfg: EcuConfig, cp: CertifyParams) -> LagFallbackModel:
    """The bound's parameters for a profile's loop and actuator under the certificate's assumptions."""
    act = cfg.vehicle.actuator_interval
    v = cfg.vehicle
    return lag_fallback_model(v.tau, v.u_min, v.u_max, cfg.disturbance.d_min, cp.T, cp.latency_ego_s, cp.e_ego,
                              cfg.fallback().offset, cfg.criterion.h, act.tau_lo, act.tau_hi, act.dead_time_max)


@njit(cache=True, parallel=True)
def _tabulate(L_vals: np.ndarray, e_vals: np.ndarray, a_vals: np.ndarray, fm: LagFallbackModel) -> np.ndarray:
    nl, ne, na = L_vals.size, e_vals.size, a_vals.size
    out = np.empty((nl, ne, na))
    for c in prange(ne * na):
        j = c // na
        k = c % na
        ts, cs, n = lag_terms(e_vals[j], a_vals[k], fm, max_steps_for(e_vals[j], a_vals[k], fm))
        for i in range(nl):
            out[i, j, k] = m_from_terms(L_vals[i], ts, cs, n, fm.d_min)
    return out


def tabulate(fm: LagFallbackModel, lead_max: float, ego_max: float, step: float = LEAD_STEP,
             a_step: float = ACCEL_STEP) -> LagLattice:
    """m on lead in [0, lead_max], ego in [0, ego_max], accel over [u_min, u_max] (its top node at or above u_max)."""
    n_l = int(math.ceil(lead_max / step)) + 1
    n_e = int(math.ceil(ego_max / step)) + 1
    n_a = int(math.ceil((fm.u_max - fm.u_min) / a_step)) + 1
    L_vals = np.arange(n_l) * step
    e_vals = np.arange(n_e) * step
    a_vals = fm.u_min + np.arange(n_a) * a_step
    m = _tabulate(L_vals, e_vals, a_vals, fm)
    return LagLattice(np.ascontiguousarray(m.ravel()), n_l, n_e, n_a, 0.0, 0.0, float(fm.u_min), float(step),
                      float(a_step))


@njit(cache=True)
def _data_of(m: np.ndarray, shape: np.ndarray, origin: np.ndarray, sc: np.ndarray) -> LagDecisionData:
    """The decision's data from plain arrays (a parallel kernel cannot take a tuple holding an array)."""
    lat = LagLattice(m, shape[0], shape[1], shape[2], origin[0], origin[1], origin[2], origin[3], origin[4])
    return LagDecisionData(sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6], sc[7], sc[8], sc[9], sc[10], sc[11],
                           sc[12], sc[13], lat)


def _flat(d: LagDecisionData) -> tuple:
    f = d.f
    return (np.ascontiguousarray(f.m, dtype=np.float64), np.array([f.n_lead, f.n_ego, f.n_acc], dtype=np.int64),
            np.array([f.L0, f.e0, f.a0, f.step, f.a_step]), np.array(d[:14], dtype=np.float64))


@njit(cache=True, parallel=True)
def _cell_mask(ga: np.ndarray, ra: np.ndarray, ea: np.ndarray, aa: np.ndarray, m: np.ndarray, shape: np.ndarray,
               origin: np.ndarray, sc: np.ndarray, n_split: int) -> np.ndarray:
    """Per 4-D cell: BIT_F when B >= 0 at its worst corner (the ego range split in n_split pieces to keep
    the rel/ego correlation of the lead speed), BIT_FS when one period of any request ends in F."""
    ng, nr, ne, na = ga.size - 1, ra.size - 1, ea.size - 1, aa.size - 1
    out = np.zeros(ng * nr * ne * na, dtype=np.uint8)
    for c in prange(ng * nr * ne * na):
        d = _data_of(m, shape, origin, sc)
        lat = d.f
        i = c // (nr * ne * na)
        j = (c // (ne * na)) % nr
        k = (c // na) % ne
        q = c % na
        in_f = True
        fs = True
        de = (ea[k + 1] - ea[k]) / n_split
        for s in range(n_split):
            e_a = ea[k] + s * de
            e_b = ea[k + 1] if s == n_split - 1 else ea[k] + (s + 1) * de
            L_lo = ra[j] + e_a
            if L_lo < 0.0:
                L_lo = 0.0
            if in_f and lag_lookup(ga[i], L_lo, e_b, aa[q + 1], lat, False) < 0.0:
                in_f = False
            if fs:
                g1, L1, e1, a1 = lookahead_box(ga[i], L_lo, e_b, aa[q + 1], d.u_max, d)
                if lag_lookup(g1, L1, e1, a1, lat, False) < 0.0:
                    fs = False
            if not (in_f or fs):
                break
        out[c] = (BIT_F if in_f else 0) | (BIT_FS if fs else 0) | (BIT_W if (in_f or fs) else 0)
    return out


def _decision_data(cfg: EcuConfig, cp: CertifyParams, lat: LagLattice) -> LagDecisionData:
    v, dist, act = cfg.vehicle, cfg.disturbance, cfg.vehicle.actuator_interval
    return LagDecisionData(v.u_min, v.u_max, dist.d_min, dist.d_max, cp.latency_radar_s, cp.latency_ego_s, cp.e_gap,
                           cp.e_rel, cp.e_ego, cp.T, act.tau_lo, act.tau_hi, act.dead_time_max, v.tau, lat)


def braking_model_of(cfg: EcuConfig, cp: CertifyParams) -> LagFallbackModel:
    """lag_model_of, refused (ValueError, one line) when the fallback does not provably brake: no F."""
    fm = lag_model_of(cfg, cp)
    if fm.q_fb >= 0.0:
        raise ValueError(f"the fallback does not provably brake behind this actuator: its request bound "
                         f"{fm.q_fb:+.3f} m/s^2 is not below 0 (fallback offset {cfg.fallback().offset:g} m/s against "
                         f"the speed's age and the period; raise guard.fallback_hold_s)")
    return fm


def decision_for(cfg: EcuConfig, cp: CertifyParams, lead_max: float = 60.0, ego_max: float = 37.0) -> LagDecisionData:
    """The grid-free decision for a profile's loop and actuator (F's lattice tabulated): what the guard
    needs, without a table (the critical-lag sweep asks it for many intervals)."""
    return _decision_data(cfg, cp, tabulate(braking_model_of(cfg, cp), lead_max, ego_max))


def _loop_of(table: SafetyTable, config: EcuConfig | None) -> tuple[EcuConfig, ActuatorParams]:
    """The table's closed loop (core.config_of_table) behind the actuator interval the table records."""
    from offline_reach.certify.core import config_of_table
    cfg = config_of_table(table, config)
    act = table_actuator(table.meta, table.source)
    return replace(cfg, vehicle=replace(cfg.vehicle, actuator=act)), act


def nominal_commands(base: EcuConfig, states: np.ndarray) -> np.ndarray:
    """The command the profile's controller sends at each state (what the rule bounds the request by)."""
    from offline_reach.law import command_array
    return np.asarray(command_array(states[:, 0], states[:, 1], states[:, 2], base.controller)[0], dtype=float)


@dataclass
class LagCertifyResult:
    """The certificate behind the actuator: the lattice of F, the per-cell mask for figures, its record."""

    axes: tuple[np.ndarray, ...]
    mask: np.ndarray                      # uint8 on the table's 4-D cells
    meta: dict[str, Any]
    lattice: LagLattice = field(repr=False)
    fm: LagFallbackModel = field(repr=False)
    data: LagDecisionData = field(repr=False)
    config: EcuConfig | None = field(default=None, repr=False)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(int(n) for n in self.mask.shape)

    def decide(self, gap_meas: float, rel_meas: float, ego_meas: float, accel_meas_hi: float, known: bool,
               v_fs: float = math.nan) -> int:
        """The ECU's rule (fs_ecu.model.lag_certified_rule.lag_decide), compiled; v_fs: the command FS
        would send (NaN: not known, any request)."""
        return int(lag_decide_jit(float(gap_meas), float(rel_meas), float(ego_meas), float(accel_meas_hi),
                                  float(v_fs), bool(known), self.data))

    def mask_at(self, z: np.ndarray) -> np.ndarray:
        """The mask of the cell holding each state (rows gap, rel, ego, accel; 0 off the grid); a state on
        a shared face is given the lower cell, as :meth:`CertifyResult.cell_index` does."""
        idx, inside = [], np.ones(len(z), bool)
        for q, axis in enumerate(self.axes):
            x = z[:, q]
            inside &= (x >= axis[0]) & (x <= axis[-1])
            idx.append(np.clip(np.searchsorted(axis, x, side="left") - 1, 0, axis.size - 2))
        return np.where(inside, self.mask[tuple(idx)], 0).astype(np.uint8)

    def in_f(self, z: np.ndarray) -> np.ndarray:
        """States (rows gap, rel, ego, accel) proven in F: the lattice's lower bound of B is >= 0."""
        return np.array([point_lookup(g, r + e, e, a, self.lattice, False) >= 0.0 for g, r, e, a in z], dtype=bool)

    def summary(self) -> dict[str, Any]:
        m = self.mask
        return {"cells": int(m.size), "W": int((m & BIT_W > 0).sum()), "fs_allowed": int((m & BIT_FS > 0).sum()),
                "f_cells": int((m & BIT_F > 0).sum()), "outside": int((m == 0).sum()),
                "fallback_only": int(((m & BIT_W > 0) & (m & BIT_FS == 0)).sum())}

    def coverage(self, table: SafetyTable, ego_min: float = 1.0,
                 fallback: SafetyTable | None = None) -> dict[str, float]:
        """Share of the 4-D HJ safe set (cells whose 16 corners' mean V > 0, centre ego >= ego_min) that is
        certified (W) and that allows FS; and the certified cells outside it.

        With the fallback's own 4-D table (`fallback`, the same grid) also the same against the HJ safe
        set of the loop the guard runs, FS's or the fallback's: HJ_fs u HJ_fb (``*_union``). W is
        built from F, the fallback's states, so it belongs inside that set, not inside FS's alone.
        """
        sel = self._hj_cells(table, "coverage")
        moving = self._moving(ego_min)
        sel &= moving
        n = int(sel.sum())
        w = (self.mask & BIT_W) > 0
        fs = (self.mask & BIT_FS) > 0
        out = {"hj_cells": n, "in_W": float((w & sel).sum() / max(n, 1)),
               "fs_allowed": float((fs & sel).sum() / max(n, 1)),
               "W_outside_hj": float((w & ~sel & moving).sum() / max(n, 1))}
        if fallback is not None:
            union = (sel | self._hj_cells(fallback, "coverage against the fallback's table")) & moving
            nu = int(union.sum())
            out.update({"hj_union_cells": nu, "in_W_union": float((w & union).sum() / max(nu, 1)),
                        "W_outside_union_cells": int((w & ~union & moving).sum()),
                        "W_outside_union": float((w & ~union & moving).sum() / max(nu, 1))})
        return out

    def _moving(self, ego_min: float) -> np.ndarray:
        ea = self.axes[2]
        return (0.5 * (ea[:-1] + ea[1:]) >= ego_min)[None, None, :, None]

    def _hj_cells(self, table: SafetyTable, what: str) -> np.ndarray:
        """Cells whose 16 corners' mean V of `table` (a 4-D table on this grid) is > 0."""
        if table.ndim != 4 or not all(np.array_equal(a, b) for a, b in zip(table.axes, self.axes)):
            raise ValueError(f"{what} needs the certificate on the 4-D table's own grid ({table.source})")
        v = table.value.astype(np.float64)
        s = v.shape
        centre = sum(v[a:s[0] - 1 + a, b:s[1] - 1 + b, c:s[2] - 1 + c, d:s[3] - 1 + d]
                     for a in (0, 1) for b in (0, 1) for c in (0, 1) for d in (0, 1)) / 16.0
        return np.asarray(centre > 0.0)


def certify_lagged(table: SafetyTable, config: EcuConfig | None = None, params: CertifyParams | None = None,
                   **overrides: Any) -> LagCertifyResult:
    """Certify a 4-D table's loop behind the actuator interval it records."""
    if table.ndim != 4 or table.ego_accel is None:
        raise ValueError(f"{table.source}: the certificate behind the actuator needs a 4-D table "
                         f"(gap, rel_speed, ego_speed, ego_accel), got {table.ndim} axes")
    t0 = time.perf_counter()
    cfg, act = _loop_of(table, config)
    if not isinstance(cfg.controller, FollowerStopperParams):
        raise ValueError("certify needs a FollowerStopper closed loop (the fallback is the second action)")
    cp = params if params is not None else CertifyParams.from_config(cfg, **overrides)
    fm = braking_model_of(cfg, cp)
    ga, ra, ea, aa = table.axes
    lat = tabulate(fm, float(ra[-1] + ea[-1]) + 10.0, float(ea[-1]) + 2.0)
    t_f = time.perf_counter()
    data = _decision_data(cfg, cp, lat)
    shape = tuple(a.size - 1 for a in table.axes)
    m, shp, origin, sc = _flat(data)
    mask = _cell_mask(ga, ra, ea, aa, m, shp, origin, sc, int(cp.f_split)).reshape(shape)
    t_m = time.perf_counter()
    meta = {
        "method": METHOD_LAG, "profile": cfg.name, "ndim": 4,
        "T": cp.T, "latency_radar_s": cp.latency_radar_s, "latency_ego_s": cp.latency_ego_s,
        "error_bounds": {"gap": cp.e_gap, "rel_speed": cp.e_rel, "ego_speed": cp.e_ego},
        "params": cp.to_meta(), "actuator": act.to_meta(),
        "fallback": cfg.fallback().to_meta(), "fallback_request_bound": fm.q_fb, "final_stop_speed": fm.s0,
        "params_sha256": cfg.params_sha256(),
        "wall_s": {"f_bound": round(t_f - t0, 3), "cells": round(t_m - t_f, 3), "total": round(t_m - t0, 3)},
        "soundness_tests": None,
    }
    res = LagCertifyResult(tuple(table.axes), mask, meta, lat, fm, data, cfg)
    meta["summary"] = res.summary()
    return res


# ------------------------------------------------------------ table storage
def _encode_lag_lattice(lat: LagLattice) -> dict[str, Any]:
    m = np.ascontiguousarray(np.asarray(lat.m, dtype="<f8"))
    return {"n_lead": int(lat.n_lead), "n_ego": int(lat.n_ego), "n_acc": int(lat.n_acc), "L0": float(lat.L0),
            "e0": float(lat.e0), "a0": float(lat.a0), "step": float(lat.step), "a_step": float(lat.a_step),
            "m_zlib_b64": base64.b64encode(zlib.compress(m.tobytes(), 9)).decode("ascii")}


def attach_lag_certificate(table: SafetyTable, res: LagCertifyResult) -> SafetyTable:
    """A copy of `table` whose meta carries the certificate behind the actuator."""
    if res.meta["params_sha256"] != table.params_sha256:
        raise ValueError("the certificate was computed for another closed loop than this table's")
    blob = base64.b64encode(zlib.compress(np.ascontiguousarray(res.mask).tobytes(), 9)).decode("ascii")
    cert = {"meta": res.meta, "shape": list(res.shape), "mask_zlib_b64": blob,
            "lag_fallback_bound": _encode_lag_lattice(res.lattice),
            "axes": {name: a.tolist() for name, a in zip(table.axis_names, res.axes)}}
    meta = dict(table.meta)
    meta["certificate"] = json.loads(json.dumps(cert))
    return SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=table.source,
                       ego_accel=table.ego_accel)


def read_lag_certificate(table: SafetyTable, config: EcuConfig | None = None) -> LagCertifyResult:
    """The certificate stored by attach_lag_certificate (its lattice as stored)."""
    from fs_ecu.model.lag_certificate import decode_lag_lattice
    cert = table.meta.get("certificate")
    if not isinstance(cert, dict) or "lag_fallback_bound" not in cert:
        raise ValueError(f"{table.source}: no certificate behind the actuator in this table")
    cmeta = cert["meta"]
    if cmeta.get("params_sha256") != table.params_sha256:
        raise ValueError(f"{table.source}: the certificate's hash does not match the table's closed loop")
    mask = decode_mask(cert)
    cfg, _ = _loop_of(table, config)
    cp = CertifyParams(**cmeta["params"])
    lat = decode_lag_lattice(cert["lag_fallback_bound"])
    lat = lat._replace(m=np.asarray(lat.m, dtype=np.float64))
    return LagCertifyResult(tuple(table.axes), mask.copy(), dict(cmeta), lat, lag_model_of(cfg, cp),
                            _decision_data(cfg, cp, lat), cfg)
