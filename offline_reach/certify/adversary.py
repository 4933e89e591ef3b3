"""The optimised adversary: differential evolution over piecewise-constant lead accelerations.

Random bang-bang leads (certify_check) sample the lead's choices; this searches them. For each of
the states that came closest to the criterion under bang-bang, scipy's differential_evolution
minimises the run's smallest criterion l over d(t) = d_k on [k P, (k+1) P), d_k in [d_min, d_max],
with the certified guard in the loop, the 20 Hz hold, input ages at their bounds and the noise at
the sign that raises the FollowerStopper's command (gap +, rel +, ego -). An exit from W or l < 0
found this way would refute the certificate; the proof says none exists.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fs_ecu.model.config import EcuConfig
from offline_reach.certify.core import CertifyResult
from offline_reach.certify.check import states_in_w
from offline_reach.certify.flow import P_DMAX, P_DMIN
from offline_reach.certify.sim import certificate_of, closed_loop, loop_of, scheduled_run

__all__ = ["adversarial_search"]

AGGRESSIVE_NOISE = np.array([1.0, 1.0, -1.0])   # measured gap and rel high, ego low: FS commands more


def adversarial_search(res: CertifyResult, *, candidates: int = 2000, worst: int = 4, pieces: int = 30,
                       horizon_s: float = 60.0, maxiter: int = 10, popsize: int = 6, seed: int = 0,
                       config: EcuConfig | None = None, substeps: int = 10) -> dict[str, Any]:
    """Search leads against the `worst` of `candidates` states in W; count violations and exits."""
    from scipy.optimize import differential_evolution
    cfg = config if config is not None else EcuConfig()
    rng = np.random.default_rng(seed)
    T = float(res.meta["T"])
    n_periods = int(round(horizon_s / T))
    piece_steps = int(np.ceil(n_periods * substeps / pieces))
    cert = certificate_of(res)
    loop = loop_of(n_periods, substeps, cfg)
    t0 = time.perf_counter()
    z0 = states_in_w(res, candidates, rng)
    # short bang-bang screen (10 s) picks the states that come closest to l = 0
    lmin, _, _ = closed_loop(z0, loop_of(int(round(10.0 / T)), substeps, cfg), cert,
                             rng.uniform(0.1, 3.0, candidates), seed)
    picked = z0[np.argsort(lmin)[:worst]]
    d_lo, d_hi = float(res.p[P_DMIN]), float(res.p[P_DMAX])
    evals = 0
    rows: list[dict[str, Any]] = []
    for z in picked:
        def objective(d: np.ndarray, z: np.ndarray = z) -> float:
            nonlocal evals
            evals += 1
            lo, exits, _ = scheduled_run(z, np.asarray(d, float), piece_steps, loop, cert, AGGRESSIVE_NOISE, seed)
            return lo - 1e3 * exits
        out = differential_evolution(objective, [(d_lo, d_hi)] * pieces, maxiter=maxiter, popsize=popsize,
                                     seed=int(rng.integers(2**31)), polish=False, tol=0.0, init="sobol")
        lo, exits, fs = scheduled_run(z, out.x, piece_steps, loop, cert, AGGRESSIVE_NOISE, seed)
        rows.append({"start": [float(x) for x in z], "min_criterion_m": float(lo), "exits": int(exits),
                     "fs_share": float(fs / n_periods)})
    return {"states": len(rows), "candidates": candidates, "pieces": pieces, "piece_s": piece_steps * T / substeps,
            "horizon_s": horizon_s, "evaluations": evals, "maxiter": maxiter, "popsize": popsize,
            "criterion_violations": sum(r["min_criterion_m"] < 0 for r in rows),
            "exits_from_invariant": sum(r["exits"] for r in rows),
            "min_criterion_m": min(r["min_criterion_m"] for r in rows), "rows": rows,
            "wall_s": round(time.perf_counter() - t0, 1),
            "lead": "differential evolution over piecewise-constant d(t)", "noise": "gap +, rel +, ego - at bound"}
