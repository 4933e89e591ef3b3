"""A decoded series at a glance: gap, relative speed, ego speed (+ wheel speed), lead source."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from fs_ecu.plots import save_figure

__all__ = ["plot_series"]


def plot_series(series: Mapping[str, np.ndarray], out: str | Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(series["t"], float)
    t = t - t[0] if t.size else t
    fig, ax = plt.subplots(4, 1, figsize=(10, 8.5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 2, 2, 1]})
    ax[0].plot(t, series["gap"], lw=1.2, label="gap")
    ax[0].set_ylabel("gap (m)")
    ax[1].plot(t, series["rel_speed"], lw=1.0, color="tab:orange")
    ax[1].axhline(0, color="0.6", lw=0.6)
    ax[1].set_ylabel("rel_speed (m/s)")
    ax[2].plot(t, series["ego_speed"], lw=1.2, color="tab:green", label="ego_speed")
    if "wheel_speed" in series:
        ax[2].plot(t, series["wheel_speed"], lw=0.8, ls="--", color="k", label="mean wheel speed")
    ax[2].legend(fontsize=8, loc="best")
    ax[2].set_ylabel("speed (m/s)")
    src = np.asarray(series["lead_source"], float)
    ax[3].step(t, np.where(src < 0, np.nan, src), where="post", color="tab:purple")
    ax[3].set_ylabel("lead source")
    ax[3].set_xlabel("time since the first frame (s)")
    rej = np.asarray(series.get("n_rejected", np.zeros(t.size)))
    if rej.any():
        for x in t[rej > 0]:
            ax[0].axvline(x, color="red", lw=0.4, alpha=0.4)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or "decoded log", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, out)
