"""Benchmark of the HJ reach solver (one command; prints figures and ratios).

    python benchmarks/bench_reach.py                 # the two timed solves (+ the peer when available)
    python benchmarks/bench_reach.py --refinement [--plot docs/figures/reach_refinement.png]
                                                     # grid-refinement study vs the both-brake closed form
    python benchmarks/bench_reach.py --quick         # 41^3 instead of 61^3, no default-grid solve

Timed solves (WENO5 / TVD-RK3, local Lax-Friedrichs, CFL 0.75, T = 10 s, no
early stop): the modified FollowerStopper under the time-headway criterion
(profile 'paper') at 61^3, and the same at the shipped default grid. Each
prints wall time and grid-point updates per second (points x time steps /
wall). The kernels are compiled (or loaded from numba's cache) by a short
warm-up solve first; the compile/load time is printed separately.

The peer is hj_reachability 0.7.0 on JAX (CPU), run on the same problem by
benchmarks/hj_peer.py in another interpreter: set FS_REACH_PEER_PYTHON (or
--peer-python) to that interpreter (a venv with hj_reachability, jax and this
project); without it the peer is skipped. The benchmark
prints the speed ratio and, on the both-brake game at 61^3 / T = 4 s, both
solvers' errors against the closed form ("equal or better accuracy").
Our solve and the peer's are interleaved, so both see similar machine load;
the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.plots import save_figure  # noqa: E402
from offline_reach.closed_form import both_brake_value  # noqa: E402
from offline_reach.reach_config import GridSpec, ReachConfig, load_reach_config  # noqa: E402
from offline_reach.reach_solve import solve_config  # noqa: E402
from offline_reach.solver import SolveResult  # noqa: E402


def _load() -> str:
    try:
        return "load average %.2f %.2f %.2f on %d cores" % (*os.getloadavg(), os.cpu_count() or 0)
    except OSError:
        return "load average n/a"


def _with_n(cfg: ReachConfig, n: tuple[int, int, int], **changes: object) -> ReachConfig:
    return cfg.replace(grid=GridSpec(cfg.grid.lo, cfg.grid.hi, n), **changes)


def _errors(cfg: ReachConfig, axes: tuple, value: np.ndarray) -> tuple[float, float, float]:
    g, r, e = np.meshgrid(*axes, indexing="ij")
    ref = both_brake_value(cfg.ecu, g, r, e, cfg.horizon_s)
    err = value - ref
    return float(np.mean(np.abs(err))), float(np.mean((value > 0) != (ref > 0))), float(np.max(np.abs(err)))


def _peer_python(arg: str | None) -> Path | None:
    cand = arg or os.environ.get("FS_REACH_PEER_PYTHON")
    return Path(cand) if cand else None


def _run_peer(py: Path, config: str, n: tuple[int, int, int], horizon: float, out: str | None = None) -> dict | None:
    cmd = [str(py), str(ROOT / "benchmarks" / "hj_peer.py"), "--config", config, "--n", *map(str, n),
           "--horizon", str(horizon)]
    if out:
        cmd += ["--out", out]
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        print(f"  peer failed (rc {proc.returncode}): {proc.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _ours(cfg: ReachConfig) -> SolveResult:
    return solve_config(cfg, progress=False)


def timed(args: argparse.Namespace) -> None:
    peer = _peer_python(args.peer_python)
    n61 = (41, 41, 41) if args.quick else (61, 61, 61)
    paper = load_reach_config("paper").replace(horizon_s=10.0, conv_tol=None, scheme="weno5_rk3", cfl=0.75)
    print(f"fs-ecu offline_reach benchmark; {_load()}; NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    t0 = time.perf_counter()
    _ours(_with_n(paper, (9, 9, 9), horizon_s=0.05))
    print(f"numba kernels compiled/loaded in {time.perf_counter() - t0:.1f} s (first run on a fresh install compiles)")

    rows = []
    cfg = _with_n(paper, n61)
    res = _ours(cfg)
    rows.append(("paper headway %dx%dx%d" % n61, res))
    print(f"[ours] {rows[-1][0]}: {res.wall_s:7.2f} s, {res.steps} steps, "
          f"{res.point_updates_per_s / 1e6:6.2f} M point-updates/s  ({_load()})")
    peer_res = None
    if peer is not None:
        peer_res = _run_peer(peer, "paper", n61, 10.0)
        if peer_res:
            ups = res.value.size * res.steps / peer_res["wall_s"]  # same CFL and dt -> same step count
            print(f"[peer] {peer_res['peer']}: {peer_res['wall_s']:7.2f} s (+{peer_res['compile_s']:.1f} s JIT), "
                  f"{ups / 1e6:6.2f} M point-updates/s  ({_load()})")
            print(f"       speed ratio peer/ours = {peer_res['wall_s'] / res.wall_s:.2f}x")
    else:
        print("[peer] hj_reachability interpreter not found (set FS_REACH_PEER_PYTHON); no ratio")

    if not args.quick:
        dflt = paper
        res_d = _ours(dflt)
        n = dflt.grid.n
        print(f"[ours] paper headway default grid {n[0]}x{n[1]}x{n[2]}: {res_d.wall_s:7.2f} s, {res_d.steps} steps, "
              f"{res_d.point_updates_per_s / 1e6:6.2f} M point-updates/s  ({_load()})")
        if peer is not None and not args.no_peer_default:
            p = _run_peer(peer, "paper", n, 10.0)
            if p:
                print(f"[peer] default grid: {p['wall_s']:7.2f} s (+{p['compile_s']:.1f} s JIT); "
                      f"ratio peer/ours = {p['wall_s'] / res_d.wall_s:.2f}x")

    # accuracy at equal grid: both-brake game, closed form
    bb = _with_n(load_reach_config("both_brake"), n61)
    res_b = _ours(bb)
    m, w, mx = _errors(bb, res_b.axes, res_b.value)
    print(f"[ours] both-brake {n61[0]}^3 T=4: mean|err| {m:.4f} m, wrong sign {100 * w:.3f}%, max|err| {mx:.3f} m, "
          f"{res_b.wall_s:.2f} s")
    if peer is not None:
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "peer.npz")
            p = _run_peer(peer, "both_brake", n61, bb.horizon_s, out)
            if p:
                m2, w2, mx2 = _errors(bb, res_b.axes, np.load(out)["value"])
                print(f"[peer] both-brake {n61[0]}^3 T=4: mean|err| {m2:.4f} m, wrong sign {100 * w2:.3f}%, "
                      f"max|err| {mx2:.3f} m, {p['wall_s']:.2f} s; ratio peer/ours = {p['wall_s'] / res_b.wall_s:.2f}x")


def refinement(args: argparse.Namespace) -> None:
    print(f"grid refinement, both-brake game vs closed form, T = 4 s; {_load()}")
    print("| grid | scheme | mean abs error (m) | max abs error (m) | wrong sign | steps | wall (s) |")
    print("|---|---|---|---|---|---|---|")
    base = load_reach_config("both_brake")
    schemes = ["weno5_rk3"] if args.weno_only else ["weno5_rk3", "upwind1_euler"]
    rows: dict[str, list[tuple[int, float, float]]] = {}
    for scheme in schemes:
        for n in args.sizes:
            cfg = _with_n(base, (n, n, n), scheme=scheme)
            res = _ours(cfg)
            m, w, mx = _errors(cfg, res.axes, res.value)
            rows.setdefault(scheme, []).append((n, m, w))
            print(f"| {n}^3 | {scheme} | {m:.4f} | {mx:.3f} | {100 * w:.3f}% | {res.steps} | {res.wall_s:.1f} |",
                  flush=True)
    if args.plot:
        _plot_refinement(rows, args.plot)


def _plot_refinement(rows: dict[str, list[tuple[int, float, float]]], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    for scheme, pts in rows.items():
        n = np.array([p[0] for p in pts])
        ax1.loglog(n, [p[1] for p in pts], "o-", label=scheme)
        ax2.loglog(n, [100 * p[2] for p in pts], "o-", label=scheme)
    ax1.axhline(0.05, color="k", ls="--", lw=0.8, label="target 0.05 m (61^3)")
    ax2.axhline(0.2, color="k", ls="--", lw=0.8, label="target 0.2 % (61^3)")
    ax1.set(xlabel="grid points per axis", ylabel="mean |V - V_exact| (m)", title="both-brake game, T = 4 s")
    ax2.set(xlabel="grid points per axis", ylabel="wrong sign (% of grid points)", title="sign errors")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description="HJ reach solver benchmark")
    ap.add_argument("--refinement", action="store_true", help="run the grid-refinement study instead")
    ap.add_argument("--sizes", type=int, nargs="+", default=[31, 41, 61, 81])
    ap.add_argument("--weno-only", action="store_true")
    ap.add_argument("--plot", default=None, help="with --refinement: write the error-vs-grid figure (PNG) here")
    ap.add_argument("--quick", action="store_true", help="41^3, skip the default-grid solve")
    ap.add_argument("--peer-python", default=None, help="interpreter with hj_reachability (or FS_REACH_PEER_PYTHON)")
    ap.add_argument("--no-peer-default", action="store_true", help="skip the peer at the default grid")
    args = ap.parse_args()
    if args.refinement:
        refinement(args)
    else:
        timed(args)


if __name__ == "__main__":
    main()
