"""Benchmark of the HJ reach solver (one command; prints figures and ratios).

    python benchmarks/bench_reach.py                 # the two timed solves (+ the peer when available)
    python benchmarks/bench_reach.py --refinement [--plot docs/figures/reach_refinement.png]
                                                     # grid-refinement study vs the both-brake closed form
    python benchmarks/bench_reach.py --quick         # 41^3 instead of 61^3, no default-grid solve, coarse 4-D
    python benchmarks/bench_reach.py --build-4d [--quick] [--out DIR] [--write-docs]
                                                     # the whole 4-D build (solve + tighten + verify); its
                                                     # figures to DIR as JSON, the docs' table from them
                                                     # (--write-docs alone: from the records in DIR)
    python benchmarks/bench_reach.py --only-4d [--quick]
                                                     # just the 4-D solve (paper_lagged: the actuator model)
    python benchmarks/bench_reach.py --build [--out bench_out/build] [--before-frac 0.05 | --before-full]
                                                     # fs-reach build paper (solve + tighten + verify) at the
                                                     # shipped grid: compiled simulator vs the numpy one

Build mode: runs the whole build with the compiled simulator (the table goes to
--out, never over a tracked file, then is re-verified from disk) and the same
pipeline's simulations with the numpy reference: every simulation stage
(node screen, node check, sampled round, verification) on a --before-frac share
of its states (cost is linear in the states, so the time is scaled up and
labelled 'extrapolated'), or all of it with --before-full (about 10 min on an
idle 2-core machine). Wall and CPU time (all threads) per step, and the ratios.

Timed solves (WENO5 / TVD-RK3, local Lax-Friedrichs, CFL 0.75, T = 10 s, no
early stop): the modified FollowerStopper under the time-headway criterion
(profile 'paper') at 61^3, and the same at the shipped default grid; then the
4-D actuator model (reach config 'paper_lagged': the ego's actual acceleration
a state behind a lag tau_a in [0.2, 0.6] s and a dead time <= 0.1 s) at its
shipped grid (with --quick at 31x21x21x11). Each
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
import datetime
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.plots import save_figure  # noqa: E402
from offline_reach.solver.closed_form import both_brake_value  # noqa: E402
from offline_reach.tables.config import GridSpec, ReachConfig, load_reach_config  # noqa: E402
from offline_reach.tables.solve import solve_config, to_table  # noqa: E402
from offline_reach.solver.solve import SolveResult  # noqa: E402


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


def four_d(args: argparse.Namespace) -> None:
    """The 4-D solve: paper_lagged at its shipped grid (coarse with --quick), T = 10 s, no early stop."""
    lagged = load_reach_config("paper_lagged").replace(horizon_s=10.0, conv_tol=None)
    if args.quick:
        lagged = _with_n(lagged, (31, 21, 21, 11))
    t0 = time.perf_counter()
    _ours(_with_n(lagged, (9, 9, 9, 7), horizon_s=0.05))
    print(f"4-D kernels compiled/loaded in {time.perf_counter() - t0:.1f} s")
    res = _ours(lagged)
    n = lagged.grid.n
    act = lagged.actuator_interval
    print(f"[ours] paper_lagged 4-D {'x'.join(map(str, n))} (tau_a in [{act.tau_lo:g}, {act.tau_hi:g}] s, dead time "
          f"<= {act.dead_time_max:g} s): {res.wall_s:7.2f} s, {res.steps} steps (dt {res.dt * 1e3:.2f} ms), "
          f"{res.point_updates_per_s / 1e6:6.2f} M point-updates/s, safe share {float(np.mean(res.value > 0)):.3f}  "
          f"({_load()})")
    with tempfile.TemporaryDirectory() as tmp:
        size = to_table(lagged, res).save(Path(tmp) / "paper_lagged.npz").stat().st_size
    print(f"       its table: {res.value.size:,} values, {size / 1e6:.2f} MB as .npz (float32, compressed)")
    if _peer_python(args.peer_python) is not None:
        print("[peer] here the peer runs the 3-D problems; the 4-D one: benchmarks/bench_reach_peer4d.py")


BEGIN_4D, END_4D = "<!-- bench_reach_4d:begin -->", "<!-- bench_reach_4d:end -->"
DOC_4D = ROOT / "docs" / "offline_reach_solver.md"


class _LoadSampler:
    """The 1-minute load average every 10 s while a build runs (the machine is shared: its range goes in the row)."""

    def __init__(self) -> None:
        self.samples = [os.getloadavg()[0]]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(10.0):
            self.samples.append(os.getloadavg()[0])

    def stop(self) -> tuple[float, float]:
        self._stop.set()
        self._thread.join()
        self.samples.append(os.getloadavg()[0])
        return min(self.samples), max(self.samples)


def build_4d(args: argparse.Namespace) -> None:
    """fs-reach build paper_lagged (solve + tighten + far edges + verify, 100,000 samples), the 4-D table
    to --out; at the shipped grid, or 31x21x21x11 with --quick. Prints each step's wall and CPU time and
    writes the figures to --out as JSON (--write-docs: the docs' 4-D build table from every such record there)."""
    from offline_reach.tables.build import BuildSettings, build_table
    lagged = load_reach_config("paper_lagged")
    if args.quick:
        lagged = _with_n(lagged, (31, 21, 21, 11))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grid = "x".join(map(str, lagged.grid.n))
    path = out / f"paper_lagged_{grid}.npz"
    print(f"4-D build: paper_lagged {grid} -> {path}  ({_load()})")
    load = _LoadSampler()
    w0, c0 = time.perf_counter(), time.process_time()
    res = build_table(lagged, path, BuildSettings(certify=False), quiet=True, say=print)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    load_lo, load_hi = load.stop()
    steps = ", ".join(f"{k} {v:.1f} s" for k, v in res.steps_wall_s.items())
    ver = res.verification or {}
    print(f"[ours] 4-D build {grid}: {wall:.1f} s wall, {cpu:.1f} CPU-s ({steps}); "
          f"verification {'PASS' if res.passed else 'FAIL'} (excess {ver.get('excess_max', float('nan')):+.3f} m, "
          f"{ver.get('n_false_safe', '?')} false-safe, {len(ver.get('adversaries', []))} lead x lag plays); "
          f"written={res.written}  ({_load()})")
    snd = res.table.meta.get("soundness", {})
    record = {
        "grid": grid, "points": int(res.table.value.size), "date": datetime.date.today().isoformat(),
        "cores": os.cpu_count(), "load_min": round(load_lo, 1), "load_max": round(load_hi, 1),
        "steps_wall_s": {k: round(v, 1) for k, v in res.steps_wall_s.items()},
        "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "passed": res.passed,
        "excess_max_m": ver.get("excess_max"), "false_safe": ver.get("n_false_safe"),
        "samples": ver.get("n_samples"), "conservatism": ver.get("conservatism"),
        "screen_dt_s": snd.get("settings", {}).get("screen_dt"), "screen_bound_m": snd.get("screen_bound_used_m"),
        "nodes_lowered": snd.get("nodes_lowered"), "hj_safe_nodes_made_unsafe": snd.get("hj_safe_nodes_made_unsafe"),
        "safe_share_hj": snd.get("safe_share_hj"), "safe_share_table": float(np.mean(res.table.value > 0)),
        "size_mb": round(path.stat().st_size / 1e6, 2) if res.written else None,
    }
    (out / f"paper_lagged_{grid}.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    if args.write_docs:
        write_4d_docs(out)


def _row_4d(r: dict, shipped: str) -> str:
    st = r["steps_wall_s"]
    grid = f"**{r['grid']} (shipped grid)**" if r["grid"] == shipped else f"{r['grid']} (`--quick`)"
    ver = (f"{'PASS' if r['passed'] else 'FAIL'}: excess {r['excess_max_m']:+.3f} m, {r['false_safe']} false-safe "
           f"of {r['samples']:,}, conservatism {100 * r['conservatism']:.1f} %")
    return (f"| {grid} | {r['load_min']:.1f}-{r['load_max']:.1f} | {st.get('solve', 0):.1f} s | "
            f"{st.get('tighten', 0):.1f} s | {st.get('verify', 0):.1f} s | **{r['wall_s']:.1f} s** ({r['cpu_s']:.0f} CPU-s) | "
            f"{r['screen_dt_s']:g} s / {r['screen_bound_m']:.2f} m | {r['nodes_lowered']:,} of {r['points']:,} | "
            f"{r['hj_safe_nodes_made_unsafe']:,} | {100 * r['safe_share_hj']:.1f} % -> **{100 * r['safe_share_table']:.1f} %** | "
            f"{ver} |")


def write_4d_docs(out: Path) -> None:
    """Replace the 4-D build table between the bench_reach_4d markers of docs/offline_reach_solver.md with
    the records in `out` (one row per grid, smallest first)."""
    records = sorted((json.loads(p.read_text(encoding="utf-8")) for p in out.glob("paper_lagged_*.json")),
                     key=lambda r: r["points"])
    text = DOC_4D.read_text(encoding="utf-8")
    a, b = text.find(BEGIN_4D), text.find(END_4D)
    if a < 0 or b < a or not records:
        print(f"warning: {DOC_4D.name} has no {BEGIN_4D} ... {END_4D} markers or {out} no records; not changed")
        return
    head = ("| grid | load | solve | tighten | verify | **build, wall** | node screen: step / bound | nodes lowered | "
            "HJ-safe nodes made unsafe | safe share (nodes): HJ -> table | verification (100,000 + 10,000 samples) |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    dates = sorted({r["date"] for r in records})
    shipped = "x".join(map(str, load_reach_config("paper_lagged").grid.n))
    block = (f"{BEGIN_4D}\n`python benchmarks/bench_reach.py --build-4d [--quick] --write-docs` ({', '.join(dates)}, "
             f"{records[-1]['cores']} shared cores, the load average's range during each build in its row):\n\n"
             f"{head}\n" + "\n".join(_row_4d(r, shipped) for r in records) + f"\n{END_4D}")
    DOC_4D.write_text(text[:a] + block + text[b + len(END_4D):], encoding="utf-8")
    print(f"wrote {DOC_4D.relative_to(ROOT)}")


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
    four_d(args)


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


def _stage_work(cfg: ReachConfig, table, verify_samples: int) -> list[tuple[str, tuple, float, list]]:
    """(stage, states, dt, adversaries) of the build's simulations, as tighten_table and verify_table run them."""
    from offline_reach.sim.simulate import ClosedLoop
    from offline_reach.tables.tighten import TightenSettings, tightening_adversaries
    from offline_reach.tables.verify import sample_beyond_edges, sample_states
    s = TightenSettings()
    loop = ClosedLoop.from_meta(table.meta)
    advs = tightening_adversaries(loop, cfg.horizon_s, table)
    G, R, E = (x.ravel() for x in np.meshgrid(table.gap, table.rel_speed, table.ego_speed, indexing="ij"))
    rng = np.random.default_rng(0)
    pick = rng.choice(G.size, size=min(s.check_nodes, G.size), replace=False)
    g, r, e, _ = sample_states(table, s.samples_per_round, rng, s.boundary_frac)
    vg, vr, ve, _ = sample_states(table, verify_samples, rng)
    bg, br, be = sample_beyond_edges(table, verify_samples // 10, rng)
    return [("tighten: node screen", (G, R, E), s.screen_dt, advs),
            ("tighten: node check", (G[pick], R[pick], E[pick]), s.dt, advs),
            ("tighten: sampled round", (g, r, e), s.dt, advs),
            ("verify", (np.concatenate([vg, bg]), np.concatenate([vr, br]), np.concatenate([ve, be])), 0.01, advs)]


def build_bench(args: argparse.Namespace) -> None:
    from offline_reach.tables.build import build_table
    from offline_reach.sim.simulate import ClosedLoop, simulate_min_target
    from offline_reach.tables.verify import verify_table
    from fs_ecu.model.table import SafetyTable

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_reach_config("paper")
    print(f"fs-reach build benchmark, paper at {cfg.grid.n}; {_load()}; "
          f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    t0 = time.perf_counter()
    _ours(_with_n(cfg, (9, 9, 9), horizon_s=0.05))
    print(f"numba kernels compiled/loaded in {time.perf_counter() - t0:.1f} s")
    c0, w0 = time.process_time(), time.perf_counter()
    res = build_table(cfg, out / "paper.npz", quiet=True, save_hj=out / "paper_hj.npz")
    cpu_after, wall_after = time.process_time() - c0, time.perf_counter() - w0
    steps = res.steps_wall_s
    print(f"[after ] build (compiled simulator): wall {wall_after:6.1f} s, cpu {cpu_after:6.1f} s; steps "
          + ", ".join(f"{k} {v:.1f} s" for k, v in steps.items()) + f"; passed={res.passed}  ({_load()})")
    c0, w0 = time.process_time(), time.perf_counter()
    rep = verify_table(SafetyTable.load(out / "paper.npz"))
    print(f"[after ] fs-reach verify of the written table: wall {time.perf_counter() - w0:.1f} s, cpu "
          f"{time.process_time() - c0:.1f} s; excess max {rep.excess_max:.3f} m, {rep.n_false_safe} false-safe, "
          f"passed={rep.passed}")
    raw = SafetyTable.load(out / "paper_hj.npz")
    loop = ClosedLoop.from_meta(raw.meta)
    frac = 1.0 if args.before_full else args.before_frac
    before: dict[str, float] = {"solve": steps["solve"]}      # the solver is unchanged: the same step
    cpu_before = 0.0
    for stage, states, dt, advs in _stage_work(cfg, raw, 100_000):
        n = max(1, int(round(states[0].size * frac)))
        c0, w0 = time.process_time(), time.perf_counter()
        simulate_min_target(loop, *(x[:n] for x in states), advs, cfg.horizon_s, dt=dt, chunk=2000,
                            engine="numpy")
        scale = states[0].size / n
        before[stage] = (time.perf_counter() - w0) * scale
        cpu_before += (time.process_time() - c0) * scale
        c0, w0 = time.process_time(), time.perf_counter()
        simulate_min_target(loop, *(x[:n] for x in states), advs, cfg.horizon_s, dt=dt)
        print(f"  {stage:24s} {states[0].size:7d} states x {len(advs)} adversaries, dt {dt:g}: numpy "
              f"{before[stage]:7.1f} s{' (extrapolated)' if frac < 1 else ''}; compiled on the same {n} states "
              f"{(time.perf_counter() - w0) * scale:6.1f} s (scaled)")
    wall_before = sum(before.values())
    tag = "extrapolated from a %.0f%% share of each stage" % (100 * frac) if frac < 1 else "measured"
    print(f"[before] build (numpy simulator, {tag}): wall {wall_before:6.1f} s, cpu {cpu_before + steps['solve']:6.1f} s"
          f" (solve counted as in the after run)")
    print(f"ratio before/after: wall {wall_before / wall_after:.1f}x, cpu "
          f"{(cpu_before + steps['solve']) / cpu_after:.1f}x (on a shared machine the cpu ratio is the one to trust);"
          f" verify step wall {before['verify'] / steps['verify']:.1f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description="HJ reach solver benchmark")
    ap.add_argument("--refinement", action="store_true", help="run the grid-refinement study instead")
    ap.add_argument("--sizes", type=int, nargs="+", default=[31, 41, 61, 81])
    ap.add_argument("--weno-only", action="store_true")
    ap.add_argument("--plot", default=None, help="with --refinement: write the error-vs-grid figure (PNG) here")
    ap.add_argument("--quick", action="store_true", help="41^3, skip the default-grid solve, 4-D at 31x21x21x11")
    ap.add_argument("--only-4d", action="store_true", help="only the 4-D solve (paper_lagged)")
    ap.add_argument("--peer-python", default=None, help="interpreter with hj_reachability (or FS_REACH_PEER_PYTHON)")
    ap.add_argument("--no-peer-default", action="store_true", help="skip the peer at the default grid")
    ap.add_argument("--build", action="store_true", help="time fs-reach build paper: compiled vs numpy simulator")
    ap.add_argument("--build-4d", action="store_true",
                    help="time fs-reach build paper_lagged (4-D: solve + tighten + verify; --quick: 31x21x21x11)")
    ap.add_argument("--out", default="bench_out/build", help="with --build/--build-4d: folder for the built tables")
    ap.add_argument("--write-docs", action="store_true",
                    help="rewrite docs/offline_reach_solver.md's 4-D build table from the records in --out "
                         "(after --build-4d, or alone: from the records already there)")
    ap.add_argument("--before-frac", type=float, default=0.05,
                    help="with --build: share of each stage's states the numpy run simulates (scaled up)")
    ap.add_argument("--before-full", action="store_true", help="with --build: the whole numpy run (~10 min)")
    args = ap.parse_args()
    if args.build:
        build_bench(args)
    elif args.build_4d:
        build_4d(args)
    elif args.write_docs:
        write_4d_docs(Path(args.out))
    elif args.refinement:
        refinement(args)
    elif args.only_4d:
        four_d(args)
    else:
        timed(args)


if __name__ == "__main__":
    main()
