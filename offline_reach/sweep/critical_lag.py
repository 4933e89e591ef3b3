"""`fs-reach critical-lag`: how much actuator lag the certified guard tolerates on real drives (a sweep
over the lag interval of the certificate behind the actuator).

For a profile and a lag interval [tau_lo, tau_hi] with the dead time's bound, the certificate behind
the actuator (grid-free: F's lattice and the ECU's rule, no table needed) decides every real-drive
state with a lead and the ego moving (>= 1 m/s), by the guard's entry rule and with the actual
acceleration measured as the ECU measures it (the recorded one plus the estimate's error bound), and
unknown (u_max): the share it certifies. The critical lag is the largest tau_hi whose
share is still >= the target (90 %), found on a grid of tau_hi and refined by bisection (the share
falls as tau_hi grows: every bound of the certificate is monotone in tau_hi). Swept over the
criterion's headway h. The controller enters through the one-period lookahead only (the request its
command makes); the certified set is mostly the fallback's F.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.accel_error import accel_error_bound
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import Criterion, EcuConfig
from offline_reach.certify.lagged import decision_for, nominal_commands
from offline_reach.data.fractions import pooled_states
from offline_reach.certify.params import CertifyParams
from offline_reach.certify.shared import lag_decide_jit

__all__ = ["CriticalLag", "drive_states", "certified_share", "critical_lag", "sweep", "write_report",
           "DEFAULT_TAUS", "DEFAULT_HEADWAYS", "TARGET"]

TARGET = 0.90
DEFAULT_TAUS = tuple(round(0.05 * k, 2) for k in range(1, 21))      # 0.05 ... 1.0 s
DEFAULT_HEADWAYS = (0.2, 0.4, 0.8)                                   # s, the criterion's h
MOVING = 1.0                                                          # m/s


def drive_states(drives: Sequence[Any], moving: float = MOVING) -> np.ndarray:
    """(gap, rel, ego, accel) rows of the drives' states with a lead and the ego at >= `moving` m/s;
    accel is the recorded acceleration (NaN where the drive has none)."""
    g, r, e, a = pooled_states(drives)
    keep = e >= moving
    return np.stack([g[keep], r[keep], e[keep], a[keep]], axis=1)





def _config(base: EcuConfig, tau_lo: float, tau_hi: float, dead_time: float, h: float) -> EcuConfig:
    act = ActuatorParams(min(tau_lo, tau_hi), tau_hi, dead_time)
    return replace(base, vehicle=replace(base.vehicle, actuator=act), criterion=Criterion(base.criterion.kind, h))


def certified_share(base: EcuConfig, states: np.ndarray, tau_lo: float, tau_hi: float, dead_time: float,
                    h: float, v_fs: np.ndarray | None = None, measured: bool = True) -> float:
    """Share of `states` the guard's entry rule certifies behind this actuator: with the acceleration
    measured as the ECU does (the recorded one plus the estimate's error bound; unknown where not
    recorded) or, measured=False, unknown (u_max). v_fs: the controller's commands (nominal_commands)."""
    cfg = _config(base, tau_lo, tau_hi, dead_time, h)
    try:
        data = decision_for(cfg, CertifyParams.from_config(cfg))
    except ValueError:
        return 0.0                        # a fallback that does not provably brake certifies nothing
    top = float(cfg.vehicle.u_max)
    err = accel_error_bound(cfg)
    v = nominal_commands(base, states) if v_fs is None else v_fs
    acc = [a + err if (measured and a == a) else top for a in states[:, 3]]
    dec = [lag_decide_jit(float(g), float(r), float(e), float(a), float(c), False, data)
           for (g, r, e, _), a, c in zip(states, acc, v)]
    return float(np.mean(np.asarray(dec) != 2)) if len(dec) else math.nan


@dataclass
class CriticalLag:
    profile: str
    h: float
    dead_time: float
    tau_lo: float
    taus: list[float]
    shares: list[float]
    critical: float | None          # largest tau_hi with share >= target (None: not even the smallest)
    target: float
    shares_unknown_accel: list[float]

    def to_meta(self) -> dict[str, Any]:
        return dict(self.__dict__)


def critical_lag(base: EcuConfig, states: np.ndarray, h: float, dead_time: float, tau_lo: float = 0.2,
                 taus: Sequence[float] = DEFAULT_TAUS, target: float = TARGET, refine: float = 0.01) -> CriticalLag:
    """The share on the tau_hi grid and the largest tau_hi meeting `target` (bisection to `refine` s)."""
    v_fs = nominal_commands(base, states)
    shares = [certified_share(base, states, tau_lo, t, dead_time, h, v_fs) for t in taus]
    blind = [certified_share(base, states, tau_lo, t, dead_time, h, v_fs, measured=False) for t in taus]
    ok = [t for t, s in zip(taus, shares) if s >= target]
    crit: float | None = None
    if ok:
        lo = max(ok)
        above = [t for t in taus if t > lo]
        hi = min(above) if above else None
        while hi is not None and hi - lo > refine:
            mid = 0.5 * (lo + hi)
            if certified_share(base, states, tau_lo, mid, dead_time, h, v_fs) >= target:
                lo = mid
            else:
                hi = mid
        crit = round(lo, 3)
    return CriticalLag(base.name, float(h), float(dead_time), float(tau_lo), [float(t) for t in taus], shares,
                       crit, float(target), blind)


def sweep(bases: Sequence[EcuConfig], states: np.ndarray, headways: Sequence[float], dead_time: float | None,
          tau_lo: float = 0.2, taus: Sequence[float] = DEFAULT_TAUS, target: float = TARGET,
          progress: Any = None) -> list[CriticalLag]:
    """critical_lag for every profile x headway; the dead time is the profile's bound unless given
    (0.1 s for a profile without an actuator block)."""
    out = []
    for base in bases:
        theta = dead_time if dead_time is not None else (
            base.vehicle.actuator.dead_time_max if base.vehicle.actuator is not None else 0.1)
        for h in headways:
            out.append(critical_lag(base, states, h, theta, tau_lo, taus, target))
            if progress is not None:
                progress.update(1)
    return out


def write_report(results: Sequence[CriticalLag], out: Path, n_states: int) -> list[Path]:
    """critical_lag.json, critical_lag.md (the table) and critical_lag.png (share against tau_hi)."""
    import json

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "critical_lag.json", out / "critical_lag.md", out / "critical_lag.png"]
    paths[0].write_text(json.dumps({"states": n_states, "results": [r.to_meta() for r in results]}, indent=1))
    lines = ["| profile | criterion h | dead time | critical tau_hi (share >= 90 %) | share at tau_hi 0.2 / 0.6 s "
             "| the same, acceleration unknown |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in results:
        at = {t: s for t, s in zip(r.taus, r.shares)}
        crit = f"{r.critical:.2f} s" if r.critical is not None else f"< {r.taus[0]:g} s"
        blind = {t: s for t, s in zip(r.taus, r.shares_unknown_accel)}
        lines.append(f"| {r.profile} | {r.h:g} s | {r.dead_time:g} s | {crit} | "
                     f"{at.get(0.2, math.nan):.1%} / {at.get(0.6, math.nan):.1%} | "
                     f"{blind.get(0.2, math.nan):.1%} / {blind.get(0.6, math.nan):.1%} |")
    paths[1].write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in results:
        ax.plot(r.taus, [100 * s for s in r.shares], marker=".", label=f"{r.profile}, h = {r.h:g} s")
    ax.axhline(100 * results[0].target if results else 90, color="k", lw=0.8, ls="--")
    ax.set_xlabel("tau_hi, the actuator lag's slow end (s)")
    ax.set_ylabel(f"moving drive states certified (%), of {n_states}")
    ax.set_title("Certified share of the real drives behind the actuator")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths
