"""`certify`: a sound, infinite-horizon, sampled-data invariant set of the ECU on a table's grid.

Pieces (one job each): certify_flow (one held command period over a box),
certify_fallback (F, the fallback's own infinite-horizon invariant), certify_game
(per-cell transitions and the greatest fixed point with prefix sums),
certify_guard (the certified decision from a measurement). This module wires them
and holds the result. The proof is in docs/certify.md.

Mask per cell (uint8): bit0 FS allowed (the FollowerStopper's period, limiter and
fallback mixes included, keeps l >= 0 and lands in the invariant), bit1 in W
(the fallback is allowed: it keeps the invariant from every W cell), bit2 the
whole cell lies in F. 0 = outside W.
"""

from __future__ import annotations

import base64
import json
import time
import zlib
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fs_ecu.model.certificate import BIT_F, BIT_FS, BIT_W
from fs_ecu.model.config import EcuConfig, list_profiles, load_config
from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.fallback import FallbackBound, fallback_bound
from offline_reach.certify.game import fcells, greatest_fixed_point, prefix_sum, transitions
from fs_ecu.model.certificate import decode_lattice, encode_lattice
from fs_ecu.model.certified_rule import DecisionData, candidate_box, decision_data
from offline_reach.certify.guard import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, decide_jit
from offline_reach.certify.flow import P_DMAX, P_DMIN, P_UMAX, P_UMIN
from offline_reach.certify.params import CertifyParams, pack
from offline_reach.sim.simulate import ClosedLoop

__all__ = ["certify", "CertifyResult", "CertifyParams", "attach_certificate", "read_certificate",
           "config_of_table", "profile_of_table", "BIT_FS", "BIT_W", "BIT_F", "METHOD", "DEFAULT_AXES"]

METHOD = "cell-abstraction/interval+monotone-corners/fallback-forever-terminal/gfp-prefix-sums"
#: The shipped tables' grid (gap, rel_speed, ego_speed): start, stop, points.
DEFAULT_AXES = ((0.0, 160.0, 101), (-20.0, 15.0, 71), (0.0, 35.0, 71))


def profile_of_table(table: SafetyTable) -> EcuConfig | None:
    """The shipped profile the table's build record names, when its loop or its fallback's loop
    hashes like the table (else None): a fallback table runs under its profile's settings too.

    Why: the certificate's assumptions (command period, input ages, error bounds, the fallback's
    hold) are run-time settings of the profile, not of the closed loop the hash covers. Without
    this, every table was certified under EcuConfig()'s defaults, the fs_ecu DBC's 20 Hz, which
    is not the RAV4's 33.3 Hz ACC_CONTROL nor its radar's resolution.
    """
    build = table.meta.get("build")
    cfg_meta = build.get("config") if isinstance(build, dict) else None
    name = cfg_meta.get("profile") if isinstance(cfg_meta, dict) else None
    if not isinstance(name, str) or name not in list_profiles():
        return None
    cfg = load_config(name)
    loops = (cfg.params_sha256(), cfg.with_controller(cfg.fallback()).params_sha256())
    return cfg if table.params_sha256 in loops else None


def config_of_table(table: SafetyTable, config: EcuConfig | None = None) -> EcuConfig:
    """The closed loop a table was built for, with run-time settings from `config`, else from its
    profile (:func:`profile_of_table`), else EcuConfig()'s defaults."""
    loop = ClosedLoop.from_meta(table.meta)
    base = config if config is not None else (profile_of_table(table) or EcuConfig())
    cfg = replace(base, controller=loop.controller, vehicle=loop.vehicle, disturbance=loop.disturbance,
                  criterion=loop.criterion)
    if cfg.params_sha256() != table.params_sha256:
        raise ValueError(f"{table.source}: the rebuilt closed loop does not hash like the table")
    return cfg


@dataclass
class CertifyResult:
    """The certificate: the grid's axes, the per-cell mask and how it was obtained."""

    gap: np.ndarray
    rel_speed: np.ndarray
    ego_speed: np.ndarray
    mask: np.ndarray                      # uint8, (len(gap)-1, len(rel)-1, len(ego)-1)
    meta: dict[str, Any]
    p: np.ndarray = field(repr=False)     # packed parameters (certify_flow.P)
    fb: FallbackBound = field(repr=False)
    #: the configuration certified (its ecu block: rates, limiter); None when read from a table file
    config: EcuConfig | None = field(default=None, repr=False)
    _sums: tuple = field(default=(), init=False, repr=False)
    _data: DecisionData | None = field(default=None, init=False, repr=False)

    # --------------------------------------------------------------- lookup
    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.mask.shape)  # type: ignore[return-value]  # tuple() of a generator over 3 axes; mypy sees tuple[X, ...]

    def cell_index(self, gap: Any, rel: Any, ego: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell indices (i, j, k) of states (arrays); -1 on every axis for a state off the grid.
        A state on a shared face is given the lower cell (both contain it; the guard uses boxes)."""
        pts = np.broadcast_arrays(np.asarray(gap, float), np.asarray(rel, float), np.asarray(ego, float))
        idx = []
        inside = np.ones(pts[0].shape, bool)
        for axis, x in zip((self.gap, self.rel_speed, self.ego_speed), pts):
            inside &= (x >= axis[0]) & (x <= axis[-1])
            idx.append(np.clip(np.searchsorted(axis, x, side="left") - 1, 0, axis.size - 2))
        return tuple(np.where(inside, i, -1) for i in idx)  # type: ignore[return-value]  # tuple() of a generator over 3 axes; mypy sees tuple[X, ...]

    def mask_at(self, gap: Any, rel: Any, ego: Any) -> np.ndarray:
        """The mask of the cell holding each state (0 off the grid)."""
        i, j, k = self.cell_index(gap, rel, ego)
        out = self.mask[np.maximum(i, 0), np.maximum(j, 0), np.maximum(k, 0)]
        return np.where(i >= 0, out, 0).astype(np.uint8)

    def in_f(self, gap: Any, rel: Any, ego: Any) -> np.ndarray:
        """States proven in F (the fallback keeps l >= 0 from them for ever)."""
        g, r, e = np.broadcast_arrays(np.asarray(gap, float), np.asarray(rel, float), np.asarray(ego, float))
        return self.fb.lower(g, r + e, e) >= 0.0

    def sums(self) -> tuple[np.ndarray, np.ndarray]:
        """Prefix sums of cells not allowing FS and of cells outside W (for O(1) box tests)."""
        if not self._sums:
            self._sums = (prefix_sum((self.mask & BIT_FS == 0).astype(np.uint8)),
                          prefix_sum((self.mask & BIT_W == 0).astype(np.uint8)))
        return self._sums

    def decision_data(self) -> DecisionData:
        """The certified decision's data (arrays for the compiled rule), built once."""
        if self._data is None:
            p = self.p
            self._data = decision_data((self.gap, self.rel_speed, self.ego_speed), self.mask, p[P_UMIN], p[P_UMAX],
                                       p[P_DMIN], p[P_DMAX], self.meta["params"], self.fb.lattice())
        return self._data

    def decide(self, gap_meas: float, rel_meas: float, ego_meas: float, known_in_invariant: bool) -> int:
        """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one (noisy, late) measurement: the ECU's rule
        (fs_ecu.model.certified_rule.decide), compiled."""
        return int(decide_jit(float(gap_meas), float(rel_meas), float(ego_meas), bool(known_in_invariant),
                              self.decision_data()))

    def candidate_box(self, gap_meas: float, rel_meas: float, ego_meas: float) -> tuple[float, ...]:
        return tuple(candidate_box(float(gap_meas), float(rel_meas), float(ego_meas), self.decision_data()))

    # -------------------------------------------------------------- figures
    def coverage(self, table: SafetyTable, ego_min: float = 1.0) -> dict[str, float]:
        """Share of the HJ safe set (cells whose centre has V > 0, centre ego >= ego_min) inside W,
        and allowing FS. Needs the table's own grid."""
        if not all(np.array_equal(a, b) for a, b in ((table.gap, self.gap), (table.rel_speed, self.rel_speed),
                                                     (table.ego_speed, self.ego_speed))):
            raise ValueError("coverage needs the certificate on the table's own grid")
        v = table.value.astype(np.float64)
        centre = 0.125 * sum(v[a:v.shape[0] - 1 + a, b:v.shape[1] - 1 + b, c:v.shape[2] - 1 + c]
                             for a in (0, 1) for b in (0, 1) for c in (0, 1))
        ec = 0.5 * (self.ego_speed[:-1] + self.ego_speed[1:])
        sel = (centre > 0.0) & (ec >= ego_min)[None, None, :]
        n = int(sel.sum())
        w = (self.mask & BIT_W) > 0
        fs = (self.mask & BIT_FS) > 0
        return {"hj_cells": n, "in_W": float((w & sel).sum() / max(n, 1)),
                "fs_allowed": float((fs & sel).sum() / max(n, 1)),
                "W_outside_hj": float((w & ~sel & (ec >= ego_min)[None, None, :]).sum() / max(n, 1))}

    def summary(self) -> dict[str, Any]:
        m = self.mask
        n = m.size
        return {"cells": int(n), "W": int((m & BIT_W > 0).sum()), "fs_allowed": int((m & BIT_FS > 0).sum()),
                "fallback_only": int(((m & BIT_W > 0) & (m & BIT_FS == 0)).sum()),
                "f_cells": int((m & BIT_F > 0).sum()), "outside": int((m == 0).sum())}


def _axes(table: SafetyTable | None, axes: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if axes is not None:
        return tuple(np.asarray(a, float) for a in axes)  # type: ignore[return-value]  # tuple() of a generator over 3 axes; mypy sees tuple[X, ...]
    if table is not None:
        return table.gap, table.rel_speed, table.ego_speed
    return tuple(np.linspace(*a) for a in DEFAULT_AXES)  # type: ignore[return-value]  # tuple() of a generator over 3 axes; mypy sees tuple[X, ...]


def certify(source: SafetyTable | EcuConfig | str, *, config: EcuConfig | None = None,
            params: CertifyParams | None = None, axes: Any = None, terminal_f: bool = True,
            **overrides: Any) -> CertifyResult:
    """Certify the sampled, delayed, noisy loop on a grid.

    source: a SafetyTable (its grid and closed loop), a table name/path, or an EcuConfig (the shipped
    grid unless `axes`). `params` or keyword overrides (e_gap=..., latency_radar_s=...) set the
    assumptions; defaults come from the config (certify_params). terminal_f=False drops F (the pure
    one-period game: only to show what F adds).
    """
    t0 = time.perf_counter()
    table: SafetyTable | None = None
    if isinstance(source, str):
        source = SafetyTable.load(resolve_table(source))
    if isinstance(source, SafetyTable):
        table = source
        cfg = config_of_table(table, config)
    else:
        cfg = source
    cp = params if params is not None else CertifyParams.from_config(cfg, **overrides)
    p = pack(cfg, cp)
    ga, ra, ea = _axes(table, axes)
    lead_max = float(ra[-1] + ea[-1]) + 10.0
    fb = fallback_bound(p, lead_max, float(ea[-1]) + 2.0, step=cp.lattice, substeps=cp.substeps)
    if not terminal_f:
        fb = FallbackBound(fb.L0, fb.e0, fb.step, np.full_like(fb.m, -np.inf))
    t_f = time.perf_counter()
    shape = (ga.size - 1, ra.size - 1, ea.size - 1)
    fcell = fcells(ga, ra, ea, fb.m, fb.L0, fb.e0, fb.step, int(cp.f_split))
    lmin, rng, flags = transitions(ga, ra, ea, p, fb.m, fb.L0, fb.e0, fb.step)
    t_tr = time.perf_counter()
    W, ok, iters = greatest_fixed_point(shape, fcell, lmin, rng, flags)
    t_gfp = time.perf_counter()
    mask = (W * BIT_W | (W & ok[0]) * BIT_FS | (W & fcell) * BIT_F).astype(np.uint8).reshape(shape)
    meta = {
        "method": METHOD,
        "profile": cfg.name,              # whose ecu/guard settings the assumptions below come from
        "T": cp.T, "latency_radar_s": cp.latency_radar_s, "latency_ego_s": cp.latency_ego_s,
        "error_bounds": {"gap": cp.e_gap, "rel_speed": cp.e_rel, "ego_speed": cp.e_ego},
        "params": cp.to_meta(),
        "terminal_f": bool(terminal_f),
        "iterations": int(iters),
        "params_sha256": cfg.params_sha256(),
        "fallback": cfg.fallback().to_meta(),
        "wall_s": {"f_bound": round(t_f - t0, 3), "transitions": round(t_tr - t_f, 3),
                   "fixed_point": round(t_gfp - t_tr, 3), "total": round(t_gfp - t0, 3)},
        "soundness_tests": None,
    }
    res = CertifyResult(ga, ra, ea, mask, meta, p, fb, cfg)
    meta["summary"] = res.summary()
    return res


# ------------------------------------------------------------ table storage
def attach_certificate(table: SafetyTable, result: CertifyResult) -> SafetyTable:
    """A copy of `table` whose meta carries the certificate (mask zlib+base64, axes, meta).

    The table's params_sha256 covers the closed loop; the certificate records the same hash and is
    refused on read when they differ.
    """
    if result.meta["params_sha256"] != table.params_sha256:
        raise ValueError("the certificate was computed for another closed loop than this table's")
    blob = base64.b64encode(zlib.compress(np.ascontiguousarray(result.mask).tobytes(), 9)).decode("ascii")
    cert = {"meta": result.meta, "shape": list(result.shape), "mask_zlib_b64": blob,
            "fallback_bound": encode_lattice(result.fb.lattice()),
            "axes": {"gap": result.gap.tolist(), "rel_speed": result.rel_speed.tolist(),
                     "ego_speed": result.ego_speed.tolist()}}
    meta = dict(table.meta)
    meta["certificate"] = json.loads(json.dumps(cert))
    return SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=table.source)


def read_certificate(table: SafetyTable, config: EcuConfig | None = None) -> CertifyResult:
    """The certificate stored by attach_certificate (its F lattice as stored; rebuilt, ~1 s, when absent)."""
    cert = table.meta.get("certificate")
    if not isinstance(cert, dict):
        raise ValueError(f"{table.source}: no certificate in this table")
    cmeta = cert["meta"]
    if cmeta.get("params_sha256") != table.params_sha256:
        raise ValueError(f"{table.source}: the certificate's hash does not match the table's closed loop")
    shape = tuple(int(n) for n in cert["shape"])
    mask = np.frombuffer(zlib.decompress(base64.b64decode(cert["mask_zlib_b64"])), dtype=np.uint8).reshape(shape)
    cfg = config_of_table(table, config)
    cp = CertifyParams(**cmeta["params"])
    p = pack(cfg, cp)
    ax = cert["axes"]
    ga, ra, ea = (np.asarray(ax[k], float) for k in ("gap", "rel_speed", "ego_speed"))
    stored = cert.get("fallback_bound")
    if isinstance(stored, dict):
        lat = decode_lattice(stored)
        fb = FallbackBound(lat.L0, lat.e0, lat.step, np.asarray(lat.m, dtype=np.float64).reshape(lat.n_lead, lat.n_ego))
    else:
        fb = fallback_bound(p, float(ra[-1] + ea[-1]) + 10.0, float(ea[-1]) + 2.0, step=cp.lattice,
                            substeps=cp.substeps)
    return CertifyResult(ga, ra, ea, mask.copy(), dict(cmeta), p, fb)


__all__ += ["DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE"]
