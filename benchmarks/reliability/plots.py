"""Figures of the reliability report (matplotlib, Agg): fault timelines, reactions, soak memory."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fs_ecu.plots import save_figure  # noqa: E402
from hil.harness import EcuSetup  # noqa: E402

from .common import CaseResult, ecu_setup  # noqa: E402
from .faultcases import fault_cases, following_drive, run_fault_case  # noqa: E402

__all__ = ["plot_fault_timelines", "plot_reactions", "plot_soak_rss"]


def plot_fault_timelines(path: str | Path, ecu: tuple | None = None) -> Path:
    """Three injected faults in the closed loop: SPEED_CMD, ego speed, ENGAGED and ECU_STATUS.FAULT."""
    config, table, note = ecu or ecu_setup()
    setup = EcuSetup(config, table, False, note)
    drive = following_drive(45.0)
    wanted = ("radar dropout", "frozen radar counter", "lead cut-in")
    cases = [c for c in fault_cases(10.0, 12.0, quick=True) if c.name.startswith(wanted)]
    fig, axes = plt.subplots(len(cases), 1, figsize=(10, 2.6 * len(cases)), sharex=False)
    for ax, case in zip(np.atleast_1d(axes), cases):
        _, res = run_fault_case(case, drive, setup)
        tr = res.trace
        t = tr["t"]
        f0 = min(f.t0 for f in case.faults)
        f1 = max(f.t1 for f in case.faults)
        m = (t >= f0 - 1.0) & (t <= f1 + 2.0)
        ax.plot(t[m], tr["v"][m], label="ego speed")
        ax.plot(t[m], tr["v_cmd"][m], "--", label="SPEED_CMD")
        ax.fill_between(t[m], 0, np.where(tr["engaged"][m] > 0, 1, 0) * np.nanmax(tr["v"][m]) * 1.1,
                        color="g", alpha=0.1, step="post", label="ENGAGED")
        for f in case.faults:
            ax.axvspan(f.t0, f.t1, color="r", alpha=0.12)
        ax2 = ax.twinx()
        ax2.step(t[m], tr["fault"][m], where="post", color="tab:red", lw=0.8, label="ECU_STATUS.FAULT bits")
        ax2.set_ylabel("FAULT", color="tab:red")
        ax.set_ylabel("m/s")
        ax.set_title(f"{case.name} (red band: injected fault)", fontsize=10)
        # one legend for both axes: the FAULT trace lives on the twin axis
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="lower left", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def plot_reactions(rows: Sequence[CaseResult], path: str | Path) -> Path:
    """Reaction (fault -> ENGAGED=0 or braking) and recovery times per HIL case."""
    hil = [r for r in rows if r.case.startswith("HIL:") and r.details.get("reactions_s")]
    fig, ax = plt.subplots(figsize=(10, 0.45 * max(len(hil), 3) + 1.2))
    names = [r.case[5:] for r in hil]
    y = np.arange(len(hil))
    for i, r in enumerate(hil):
        re = np.array(r.details["reactions_s"]) * 1e3
        rc = np.array(r.details.get("recoveries_s") or [np.nan]) * 1e3
        ax.scatter(re, np.full(re.size, i - 0.12), color="tab:red", s=18, label="reaction" if i == 0 else None)
        ax.scatter(rc, np.full(rc.size, i + 0.12), color="tab:green", s=18, marker="s",
                   label="recovery / outage" if i == 0 else None)
    ax.set_yticks(y, names, fontsize=8)
    ax.set_xlabel("ms")
    ax.axvline(50, color="k", lw=0.5, ls=":", label="50 ms (one 20 Hz command period)")
    ax.set_title("HIL fault injection: reaction and recovery per injected fault (lockstep, 20 Hz commands)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def plot_soak_rss(row: CaseResult, path: str | Path) -> Path:
    rss = np.array(row.details["rss_mb"])
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(rss[:, 0] / 60.0, rss[:, 1], marker=".")
    ax.set_xlabel("simulated minutes")
    ax.set_ylabel("RSS [MB]")
    ax.set_title(row.case + ": resident memory")
    lo = float(rss[:, 1].min())
    ax.set_ylim(lo - 1, max(float(rss[:, 1].max()), lo + 5) + 1)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)
