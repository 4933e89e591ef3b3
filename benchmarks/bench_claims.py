"""The certified guard's two claims at scale, on the ECU's own (compiled) rule, per shipped table.

    python benchmarks/bench_claims.py                              # 10^5 runs from I x 60 s, 20,000-lead search
    python benchmarks/bench_claims.py --runs 2000 --screen 1000    # a quick look
    python benchmarks/bench_claims.py --write-docs                 # + the figures into docs/certify.md
    python benchmarks/bench_claims.py --tables --write-docs        # only the search behind the actuator

1. Runs from I = W u F (half in W's cells, half in F beyond them; half warm, half entry-tested), bang-bang
   leads switching anywhere inside a period, input ages and noise at their bounds: periods the guard
   flags "outside" while the true state is in I (the claim: 0), exits from I, l's minimum.
2. Guarded vs the FollowerStopper alone from the same states of I, same leads (a random screen of
   piecewise-constant leads whose pieces are no multiple of the period, then mutation of the worst):
   leads where the guarded loop collides and FS alone does not (the claim: 0), and how far the guarded
   loop's smallest gap falls below FS alone's (reported, not claimed).

1 and 2 run the modelled, lagless loop (the 3-D certificate's assumptions). 3. The search of 2 behind the
actuator, on the 4-D tables (--lag-tables): the lagged, delayed car of offline_reach.certify.lag_sim
(the lag played over the interval: each end, slow to brake and quick to pull, a random end every
period; the dead time at its bound), the certificate behind the actuator deciding; and the same search
with a car slower than the interval (tau_a = 1.5 s), which must find what the claim rules out.
Writes ``claims.json`` to --out (default benchmarks/out/claims); --write-docs replaces the text between
the ``bench_claims`` (and ``bench_claims_lag``) markers in docs/certify.md (nothing else).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.model.table import SafetyTable, resolve_table  # noqa: E402
from offline_reach.certify.claims import check_runs_from_i, compare_lagged_with_fs_alone, compare_with_fs_alone  # noqa: E402
from offline_reach.certify.core import config_of_table, read_certificate  # noqa: E402
from offline_reach.certify.lagged import read_lag_certificate  # noqa: E402
from benchmarks.docs_block import run_stamp, write_block  # noqa: E402

TABLES = ("paper", "original_distance", "original_headway", "toyota_rav4_tss2")
LAG_TABLES = ("paper_lag", "toyota_rav4_tss2_lag")
SLOW_CAR = (1.5, 1.5)     # tau_a of the power check (s): slower than any shipped interval
BEGIN, END = "<!-- bench_claims:begin -->", "<!-- bench_claims:end -->"
BEGIN_LAG, END_LAG = "<!-- bench_claims_lag:begin -->", "<!-- bench_claims_lag:end -->"


def _table_rows(rows: dict) -> str:
    out = ["| table | runs from I × 60 s (in F beyond W) | flagged outside while in I | exits from I | min l "
           "| leads searched | guarded collides, FS alone not | guarded collisions | largest shortfall vs FS alone |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, r in rows.items():
        a, c = r["runs_from_i"], r["vs_fs_alone"]
        out.append(f"| {name} | {a['runs']:,} ({a['in_f_outside_w']:,}) | **{a['flagged_periods']}** | "
                   f"{a['exits_from_invariant']} | {a['min_criterion_m']:.3f} m | {c['leads']:,} | "
                   f"**{c['guarded_collides_fs_alone_not']}** | {c['guarded_collisions']} | "
                   f"{c['largest_shortfall_m']:.2f} m |")
    return "\n".join(out)


def _lag_rows(rows: dict) -> str:
    out = ["| table | lag played (dead time) | leads searched | guarded collides, FS alone not | guarded collisions "
           "| FS alone collisions | guarded min l | largest shortfall vs FS alone | tau_a = 1.5 s: guarded collides, "
           "FS alone not / below l = 0 |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, r in rows.items():
        c, s = r["vs_fs_alone"], r["slow_car"]
        lo, hi = c["lag_played"]
        out.append(f"| {name} | [{lo:g}, {hi:g}] s ({r['dead_time_s']:g} s) | {c['leads']:,} | "
                   f"**{c['guarded_collides_fs_alone_not']}** | {c['guarded_collisions']} | {c['fs_alone_collisions']} | "
                   f"{c['min_criterion_m']:.2f} m | {c['largest_shortfall_m']:.2f} m | "
                   f"{s['guarded_collides_fs_alone_not']} / {s['criterion_violations']} of {s['leads']:,} |")
    return "\n".join(out)


def write_docs(rows: dict, lag_rows: dict, args: argparse.Namespace) -> None:
    doc = ROOT / "docs" / "certify.md"
    if rows:
        write_block(doc, BEGIN, END,
                    f"`python benchmarks/bench_claims.py --runs {args.runs} --screen {args.screen} --refine "
                    f"{args.refine}` ({run_stamp()}):\n\n{_table_rows(rows)}")
    if lag_rows:
        write_block(doc, BEGIN_LAG, END_LAG,
                    f"`python benchmarks/bench_claims.py{'' if rows else ' --tables'} --lag-tables {' '.join(lag_rows)} "
                    f"--screen {args.screen} "
                    f"--refine {args.refine}` ({run_stamp()}):\n\n{_lag_rows(lag_rows)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", nargs="*", default=list(TABLES))
    ap.add_argument("--lag-tables", nargs="*", default=list(LAG_TABLES), help="4-D tables for the search behind the actuator")
    ap.add_argument("--runs", type=int, default=100_000, help="runs from I (60 s each)")
    ap.add_argument("--screen", type=int, default=20_000, help="random (state, lead) pairs of the search")
    ap.add_argument("--refine", type=int, default=16, help="worst pairs refined (by each of two scores)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "claims")
    ap.add_argument("--write-docs", action="store_true")
    args = ap.parse_args(argv)
    rows = {}
    for name in args.tables:
        table = SafetyTable.load(resolve_table(name))
        res = read_certificate(table)
        res.config = config_of_table(table)
        a = check_runs_from_i(res, n=args.runs, horizon_s=60.0)
        c = compare_with_fs_alone(res, screen=args.screen, refine=args.refine)
        rows[name] = {"runs_from_i": a, "vs_fs_alone": c}
        print(f"{name}: runs from I {a['runs']} ({a['wall_s']} s): flagged {a['flagged_periods']}, exits "
              f"{a['exits_from_invariant']}, min l {a['min_criterion_m']:.3f} m | leads {c['leads']} ({c['wall_s']} s): "
              f"guarded collides / FS alone not {c['guarded_collides_fs_alone_not']}, guarded collisions "
              f"{c['guarded_collisions']}, FS alone collisions {c['fs_alone_collisions']}, largest shortfall "
              f"{c['largest_shortfall_m']:.2f} m", flush=True)
    lag_rows = {}
    for name in args.lag_tables:
        table = SafetyTable.load(resolve_table(name))
        res = read_lag_certificate(table)
        c = compare_lagged_with_fs_alone(res, screen=args.screen, refine=args.refine)
        s = compare_lagged_with_fs_alone(res, screen=args.screen, refine=args.refine, lag=SLOW_CAR)
        assert res.config is not None
        lag_rows[name] = {"vs_fs_alone": c, "slow_car": s,
                          "dead_time_s": res.config.vehicle.actuator_interval.dead_time_max}
        print(f"{name} behind the actuator: leads {c['leads']} ({c['wall_s']} s): guarded collides / FS alone not "
              f"{c['guarded_collides_fs_alone_not']}, guarded collisions {c['guarded_collisions']}, FS alone "
              f"collisions {c['fs_alone_collisions']}, guarded min l {c['min_criterion_m']:.2f} m; tau_a 1.5 s: "
              f"guarded collides / FS alone not {s['guarded_collides_fs_alone_not']}, below l = 0 "
              f"{s['criterion_violations']}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "claims.json").write_text(json.dumps({"lagless": rows, "behind_the_actuator": lag_rows}, indent=1),
                                          encoding="utf-8")
    print(f"wrote {args.out / 'claims.json'}")
    if rows:
        print(_table_rows(rows))
    if lag_rows:
        print(_lag_rows(lag_rows))
    if args.write_docs:
        write_docs(rows, lag_rows, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
