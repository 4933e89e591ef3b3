"""Benchmark of the certificate behind the actuator (4-D tables): time, coverage, the closed-loop check,
its power, and the critical lag on the real drives (one command).

    python benchmarks/bench_certify_lagged.py                          # the shipped 4-D tables, 10^5 x 60 s
    python benchmarks/bench_certify_lagged.py --tables T.npz --runs 20000
    python benchmarks/bench_certify_lagged.py --write-docs              # + the block in docs/certify.md
                                                                        #   and docs/critical_lag.png
    python benchmarks/bench_certify_lagged.py --hj-sets [--write-docs]  # only W against both HJ sets (seconds)

Per table: certify (warm: the second call), W's share of the 4-D HJ safe set (ego >= 1 m/s), the
share of the real drives' states the entry rule certifies; the guarded lagged loop from warm states
in W (lag plays over the interval: each end, slow-to-brake-quick-to-pull, a random end every
period; the dead time at its bound; bang-bang leads; ages and noise at their bounds), with the
acceleration measured exactly and unknown; and the same loop with the car slower than the interval
(tau_a = 1.0 and 1.5 s). Then `fs-reach critical-lag` for paper, original_headway and
toyota_rav4_tss2 (criterion h 0.2 / 0.4 / 0.8 s; dead time 0.1 s and 0). Writes to --out.

`--hj-sets`: W against the HJ safe set of each policy the guard runs, from the solver's own tables:
the FollowerStopper's (the table certified) and the fallback's (its shipped 4-D table of the same
loop and actuator), and their union, the states from which the guarded loop keeps l >= 0 by one
policy or the other.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.model.config import load_config  # noqa: E402
from fs_ecu.model.table import SafetyTable, resolve_table  # noqa: E402
from offline_reach.sweep.critical_lag import drive_states, sweep, write_report  # noqa: E402
from offline_reach.certify.lag_sim import check_lagged  # noqa: E402
from offline_reach.certify.lagged import certify_lagged, read_lag_certificate  # noqa: E402
from offline_reach.certify.report import DEFAULT_DATA_DIR, lag_drive_shares, shipped_fallback_of  # noqa: E402
from offline_reach.data.cli import load_drives  # noqa: E402
from benchmarks.docs_block import run_stamp, write_block  # noqa: E402

TABLES = ("paper_lag", "toyota_rav4_tss2_lag")
PROFILES = ("paper", "original_headway", "toyota_rav4_tss2")
BEGIN, END = "<!-- bench_certify_lagged:begin -->", "<!-- bench_certify_lagged:end -->"
HJ_BEGIN, HJ_END = "<!-- bench_certify_lagged_hj:begin -->", "<!-- bench_certify_lagged_hj:end -->"


def _load(name: str) -> SafetyTable:
    path = Path(name)
    return SafetyTable.load(path if path.suffix == ".npz" else resolve_table(name))


def bench_table(name: str, runs: int, horizon: float, drives: list) -> dict:
    table = _load(name)
    certify_lagged(table)                                   # compile and warm
    t0 = time.perf_counter()
    res = certify_lagged(table)
    wall = time.perf_counter() - t0
    row = {"table": name, "grid": "x".join(str(a.size) for a in table.axes), "certify_s": round(wall, 2),
           "actuator": res.meta["actuator"], "fallback_request_bound": res.meta["fallback_request_bound"],
           "coverage": res.coverage(table), "summary": res.summary()}
    if drives:
        row["drives"] = lag_drive_shares(res, drives)
    for key, kw in (("inside", {}), ("accel_unknown", {"accel_known": False}),
                    ("tau_1.0", {"lag": (1.0, 1.0)}), ("tau_1.5", {"lag": (1.5, 1.5)})):
        n = runs if key in ("inside", "accel_unknown") else max(runs // 5, 1000)
        row[key] = check_lagged(res, n=n, horizon_s=horizon, seed=11, **kw)
        print(f"  {name} {key}: {row[key]}", flush=True)
    return row


def hj_sets_row(name: str) -> dict:
    """W (the stored certificate) against HJ_fs, HJ_fb and their union, cells at ego >= 1 m/s."""
    table = _load(name)
    res = read_lag_certificate(table)
    fallback = shipped_fallback_of(table, res)
    if fallback is None:
        raise SystemExit(f"{name}: no shipped 4-D fallback table of its loop on its grid")
    cov = res.coverage(table, fallback=fallback)
    return {"table": name, "fallback_table": Path(fallback.source).name, **cov}


def _hj_rows(rows: list[dict]) -> str:
    out = ["| table | fallback's table | cells of HJ_fs | cells of HJ_fs ∪ HJ_fb | W ∩ HJ_fs / HJ_fs | "
           "W outside HJ_fs | W ∩ (HJ_fs ∪ HJ_fb) / (HJ_fs ∪ HJ_fb) | W outside HJ_fs ∪ HJ_fb |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        out.append(f"| {r['table']} | {r['fallback_table']} | {r['hj_cells']:,} | {r['hj_union_cells']:,} | "
                   f"{r['in_W']:.1%} | {r['W_outside_hj']:.1%} | **{r['in_W_union']:.1%}** | "
                   f"**{r['W_outside_union_cells']} cells** |")
    return "\n".join(out)


def _table_rows(rows: list[dict], crit_md: str, crit0_md: str) -> str:
    out = ["| table | grid | certify (warm) | fallback request <= | W ∩ HJ / HJ (FS) | W outside HJ | drive states "
           "certified (FS) | closed loop in the interval | accel unknown | tau_a = 1.0 s | tau_a = 1.5 s |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        c, d = r["coverage"], r.get("drives")
        drv = f"{d['in_W']:.1%} ({d['fs']:.1%})" if d else "-"
        cl = r["inside"]
        out.append(
            f"| {r['table']} | {r['grid']} | {r['certify_s']:.1f} s | {r['fallback_request_bound']:.2f} m/s² | "
            f"**{c['in_W']:.1%}** ({c['fs_allowed']:.1%}) | {c['W_outside_hj']:.1%} | {drv} | "
            f"{cl['states']:,} × {cl['horizon_s']:g} s: {cl['criterion_violations']} violations, "
            f"{cl['flagged_periods']} flagged, min l {cl['min_criterion_m']:.2f} m, FS {cl['fs_share']:.1%} | "
            f"{r['accel_unknown']['criterion_violations']} / {r['accel_unknown']['flagged_periods']} | "
            f"{r['tau_1.0']['criterion_violations']} violations of {r['tau_1.0']['states']:,} | "
            f"{r['tau_1.5']['criterion_violations']} violations of {r['tau_1.5']['states']:,} |")
    return ("\n".join(out) + "\n\nCritical lag (`fs-reach critical-lag`; dead time 0.1 s):\n\n" + crit_md
            + "\nThe same with no dead time (`--dead-time 0`):\n\n" + crit0_md)


def write_docs(rows: list[dict], crit_md: str, crit0_md: str, args: argparse.Namespace) -> None:
    write_block(ROOT / "docs" / "certify.md", BEGIN, END,
                f"`python benchmarks/bench_certify_lagged.py --runs {args.runs}` ({run_stamp()}):\n\n"
                f"{_table_rows(rows, crit_md, crit0_md)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=list(TABLES), help="4-D tables (shipped names or .npz paths)")
    ap.add_argument("--runs", type=int, default=100_000, help="closed-loop runs from W (each --horizon long)")
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--no-critical", action="store_true", help="skip the critical-lag sweep")
    ap.add_argument("--out", type=Path, default=ROOT / "bench_out" / "certify_lagged")
    ap.add_argument("--write-docs", action="store_true")
    ap.add_argument("--hj-sets", action="store_true",
                    help="only W against the FollowerStopper's and the fallback's HJ sets (the stored certificates)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.hj_sets:
        hj_rows = [hj_sets_row(name) for name in args.tables]
        md = _hj_rows(hj_rows)
        print(md)
        (args.out / "bench_certify_lagged_hj.json").write_text(json.dumps(hj_rows, indent=1))
        if args.write_docs:
            write_block(ROOT / "docs" / "certify.md", HJ_BEGIN, HJ_END,
                        f"`python benchmarks/bench_certify_lagged.py --hj-sets` ({run_stamp()}):\n\n{md}")
        return 0
    paths = sorted(glob.glob(str(DEFAULT_DATA_DIR / "*_1hz.csv")))
    drives = load_drives(paths) if paths else []
    if not drives:
        print(f"note: no drives in {DEFAULT_DATA_DIR}: the drive shares and the critical lag are skipped")
    rows = [bench_table(name, args.runs, args.horizon, drives) for name in args.tables]
    crit_md = crit0_md = ""
    if drives and not args.no_critical:
        states = drive_states(drives)
        bases = [load_config(p) for p in PROFILES]
        res = sweep(bases, states, (0.2, 0.4, 0.8), 0.1)
        crit_md = write_report(res, args.out / "dead_time_0.1", len(states))[1].read_text()
        res0 = sweep(bases, states, (0.2, 0.4, 0.8), 0.0)
        crit0_md = write_report(res0, args.out / "dead_time_0", len(states))[1].read_text()
        print(crit_md, crit0_md, sep="\n")
    (args.out / "bench_certify_lagged.json").write_text(json.dumps(rows, indent=1, default=str))
    if args.write_docs:
        write_docs(rows, crit_md, crit0_md, args)
        png = args.out / "dead_time_0.1" / "critical_lag.png"
        if png.is_file():
            (ROOT / "docs" / "critical_lag.png").write_bytes(png.read_bytes())
            print("wrote docs/critical_lag.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
