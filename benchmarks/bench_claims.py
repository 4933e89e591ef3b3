"""The certified guard's two claims at scale, on the ECU's own (compiled) rule, per shipped table.

    python benchmarks/bench_claims.py                              # 10^5 runs from I x 60 s, 20,000-lead search
    python benchmarks/bench_claims.py --runs 2000 --screen 1000    # a quick look
    python benchmarks/bench_claims.py --write-docs                 # + the figures into docs/certify.md

1. Runs from I = W u F (half in W's cells, half in F beyond them; half warm, half entry-tested), bang-bang
   leads switching anywhere inside a period, input ages and noise at their bounds: periods the guard
   flags "outside" while the true state is in I (the claim: 0), exits from I, l's minimum.
2. Guarded vs the FollowerStopper alone from the same states of I, same leads (a random screen of
   piecewise-constant leads whose pieces are no multiple of the period, then mutation of the worst):
   leads where the guarded loop collides and FS alone does not (the claim: 0), and how far the guarded
   loop's smallest gap falls below FS alone's (reported, not claimed).

The modelled, lagless loop (the certificate's assumptions). Writes ``claims.json`` to --out
(default benchmarks/out/claims); --write-docs replaces the text between the ``bench_claims`` markers
in docs/certify.md (nothing else).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.model.table import SafetyTable, resolve_table  # noqa: E402
from offline_reach.certify.claims import check_runs_from_i, compare_with_fs_alone  # noqa: E402
from offline_reach.certify.core import config_of_table, read_certificate  # noqa: E402
from benchmarks.docs_block import run_stamp, write_block  # noqa: E402

TABLES = ("paper", "original_distance", "original_headway", "toyota_rav4_tss2")
BEGIN, END = "<!-- bench_claims:begin -->", "<!-- bench_claims:end -->"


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


def write_docs(rows: dict, args: argparse.Namespace) -> None:
    write_block(ROOT / "docs" / "certify.md", BEGIN, END,
                f"`python benchmarks/bench_claims.py --runs {args.runs} --screen {args.screen} --refine {args.refine}` "
                f"({run_stamp()}):\n\n{_table_rows(rows)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=list(TABLES))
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
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "claims.json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
    print(f"wrote {args.out / 'claims.json'}")
    print(_table_rows(rows))
    if args.write_docs:
        write_docs(rows, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
