"""The identification's report folder: one PNG per maneuver, the summary table, the fitted interval.

``report.md`` is for a person (the table like openpilot's longitudinal report, the interval, the
comfort figures, the notes), ``identify.json`` holds the same numbers for a program, and
``<maneuver>.png`` shows each maneuver's repeats overlaid: the request, the measured acceleration
(the speed's smoothed derivative), the measured speed and the fitted model's speed. The caller
writes the folder as a whole (:func:`fs_ecu.model.atomic.atomic_folder`).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from fs_ecu.logs.identify.analysis import Identification, run_metrics, smoothed_accel
from fs_ecu.logs.identify.fit import FitResult, simulate_speed
from fs_ecu.plots import save_figure

__all__ = ["summary_rows", "write_report"]


def summary_rows(ident: Identification) -> list[dict[str, Any]]:
    theta = {f.segment: f.theta for f in ident.fit.per_segment}
    return [run_metrics(c, theta.get(c.segment.name, float("nan"))) for c in ident.cuts]


def _fmt(x: Any, nd: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def _interval(f: FitResult) -> str:
    return (f"tau_a = {f.tau:.3f} s in [{f.tau_interval[0]:.3f}, {f.tau_interval[1]:.3f}], "
            f"theta = {f.theta:.3f} s in [{f.theta_interval[0]:.3f}, {f.theta_interval[1]:.3f}] "
            f"(speed residual {f.rms_residual:.4f} m/s rms)")


def _plot(name: str, cuts: list[Any], fit: FitResult, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, c in enumerate(cuts):
        seg = c.segment
        t = np.arange(seg.v.size) * seg.dt - 1.0
        col = f"C{i % 10}"
        ax1.step(t, seg.a_req, where="post", color=col, lw=1.2, label=f"request #{i + 1}")
        ax1.plot(t, smoothed_accel(seg.v, seg.dt), color=col, lw=0.8, alpha=0.6)
        ax2.plot(t, seg.v, color=col, lw=1.0, label=f"measured #{i + 1}")
        model = simulate_speed(seg.a_req, seg.dt, fit.tau, fit.theta, float(seg.v[0]))
        ax2.plot(t, model, color="k", lw=0.8, ls="--", label="fitted model" if i == 0 else None)
    ax1.set_ylabel("acceleration (m/s^2)")
    ax1.set_title(f"{name}: request (steps), response (thin); fitted tau_a {fit.tau:.3f} s, theta {fit.theta:.3f} s")
    ax2.set_ylabel("speed (m/s)")
    ax2.set_xlabel("time from the first action (s)")
    ax1.legend(fontsize=7, ncol=3)
    ax2.legend(fontsize=7, ncol=3)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    save_figure(fig, path)


def write_report(ident: Identification, out: str | Path, *, source: str, vehicle: str,
                 notes: list[str] | None = None, plots: bool = True) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = summary_rows(ident)
    groups: dict[str, list[Any]] = defaultdict(list)
    for c in ident.cuts:
        groups[c.maneuver.name].append(c)
    if plots:
        for name, cuts in groups.items():
            _plot(name, cuts, ident.fit, out / f"{name}.png")
    lines = [f"# Longitudinal maneuvers: {source}", "", f"vehicle: {vehicle}", "",
             "## Fitted actuator", "", "all runs: " + _interval(ident.fit)]
    for d, f in ident.by_direction.items():
        lines.append(f"{d}: " + _interval(f))
    if ident.directions_differ:
        lines.append("braking and driving differ (their intervals do not overlap): the block is the hull of both")
    lines += ["", "profile block (rounded outward):", "", "```yaml", "vehicle:", "  actuator:"]
    lines += [f"    {k}: {v:g}" for k, v in ident.block.items()]
    lines += ["```", "", "## Runs", "",
              "| run | step (m/s^2) | rise time (s) | overshoot (%) | dead time (s) | steady-state error (m/s^2) "
              "| 2-s avg decel (m/s^2) | 1-s avg jerk (m/s^3) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['segment']} | {_fmt(r['request_step_mps2'])} | {_fmt(r['rise_time_s'])} | "
                     f"{_fmt(r['overshoot_pct'], 1)} | {_fmt(r['dead_time_s'], 3)} | "
                     f"{_fmt(r['steady_state_error_mps2'])} | {_fmt(r['decel_2s_avg_mps2'])} | "
                     f"{_fmt(r['jerk_1s_avg_mps3'])} |")
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    payload = {"source": source, "vehicle": vehicle, "fit": ident.fit.to_dict(),
               "by_direction": {k: f.to_dict() for k, f in ident.by_direction.items()},
               "directions_differ": ident.directions_differ, "actuator": ident.block, "runs": rows,
               "notes": notes or []}
    (out / "identify.json").write_text(json.dumps(payload, indent=2, default=float) + "\n")
    return out
