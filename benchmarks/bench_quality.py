"""The low-speed limit cycle, measured: a sweep of the HIL loop over tau, command rate and limiter.

    python benchmarks/bench_quality.py                 # -> bench_out/quality/ (table + figures)
    python benchmarks/bench_quality.py --write-docs    # also copies the figures to docs/figures/

Each point replays the built-in stop_and_go drive (a traffic wave down to standstill) against
the modified FollowerStopper alone (no table: the guard must not mask the loop) in lockstep, and
reads the ego trace at the plant's 100 Hz: the share of the acceleration power in 1-5 Hz (the
limit-cycle detector of hil.quality), its dominant frequency, and the RMS jerk per speed band on
the 10 Hz recording grid. A second figure shows the low-speed excerpt before (tau = 0.1 s) and
after (tau = 1.0 s, the velocity loop of the shipped profiles).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.model.config import load_config  # noqa: E402
from fs_ecu.plots import save_figure  # noqa: E402
from hil.harness import EcuSetup, ReplayOptions, run_replay  # noqa: E402
from hil.quality import band_power_share, jerk_by_speed_band  # noqa: E402
from hil.synthetic import builtin_drive  # noqa: E402

TAUS = (0.1, 0.2, 0.3, 0.5, 0.8, 1.0)
RATES = (20.0, 50.0, 100.0)
LIMITERS = {"limiter on (2 m/s^2, 5 m/s^3 rises)": None, "limiter off": (20.0, 1000.0)}


def _config(tau: float, rate: float, limiter: tuple[float, float] | None):
    base = load_config("paper")
    ecu = replace(base.ecu, cmd_rate_hz=rate)
    if limiter is not None:
        ecu = replace(ecu, max_accel=limiter[0], max_jerk=limiter[1])
    return replace(base, vehicle=replace(base.vehicle, tau=tau), ecu=ecu)


def _dominant_hz(t: np.ndarray, v: np.ndarray) -> float:
    dt = float(t[1] - t[0])
    a = np.diff(v) / dt
    a = a - a.mean()
    f = np.fft.rfftfreq(a.size, d=dt)
    p = np.abs(np.fft.rfft(a)) ** 2
    m = f >= 0.2
    return float(f[m][np.argmax(p[m])])


def point(drive, tau: float, rate: float, limiter) -> dict:
    res = run_replay(drive, EcuSetup(_config(tau, rate, limiter), None, True, "no table"), ReplayOptions())
    t, v = res.trace["t"], res.trace["v"]
    grid = drive.t[(drive.t >= t[0]) & (drive.t <= t[-1])]
    bands = jerk_by_speed_band(grid, np.interp(grid, t, v))
    return {"tau": tau, "rate": rate, "share": band_power_share(t, v), "f_hz": _dominant_hz(t, v),
            "jerk_0_5": bands["0-5"], "trace": (t, v, res.trace["v_cmd"], res.trace["gap"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_out/quality", help="output folder (default bench_out/quality)")
    ap.add_argument("--write-docs", action="store_true", help="also copy the figures to docs/figures/")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    drive = builtin_drive("stop_and_go")
    t0 = time.monotonic()
    results: dict[str, list[dict]] = {}
    print(f"{'limiter':38s} {'tau s':>6s} {'rate Hz':>7s} {'1-5 Hz share':>12s} {'peak Hz':>7s} {'jerk 0-5 m/s':>12s}")
    for name, lim in LIMITERS.items():
        results[name] = []
        for tau in TAUS:
            for rate in RATES:
                p = point(drive, tau, rate, lim)
                results[name].append(p)
                print(f"{name:38s} {tau:6.1f} {rate:7.0f} {p['share']:12.3f} {p['f_hz']:7.2f} {p['jerk_0_5']:12.2f}",
                      flush=True)
    lines = [f"stop_and_go, modified FollowerStopper alone, lockstep; {time.monotonic() - t0:.0f} s"]
    for name, pts in results.items():
        for p in pts:
            lines.append(f"{name}\ttau={p['tau']}\trate={p['rate']:g}\tshare_1_5hz={p['share']:.4f}\t"
                         f"peak_hz={p['f_hz']:.2f}\tjerk_0_5={p['jerk_0_5']}")
    (out / "quality_sweep.tsv").write_text("\n".join(lines) + "\n", encoding="utf-8")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(LIMITERS), figsize=(11, 7), sharey=True, sharex=True)
    rows = (("share", "share of accel power in 1-5 Hz", 1.0, "{:.2f}"),
            ("jerk_0_5", "RMS jerk at 0-5 m/s (m/s^3, 10 Hz)", 20.0, "{:.1f}"))
    for r, (key, label, vmax, fmt) in enumerate(rows):
        for c, (name, pts) in enumerate(results.items()):
            ax = axes[r, c]
            grid = np.array([[next(p[key] for p in pts if p["tau"] == tau and p["rate"] == rt) for rt in RATES]
                             for tau in TAUS], dtype=float)
            im = ax.imshow(grid, vmin=0, vmax=vmax, cmap="magma_r", aspect="auto", origin="lower")
            for i in range(len(TAUS)):
                for j in range(len(RATES)):
                    ax.text(j, i, fmt.format(grid[i, j]), ha="center", va="center",
                            color="white" if grid[i, j] > 0.5 * vmax else "black", fontsize=8)
            ax.set_xticks(range(len(RATES)), [f"{x:g}" for x in RATES])
            ax.set_yticks(range(len(TAUS)), [f"{x:g}" for x in TAUS])
            if r == 0:
                ax.set_title(name, fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel("command rate (Hz)")
            if c == 0:
                ax.set_ylabel("tau (s)")
        fig.colorbar(im, ax=list(axes[r]), label=label)
    fig.suptitle("stop_and_go: the chatter goes with the lag tau, not with the command rate;\n"
                 "the rise limiter turns it into a 1.2-1.4 Hz sawtooth, without it the command chatters at 10-20 Hz")
    sweep_png = save_figure(fig, out / "hil_limit_cycle_sweep.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, tau in zip(axes, (0.1, 1.0)):
        p = next(p for p in results[next(iter(LIMITERS))] if p["tau"] == tau and p["rate"] == 20.0)
        t, v, v_cmd, gap = p["trace"]
        m = (t >= 40.0) & (t <= 62.0)
        ax.plot(t[m], v[m], label="ego speed")
        ax.step(t[m], v_cmd[m], where="post", alpha=0.6, label="SPEED_CMD")
        ax.set_ylabel("m/s")
        ax.set_title(f"tau = {tau:g} s, 20 Hz: 1-5 Hz share {p['share']:.2f}, jerk at 0-5 m/s {p['jerk_0_5']:.2f} m/s^3",
                     fontsize=9)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("stop_and_go, low-speed excerpt: before (top) and after (bottom)")
    excerpt_png = save_figure(fig, out / "hil_limit_cycle_before_after.png")
    print(f"wrote {out / 'quality_sweep.tsv'}, {sweep_png}, {excerpt_png}")
    if a.write_docs:
        for png in (sweep_png, excerpt_png):
            shutil.copy(png, ROOT / "docs" / "figures" / png.name)
        print("copied the figures to docs/figures/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
