"""The sweep's figures: the Pareto fronts, and the safe sets of the best designs against the paper's.

Why these: the paper picks h = (0.4, 1.2, 1.8) s by eye. A design is worth
more when it keeps more of the human-driving states inside its safe set
(data share) while driving smoothly (low RMS jerk) and keeping its distance
(large minimum time headway); the fronts show which designs no other beats
on both, and where the paper's choice sits.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.controller import MODIFIED_H

from offline_reach.sweep.spec import SweepSpec

__all__ = ["pareto_front", "plot_sweep", "is_paper_design", "FRONTS"]

#: (x key, x sense, label): each front is data share inside (maximised) against x
FRONTS = (("rms_jerk_mps3", "min", "RMS jerk (m/s^3)"), ("min_time_headway_s", "max", "min time headway (s)"))


def pareto_front(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, x_sense: str = "min") -> np.ndarray:
    """Indices of the points no other point beats: y maximised, x minimised ('min') or maximised ('max')."""
    xs = np.asarray(x, float) * (1.0 if x_sense == "min" else -1.0)
    ys = np.asarray(y, float)
    keep = []
    for i in range(xs.size):
        dominated = np.any((xs <= xs[i]) & (ys >= ys[i]) & ((xs < xs[i]) | (ys > ys[i])))
        if not dominated:
            keep.append(i)
    return np.array(keep, int)


def is_paper_design(rec: dict[str, Any]) -> bool:
    h = rec.get("blocks", {}).get("controller", {}).get("h")
    return h is not None and np.allclose(h, MODIFIED_H)


def _usable(records: Sequence[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    return [r for r in records if r.get("status") == "ok" and r.get("data_inside") is not None
            and r.get("hil", {}).get(key) is not None]


def _h_label(rec: dict[str, Any]) -> str:
    h = rec.get("blocks", {}).get("controller", {}).get("h")
    return "h=(" + ", ".join(f"{v:g}" for v in h) + ")" if h else rec["key"][:6]


def _plot_fronts(records: Sequence[dict[str, Any]], path: Path) -> Path | None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fs_ecu.plots import save_figure
    if not _usable(records, FRONTS[0][0]):
        return None
    fig, axes = plt.subplots(1, len(FRONTS), figsize=(5.2 * len(FRONTS), 4.2))
    for ax, (key, sense, label) in zip(axes, FRONTS):
        rs = _usable(records, key)
        x = np.array([r["hil"][key] for r in rs], float)
        y = np.array([100.0 * r["data_inside"] for r in rs])
        front = pareto_front(x, y, sense)
        ax.scatter(x, y, s=18, c="0.6", label="designs")
        order = front[np.argsort(x[front])]
        ax.plot(x[order], y[order], "o-", color="C0", label="Pareto front")
        # front designs that tie (the same figures to plotting precision) share one label, one per line:
        # drawn one by one they overprint each other and none can be read
        ties: dict[tuple[float, float], list[int]] = {}
        for i in front:
            ties.setdefault((round(float(x[i]), 3), round(float(y[i]), 2)), []).append(int(i))
        for group in ties.values():
            ax.annotate("\n".join(_h_label(rs[i]) for i in group), (x[group[0]], y[group[0]]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points", ha="right" if sense == "max" else "left",
                        va="bottom")
        for i, r in enumerate(rs):
            if is_paper_design(r):
                ax.scatter([x[i]], [y[i]], marker="*", s=160, color="C3", zorder=5, label="paper (0.4, 1.2, 1.8)")
        ax.set(xlabel=label, ylabel="real-drive states inside the safe set (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def _best(records: Sequence[dict[str, Any]], n: int = 3) -> list[dict[str, Any]]:
    """The front designs of the first front with the most data inside (then the least jerk)."""
    key, sense, _ = FRONTS[0]
    rs = _usable(records, key)
    if not rs:
        rs = [r for r in records if r.get("status") == "ok"]
        return sorted(rs, key=lambda r: -r.get("safe_share", 0.0))[:n]
    x = [r["hil"][key] for r in rs]
    y = [r["data_inside"] for r in rs]
    front = [rs[i] for i in pareto_front(x, y, sense)]
    return sorted(front, key=lambda r: (-r["data_inside"], r["hil"][key]))[:n]


def _plot_slices(records: Sequence[dict[str, Any]], out_dir: Path, path: Path,
                 speeds: Sequence[float] = (10.0, 20.0, 30.0)) -> Path | None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fs_ecu.model.table import SafetyTable
    from fs_ecu.plots import save_figure
    chosen = _best(records)
    paper = [r for r in records if is_paper_design(r) and r.get("status") == "ok"]
    chosen = paper[:1] + [r for r in chosen if not is_paper_design(r)]
    if not chosen:
        return None
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.4 * len(speeds), 3.8), sharey=True)
    for ax, speed in zip(axes, speeds):
        for c, rec in enumerate(chosen):
            t = SafetyTable.load(out_dir / "points" / rec["table"])
            k = int(np.argmin(np.abs(t.ego_speed - speed)))
            style: dict[str, Any] = dict(colors=["C3"], linewidths=2.2) if is_paper_design(rec) else \
                dict(colors=[f"C{c % 10}"], linewidths=1.2, linestyles="--")
            ax.contour(t.gap, t.rel_speed, t.value[:, :, k].T, levels=[0.0], **style)
            ax.plot([], [], color=style["colors"][0], ls=style.get("linestyles", "-"),
                    label=("paper " if is_paper_design(rec) else "") + _h_label(rec))
        ax.set(title=f"V = 0 at ego speed {speed:g} m/s (safe: right of the line)", xlabel="gap (m)")
        ax.title.set_fontsize(8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("relative speed (m/s)")
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_sweep(spec: SweepSpec, records: Sequence[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Write pareto.png and slices.png into out_dir (those that have data); returns the paths written."""
    written = []
    for p in (_plot_fronts(records, out_dir / "pareto.png"), _plot_slices(records, out_dir, out_dir / "slices.png")):
        if p is not None:
            written.append(Path(p))
    return written
