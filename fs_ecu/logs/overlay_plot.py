"""The overlay figure: one panel per ego speed, V = 0 slices of each table + the data points."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from fs_ecu.plots import save_figure
from fs_ecu.logs.overlay import DataSet
from fs_ecu.model.table import SafetyTable

__all__ = ["plot_overlay"]

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
_DATA_COLORS = ("0.15", "tab:cyan", "tab:olive", "tab:gray", "darkgoldenrod", "teal")


def _label(t: SafetyTable) -> str:
    crit = t.meta.get("criterion", {})
    name = Path(t.source).stem if t.source != "<memory>" else t.meta.get("controller", {}).get("name", "table")
    return f"{name} ({crit.get('kind', '?')})"


def plot_overlay(tables: Sequence[SafetyTable], data: Sequence[DataSet], out: str | Path,
                 speeds: Sequence[float], band: float = 1.0, title: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    n = len(speeds)
    ncol = min(3, n)
    nrow = int(np.ceil(n / ncol))
    height = 4.2 * nrow + 1.0                 # + legend and title
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, height), squeeze=False)
    gap = np.concatenate([d.gap for d in data]) if data else np.zeros(0)
    rel = np.concatenate([d.rel_speed for d in data]) if data else np.zeros(0)
    ego = np.concatenate([d.ego_speed for d in data]) if data else np.zeros(0)
    which = np.concatenate([np.full(d.gap.size, min(i, len(_DATA_COLORS) - 1)) for i, d in enumerate(data)]) \
        if data else np.zeros(0, int)
    t0 = tables[0] if tables else None
    vals = [t.interpolate(gap, rel, ego) for t in tables]
    rmin = min([float(t.rel_speed[0]) for t in tables] + ([float(rel.min())] if rel.size else []))
    rmax = max([float(t.rel_speed[-1]) for t in tables] + ([float(rel.max())] if rel.size else []))
    gmax = max([min(float(t.gap[-1]), 120.0) for t in tables] + ([float(gap.max()) * 1.05] if gap.size else []))
    for ax, s in zip(axes.ravel(), speeds):
        for t, color in zip(tables, _COLORS):
            if not (t.ego_speed[0] <= s <= t.ego_speed[-1]):
                ax.text(0.02, 0.02, f"{_label(t)}: {s} m/s off grid", transform=ax.transAxes, fontsize=7, color=color)
                continue
            G, R = np.meshgrid(t.gap, t.rel_speed, indexing="ij")
            V = t.interpolate(G, R, np.full(G.shape, s))
            if np.nanmin(V) < 0 < np.nanmax(V):
                ax.contour(R, G, V, levels=[0.0], colors=[color], linewidths=1.8)
            if t is t0:
                ax.contourf(R, G, V, levels=[np.nanmin(V) - 1, 0.0], colors=["#f4cccc"], alpha=0.6)
        sel = np.abs(ego - s) <= band
        # a point is drawn as data when every table has it inside; outside any table: an x in that table's color
        inside_all = sel & np.logical_and.reduce([v > 0 for v in vals]) if vals else sel
        for k, color in enumerate(_DATA_COLORS[: len(data)]):
            m = inside_all & (which == k)
            ax.scatter(rel[m], gap[m], s=6, c=color, alpha=0.55, lw=0)
        for i, (v, color) in enumerate(zip(vals, _COLORS)):
            bad = sel & (v <= 0)
            ax.scatter(rel[bad], gap[bad], s=14 + 10 * i, c=color, marker="x", lw=1)
        off = sel & np.logical_or.reduce([~np.isfinite(v) for v in vals]) if vals else sel & False
        ax.scatter(rel[off], gap[off], s=10, facecolors="none", edgecolors="gray", lw=0.8)
        ax.set_title(f"ego {s:g} ± {band:g} m/s   (n = {int(sel.sum())})", fontsize=10)
        ax.set_xlim(rmin, rmax)
        ax.set_ylim(0, gmax)
        ax.set_xlabel("rel_speed = v_lead - v_ego (m/s)")
        ax.set_ylabel("gap (m)")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    handles = [Line2D([], [], color=c, lw=1.8, label=f"V = 0: {_label(t)}") for t, c in zip(tables, _COLORS)]
    if t0 is not None:
        handles.append(Line2D([], [], color="#f4cccc", lw=8, label=f"V <= 0 of {_label(t0)}"))
    handles += [Line2D([], [], ls="", marker="o", color=c, ms=4, alpha=0.7, label=f"{d.name}, V > 0 (every table)")
                for d, c in zip(data, _DATA_COLORS)]
    handles += [Line2D([], [], ls="", marker="x", color=c, ms=6, label=f"data, V <= 0: {_label(t)}")
                for t, c in zip(tables, _COLORS)]
    handles += [Line2D([], [], ls="", marker="o", mfc="none", mec="gray", ms=5, label="data off a grid")]
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    fig.suptitle(title or "Driving data on the safe sets (V = 0 boundary slices)", fontsize=12)
    fig.tight_layout(rect=(0, 0.7 / height, 1, 1 - 0.35 / height))
    return save_figure(fig, out)
