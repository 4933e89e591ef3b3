"""`fs-reach certify`'s work: certify a table, measure the result, store it (no argument parsing).

Figures (against the table's own HJ set and, for a 4-D table whose fallback table is shipped, against
the union of both HJ sets): the share of the HJ safe set (ego >= 1 m/s) inside W and allowing the
FollowerStopper, and the share of the real drives' states (1 Hz CSVs) the
certified guard calls NOMINAL / OVERRIDE / outside. The write is the table's own atomic save, with
the certificate in meta, hash-bound to the same closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.config import EcuConfig
from fs_ecu.model.table import SafetyTable, find_shipped_table
from offline_reach.data.fractions import pooled_states
from offline_reach.certify.core import DECIDE_FB, DECIDE_FS, CertifyResult, attach_certificate, certify, config_of_table
from offline_reach.certify.lagged import LagCertifyResult, attach_lag_certificate, certify_lagged, nominal_commands

__all__ = ["CertifyRun", "LagCertifyRun", "run_certify", "run_certify_lagged", "drive_shares", "DEFAULT_DATA_DIR"]

#: The real drives, relative to the repository root (the shared checkout's data folder).
DEFAULT_DATA_DIR = Path("..") / "shared" / "data"


@dataclass
class CertifyRun:
    result: CertifyResult
    table: SafetyTable          # the table with the certificate attached
    coverage: dict[str, float]
    drives: dict[str, Any] | None

    def lines(self) -> list[str]:
        m, c = self.result.meta, self.coverage
        out = [f"certified {self.result.shape} cells in {m['wall_s']['total']:.2f} s, {m['iterations']} iterations "
               f"(T {m['T']:g} s, ages radar {m['latency_radar_s']:g} s / ego {m['latency_ego_s']:g} s, errors "
               + ", ".join(f"{k} {v:g}" for k, v in m["error_bounds"].items()) + ")",
               f"W covers {c['in_W']:.1%} of the HJ safe set (ego >= 1 m/s, {c['hj_cells']} cells); "
               f"FS allowed on {c['fs_allowed']:.1%}; W outside the HJ set {c['W_outside_hj']:.1%}"]
        if self.drives is not None:
            d = self.drives
            out.append(f"real drives: {d['states']} states with a lead, {d['in_W']:.1%} inside W "
                       f"(FS {d['fs']:.1%}, fallback only {d['fallback_only']:.1%}); HJ V > 0 {d['hj_safe']:.1%}")
        st = m.get("soundness_tests")
        if st:
            op, cl = st["one_period"], st["closed_loop"]
            out.append(f"soundness: one period {op['samples']} samples, {op['escapes']} escapes, "
                       f"{op['criterion_violations']} criterion violations; closed loop {cl['states']} states x "
                       f"{cl['horizon_s']:g} s, {cl['criterion_violations']} violations, "
                       f"{cl['exits_from_invariant']} exits")
        return out


def drive_shares(res: CertifyResult, table: SafetyTable, drives: Sequence[Any]) -> dict[str, Any]:
    """Shares of the drives' states (with a lead, on the grid or not) by certified decision (entry rule)."""
    g, r, e, _ = pooled_states(drives)
    dec = np.array([res.decide(a, b, c, False) for a, b, c in zip(g, r, e)])
    n = max(len(g), 1)
    v = table.interpolate(*table.clamp_query(g, r), e)
    return {"states": int(len(g)), "drives": [d.name for d in drives], "fs": float((dec == DECIDE_FS).sum() / n),
            "fallback_only": float((dec == DECIDE_FB).sum() / n), "in_W": float((dec != 2).sum() / n),
            "hj_safe": float((v > 0).sum() / n)}


def run_certify(table: SafetyTable, *, drives: Sequence[Any] = (), soundness_samples: int = 0,
                soundness_states: int = 0, config: EcuConfig | None = None,
                **overrides: Any) -> "CertifyRun | LagCertifyRun":
    """Certify `table` (overrides: latency_radar_s, latency_ego_s, e_gap, e_rel, e_ego), optionally
    record the soundness tests, measure coverage and the drives' shares, attach the certificate.
    config: whose run-time settings the assumptions come from (default: the table's profile)."""
    if table.ndim == 4:
        return run_certify_lagged(table, drives=drives, soundness_states=soundness_states, config=config,
                                  **overrides)
    res = certify(table, config=config, **overrides)
    if soundness_samples or soundness_states:
        from offline_reach.certify.check import record_soundness
        record_soundness(res, config_of_table(table, config), n_period=soundness_samples, n_loop=soundness_states)
    cov = res.coverage(table)
    res.meta["coverage"] = cov
    shares = drive_shares(res, table, drives) if drives else None
    if shares is not None:
        res.meta["drives"] = shares
    return CertifyRun(res, attach_certificate(table, res), cov, shares)


@dataclass
class LagCertifyRun:
    """`fs-reach certify` on a 4-D table: the certificate behind the actuator and its figures."""

    result: LagCertifyResult
    table: SafetyTable
    coverage: dict[str, Any]
    drives: dict[str, Any] | None

    def lines(self) -> list[str]:
        m, c = self.result.meta, self.coverage
        act = m["actuator"]
        out = [f"certified {self.result.shape} cells behind the actuator (tau_a in [{act['tau_lo']:g}, "
               f"{act['tau_hi']:g}] s, dead time <= {act['dead_time_max']:g} s) in {m['wall_s']['total']:.2f} s "
               f"(T {m['T']:g} s, ages radar {m['latency_radar_s']:g} s / ego {m['latency_ego_s']:g} s, errors "
               + ", ".join(f"{k} {v:g}" for k, v in m["error_bounds"].items())
               + f"; the fallback requests <= {m['fallback_request_bound']:.3f} m/s^2)",
               f"W covers {c['in_W']:.1%} of the HJ safe set (ego >= 1 m/s, {c['hj_cells']} cells); "
               f"FS allowed on {c['fs_allowed']:.1%}; W outside the HJ set {c['W_outside_hj']:.1%}"]
        if "hj_union_cells" in c:
            out.append(f"with the fallback's table ({c['fallback_table']}): W covers {c['in_W_union']:.1%} of "
                       f"HJ_fs u HJ_fb ({c['hj_union_cells']} cells); W outside it: "
                       f"{c['W_outside_union_cells']} cells ({c['W_outside_union']:.1%})")
        if self.drives is not None:
            d = self.drives
            out.append(f"real drives: {d['states']} states with a lead, {d['in_W']:.1%} certified whatever the "
                       f"actual acceleration (FS {d['fs']:.1%}, fallback only {d['fallback_only']:.1%})")
        st = m.get("soundness_tests")
        if st:
            cl = st["closed_loop"]
            out.append(f"soundness: closed loop {cl['states']} states x {cl['horizon_s']:g} s, lag plays in the "
                       f"interval, dead time at its bound: {cl['criterion_violations']} violations, "
                       f"{cl['flagged_periods']} periods flagged outside")
        return out


def lag_drive_shares(res: LagCertifyResult, drives: Sequence[Any]) -> dict[str, Any]:
    """Shares of the drives' states with a lead by certified decision (entry rule, acceleration unknown)."""
    g, r, e, _ = pooled_states(drives)
    top = float(res.data.u_max)
    assert res.config is not None
    v = nominal_commands(res.config, np.stack([g, r, e], axis=1))
    dec = np.array([res.decide(a, b, c, top, False, w) for a, b, c, w in zip(g, r, e, v)])
    n = max(len(g), 1)
    return {"states": int(len(g)), "drives": [d.name for d in drives], "fs": float((dec == DECIDE_FS).sum() / n),
            "fallback_only": float((dec == DECIDE_FB).sum() / n), "in_W": float((dec != 2).sum() / n),
            "accel": "unknown (u_max)"}


def run_certify_lagged(table: SafetyTable, *, drives: Sequence[Any] = (), soundness_states: int = 0,
                       config: EcuConfig | None = None, **overrides: Any) -> LagCertifyRun:
    """The 4-D table's certificate behind its actuator, its figures and the closed-loop check."""
    from offline_reach.certify.lag_sim import check_lagged
    res = certify_lagged(table, config=config, **overrides)
    if soundness_states:
        res.meta["soundness_tests"] = {"closed_loop": check_lagged(res, n=soundness_states, horizon_s=60.0)}
    fallback = shipped_fallback_of(table, res)
    cov: dict[str, Any] = dict(res.coverage(table, fallback=fallback))
    if fallback is not None:
        cov["fallback_table"] = Path(fallback.source).name
    res.meta["coverage"] = cov
    shares = lag_drive_shares(res, drives) if drives else None
    if shares is not None:
        res.meta["drives"] = shares
    return LagCertifyRun(res, attach_lag_certificate(table, res), cov, shares)


def shipped_fallback_of(table: SafetyTable, res: LagCertifyResult) -> SafetyTable | None:
    """The shipped 4-D table of the guard's fallback for the same loop and actuator, on the same grid
    (None: none is shipped): the other half of the HJ set the guarded loop can keep, against which W
    is measured as well."""
    cfg = res.config
    if cfg is None:
        return None
    path = find_shipped_table(cfg.with_controller(cfg.fallback()).params_sha256(), cfg.vehicle.actuator_interval)
    if path is None:
        return None
    fallback = SafetyTable.load(path)
    same_grid = fallback.ndim == 4 and all(np.array_equal(a, b) for a, b in zip(fallback.axes, res.axes))
    return fallback if same_grid else None
