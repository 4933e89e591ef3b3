"""The paper's comparison figures: gap and speed vs time, human vs original vs modified FS.

Files: ``overview.png`` (the whole drive), ``excerpt_low_speed.png`` and
``excerpt_high_speed.png`` (windows picked automatically: the slowest and the
fastest stretch with a lead most of the time), ``headway_vs_speed.png``
(time headway against ego speed: the finding in one picture).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fs_ecu.plots import save_figure

from .comparison import Comparison

__all__ = ["plot_comparison", "pick_excerpts"]

COLORS = {"human": "tab:blue", "original_fs": "tab:red", "modified_fs": "tab:green", "lead": "tab:orange",
          "tested_fs": "tab:green", "comparison_fs": "tab:red"}
NAMES = {"human": "human (recorded)", "original_fs": "original FS", "modified_fs": "modified FS",
         "tested_fs": "FS under test", "comparison_fs": "comparison FS"}


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def pick_excerpts(t: np.ndarray, v: np.ndarray, has_lead: np.ndarray, length: float) -> dict[str, tuple[float, float]]:
    """Low- and high-speed windows of `length` s where the recording has a lead >= 80 % of the time."""
    t0, t1 = float(t[0]), float(t[-1])
    if t1 - t0 <= length:
        return {"low_speed": (t0, t1), "high_speed": (t0, t1)}
    starts = np.arange(t0, t1 - length + 1e-9, max(length / 8.0, 1.0))
    best_lo, best_hi = None, None
    for s in starts:
        m = (t >= s) & (t < s + length)
        if m.sum() < 2 or has_lead[m].mean() < 0.8:
            continue
        mean_v = float(v[m].mean())
        if mean_v > 1.0 and (best_lo is None or mean_v < best_lo[0]):
            best_lo = (mean_v, s)
        if best_hi is None or mean_v > best_hi[0]:
            best_hi = (mean_v, s)
    out = {}
    for key, best in (("low_speed", best_lo), ("high_speed", best_hi)):
        s = best[1] if best is not None else t0
        out[key] = (float(s), float(s + length))
    return out


def _draw(cmp: Comparison, ax_gap, ax_v, window: tuple[float, float] | None) -> None:
    d = cmp.drive
    lo, hi = window if window else (d.t[0], d.t[-1])
    m = (d.t >= lo) & (d.t <= hi)
    ax_gap.plot(d.t[m], d.gap[m], color=COLORS["human"], lw=1.4, label=NAMES["human"])
    # the recorded lead on top of the other lines (it is what every column follows)
    ax_v.plot(d.t[m], (d.ego_speed + d.rel_speed)[m], color=COLORS["lead"], lw=1.8, ls=(0, (4, 2)), zorder=5,
              label="lead (recorded)")
    ax_v.plot(d.t[m], d.ego_speed[m], color=COLORS["human"], lw=1.4, label=NAMES["human"])
    for key, res in cmp.results.items():
        tr = res.trace
        k = (tr["t"] >= lo) & (tr["t"] <= hi)
        step = max(1, int(k.sum() // 4000))   # keep the PNGs light
        tt = tr["t"][k][::step]
        c = COLORS.get(key, None)
        # after a collision the simulated gap goes negative: the cars touch, draw it at 0
        ax_gap.plot(tt, np.clip(tr["gap"][k][::step], 0.0, None), color=c, lw=1.1, label=NAMES.get(key, key))
        ax_v.plot(tt, tr["v"][k][::step], color=c, lw=1.1, label=f"{NAMES.get(key, key)} speed")
        ax_v.plot(tt, tr["v_cmd"][k][::step], color=c, lw=0.8, ls="--", alpha=0.8,
                  label=f"{NAMES.get(key, key)} command")
        col_t = [e["t"] for e in res.events if e["event"] == "collision" and lo <= e["t"] <= hi]
        if col_t:
            ax_gap.plot(col_t, [0.0] * len(col_t), "X", color=c, ms=10, mec="k",
                        label=f"{NAMES.get(key, key)} collision")
    ax_gap.axhline(0.0, color="k", lw=0.6)
    ax_gap.set_ylabel("gap (m)")
    ax_v.set_ylabel("speed (m/s)")
    ax_v.set_xlabel("time (s)")
    ax_gap.set_xlim(lo, hi)
    ax_gap.grid(alpha=0.3)
    ax_v.grid(alpha=0.3)
    ax_gap.legend(fontsize=7, loc="upper left")
    ax_v.legend(fontsize=6, loc="upper left", ncol=2)


def _figure(cmp: Comparison, path: Path, title: str, window: tuple[float, float] | None) -> Path:
    plt = _mpl()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    _draw(cmp, a1, a2, window)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def _headway(cmp: Comparison, path: Path) -> Path:
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(8, 5))
    d = cmp.drive
    m = np.isfinite(d.gap) & (d.ego_speed > 5.0)
    ax.scatter(d.ego_speed[m], d.gap[m] / d.ego_speed[m], s=5, alpha=0.5, color=COLORS["human"], label=NAMES["human"])
    for key, res in cmp.results.items():
        tr = res.trace
        k = np.isfinite(tr["gap"]) & (tr["v"] > 5.0)
        idx = np.nonzero(k)[0][:: max(1, int(k.sum() // 3000))]
        ax.scatter(tr["v"][idx], tr["gap"][idx] / tr["v"][idx], s=4, alpha=0.5, color=COLORS.get(key),
                   label=NAMES.get(key, key))
    ax.axhline(0.4, color="k", lw=0.8, ls=":", label="0.4 s (criterion h)")
    ax.set_xlabel("ego speed (m/s)")
    ax.set_ylabel("time headway gap / speed (s)")
    ax.set_ylim(0, 6)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"time headway vs speed: {d.name}", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_comparison(cmp: Comparison, out_dir: str | Path, excerpt_s: float | None = None,
                    windows: dict[str, tuple[float, float]] | None = None) -> dict[str, Path]:
    """Write the PNGs; `windows` ({'low_speed': (t0, t1), 'high_speed': ...}) overrides the automatic pick."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    d = cmp.drive
    length = excerpt_s or min(120.0, max(20.0, d.duration / 3.0))
    wins = pick_excerpts(d.t, d.ego_speed, d.has_lead, length)
    wins.update(windows or {})
    paths = {"overview": _figure(cmp, out / "overview.png", f"{d.name}: whole drive", None)}
    for key, win in wins.items():
        label = key.replace("_", " ")
        paths[f"excerpt_{key}"] = _figure(cmp, out / f"excerpt_{key}.png",
                                          f"{d.name}: {label} excerpt, {win[0]:.0f}-{win[1]:.0f} s", win)
    paths["headway_vs_speed"] = _headway(cmp, out / "headway_vs_speed.png")
    return paths
