"""The 4-D solve against hj_reachability 0.7.0 on the same 4-D problem and grid.

    python benchmarks/bench_reach_peer4d.py --peer-python PEER_VENV/bin/python [--shipped] [--horizon 10]
                                            [--repeat 1] [--out bench_out/peer4d]

Our solve is offline_reach.tables.solve_config on the reach config 'paper_lagged' (the
4-D actuator model: gap, rel_speed, ego_speed, ego_accel; WENO5 / TVD-RK3, local
Lax-Friedrichs, CFL 0.75), at 31x21x21x11 (the --quick grid of bench_reach.py) and,
with --shipped, also at the shipped 61x41x41x11. The early stop is off (conv_tol None)
so both solvers integrate the same horizon (--horizon, default the config's). The peer
is benchmarks/hj_peer.py in the interpreter named by --peer-python or
FS_REACH_PEER_PYTHON (a venv with hj_reachability 0.7.0, jax and this project's
runtime deps): hj_reachability's 'very_high' (WENO5 + TVD-RK3), local-local LF,
extrapolating boundaries, the same CFL, its dynamics looking up the very same
per-point arrays (offline_reach.solver.dynamics.actuator_dynamics, the accel
axis' rate bounds included). Each grid: a short warm-up of ours (numba compile or
cache load), then for every repeat our solve and the peer's, one after the other,
so both see similar machine load. JIT compile (peer) and numba compile/load (ours)
are excluded from the wall times; CPU seconds (all threads) are printed too, the
peer's for its whole process. Prints wall times, point-updates/s, the ratio
peer/ours, and max / mean |V_ours - V_peer| with the share of points whose sign
differs; writes the figures as JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from offline_reach.tables.config import GridSpec, ReachConfig, load_reach_config  # noqa: E402
from offline_reach.tables.solve import solve_config  # noqa: E402

QUICK = (31, 21, 21, 11)
CONFIG = "paper_lagged"


def _load() -> str:
    try:
        return "load average %.2f %.2f %.2f on %d cores" % (*os.getloadavg(), os.cpu_count() or 0)
    except OSError:
        return "load average n/a"


def _with_n(cfg: ReachConfig, n: tuple[int, ...], **changes: object) -> ReachConfig:
    return cfg.replace(grid=GridSpec(cfg.grid.lo, cfg.grid.hi, n), **changes)


def _peer(py: Path, n: tuple[int, ...], horizon: float, cfl: float, out: Path) -> dict:
    cmd = [str(py), str(ROOT / "benchmarks" / "hj_peer.py"), "--config", CONFIG, "--n", *map(str, n),
           "--horizon", str(horizon), "--cfl", str(cfl), "--out", str(out)]
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no stderr)"]
        raise SystemExit(f"bench_reach_peer4d: the peer failed (rc {proc.returncode}): {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _child_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def run_grid(py: Path, base: ReachConfig, n: tuple[int, ...], repeat: int) -> dict:
    cfg = _with_n(base, n)
    t0 = time.perf_counter()
    solve_config(_with_n(base, (9, 9, 9, 7), horizon_s=0.05), progress=False)
    print(f"  our 4-D kernels compiled/loaded in {time.perf_counter() - t0:.1f} s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeat):
            load0 = _load()
            cpu0 = time.process_time()
            ours = solve_config(cfg, progress=False)
            ours_cpu = time.process_time() - cpu0
            peer_out = Path(tmp) / f"peer_{r}.npz"
            child0 = _child_cpu()
            peer = _peer(py, n, cfg.horizon_s, cfg.cfl, peer_out)
            peer_cpu = _child_cpu() - child0   # the whole subprocess: imports, setup and JIT included
            v_peer = np.load(peer_out)["value"]
            diff = np.abs(ours.value - v_peer)
            row = {
                "grid": list(n), "points": int(ours.value.size), "horizon_s": cfg.horizon_s,
                "steps": ours.steps, "dt_s": ours.dt, "t_reached": ours.t_reached,
                "ours_wall_s": ours.wall_s, "ours_updates_per_s": ours.point_updates_per_s,
                "ours_cpu_s": ours_cpu, "peer_process_cpu_s": peer_cpu,
                "peer_wall_s": peer["wall_s"], "peer_compile_s": peer["compile_s"],
                "peer_updates_per_s": ours.value.size * ours.steps / peer["wall_s"],
                "ratio_peer_over_ours": peer["wall_s"] / ours.wall_s,
                "max_abs_diff_m": float(diff.max()), "mean_abs_diff_m": float(diff.mean()),
                "sign_differs_share": float(np.mean((ours.value > 0) != (v_peer > 0))),
                "safe_share_ours": float(np.mean(ours.value > 0)), "peer": peer["peer"],
                "load_before": load0, "load_after": _load(),
            }
            rows.append(row)
            print(f"  [{r + 1}/{repeat}] {'x'.join(map(str, n))}, T = {cfg.horizon_s:g} s, {ours.steps} steps "
                  f"(dt {ours.dt * 1e3:.2f} ms; the peer's steps are the same CFL's)")
            print(f"    ours: {ours.wall_s:8.2f} s, {ours.point_updates_per_s / 1e6:6.2f} M point-updates/s, "
                  f"{ours_cpu:.1f} CPU-s (all threads)")
            print(f"    peer: {peer['wall_s']:8.2f} s (+{peer['compile_s']:.1f} s JIT), "
                  f"{row['peer_updates_per_s'] / 1e6:6.2f} M point-updates/s, {peer_cpu:.1f} CPU-s for its "
                  f"whole process (setup and JIT included)  ({peer['peer']})")
            print(f"    ratio peer/ours: {row['ratio_peer_over_ours']:.2f}x;  |V_ours - V_peer| max "
                  f"{row['max_abs_diff_m']:.4f} m, mean {row['mean_abs_diff_m']:.5f} m, sign differs at "
                  f"{row['sign_differs_share'] * 100:.3f} % of the points")
            print(f"    ({row['load_before']} -> {row['load_after']})")
    return {"grid": list(n), "runs": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-python", default=None, help="interpreter with hj_reachability (or FS_REACH_PEER_PYTHON)")
    ap.add_argument("--shipped", action="store_true", help="also the shipped grid 61x41x41x11 (the peer takes long)")
    ap.add_argument("--horizon", type=float, default=None, help="T in s for both solvers (default: the config's)")
    ap.add_argument("--repeat", type=int, default=1, help="interleaved pairs per grid")
    ap.add_argument("--out", default="bench_out/peer4d", help="folder for the figures (JSON)")
    args = ap.parse_args()
    cand = args.peer_python or os.environ.get("FS_REACH_PEER_PYTHON")
    if not cand:
        print("bench_reach_peer4d: no peer interpreter: give --peer-python or set FS_REACH_PEER_PYTHON", file=sys.stderr)
        raise SystemExit(2)
    py = Path(cand)
    if not py.is_file():
        print(f"bench_reach_peer4d: --peer-python {py}: no such file", file=sys.stderr)
        raise SystemExit(2)
    if args.repeat < 1 or (args.horizon is not None and not args.horizon > 0):
        print("bench_reach_peer4d: --repeat must be >= 1 and --horizon > 0", file=sys.stderr)
        raise SystemExit(2)
    base = load_reach_config(CONFIG).replace(conv_tol=None)
    if args.horizon is not None:
        base = base.replace(horizon_s=args.horizon)
    act = base.actuator_interval
    print(f"4-D: {CONFIG} (tau_a in [{act.tau_lo:g}, {act.tau_hi:g}] s, dead time <= {act.dead_time_max:g} s), "
          f"{base.scheme}, {base.dissipation} LF, CFL {base.cfl:g}, T = {base.horizon_s:g} s, no early stop  "
          f"({_load()})")
    grids = [QUICK] + ([tuple(base.grid.n)] if args.shipped else [])
    results = [run_grid(py, base, n, args.repeat) for n in grids]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench_reach_peer4d.json"
    path.write_text(json.dumps({"config": CONFIG, "horizon_s": base.horizon_s, "results": results}, indent=1))
    print(f"figures -> {path}")


if __name__ == "__main__":
    main()
