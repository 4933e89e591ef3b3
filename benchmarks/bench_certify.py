"""Benchmark of `certify` on the shipped grid: time, coverage, closed-loop check (one command).

    python benchmarks/bench_certify.py                    # the three shipped FS tables, 2,000 closed-loop states
    python benchmarks/bench_certify.py --states 100000    # the 10^5-state closed-loop run
    python benchmarks/bench_certify.py --tables paper --variants   # + ego age 20 ms, noisier sensors, no F
    python benchmarks/bench_certify.py --tables paper --states 100000 --adversary 20   # + optimised leads

The first call compiles the numba kernels (cached on disk); each table is then certified
twice and the second (warm) time is reported, with the load average before and after.
Coverage: share of the HJ safe set (cells whose centre has V > 0, centre ego >= 1 m/s)
inside W, and allowing the FollowerStopper.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fs_ecu.model.table import SafetyTable, resolve_table  # noqa: E402
from offline_reach.certify.core import certify  # noqa: E402
from offline_reach.certify.adversary import adversarial_search  # noqa: E402
from offline_reach.certify.check import check_closed_loop  # noqa: E402

TABLES = ("paper", "original_distance", "original_headway")
VARIANTS = {"ego age 20 ms (1 frame)": {"latency_ego_s": 0.02},
            "noisy sensors (0.25 m, 0.1 m/s, 0.05 m/s)": {"e_gap": 0.25, "e_rel": 0.1, "e_ego": 0.05},
            "no terminal F (one-period game only)": {"terminal_f": False}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=list(TABLES))
    ap.add_argument("--states", type=int, default=2000, help="closed-loop states (0: skip)")
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--variants", action="store_true")
    ap.add_argument("--adversary", type=int, default=0,
                    help="states searched by differential evolution over d(t) (the worst of 20x as many)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    certify(SafetyTable.load(resolve_table(args.tables[0])))
    print(f"compile/load of the kernels + first certify: {time.perf_counter() - t0:.1f} s")
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    report = {}
    for name in args.tables:
        table = SafetyTable.load(resolve_table(name))
        t1 = time.perf_counter()
        res = certify(table)
        wall = time.perf_counter() - t1
        cov = res.coverage(table)
        row = {"grid": list(res.shape), "certify_s": round(wall, 2), "phases_s": res.meta["wall_s"],
               "iterations": res.meta["iterations"], "summary": res.summary(), "coverage": cov}
        print(f"{name}: {res.shape} cells certified in {wall:.2f} s (F {res.meta['wall_s']['f_bound']} s, "
              f"transitions {res.meta['wall_s']['transitions']} s, fixed point {res.meta['wall_s']['fixed_point']} s, "
              f"{res.meta['iterations']} iterations)")
        print(f"  W covers {cov['in_W']:.1%} of the HJ safe set (ego >= 1 m/s), FS allowed on {cov['fs_allowed']:.1%};"
              f" {res.summary()}")
        if args.variants:
            row["variants"] = {}
            for label, kw in VARIANTS.items():
                c = certify(table, **kw).coverage(table)
                row["variants"][label] = c
                print(f"  {label}: W {c['in_W']:.1%}, FS allowed {c['fs_allowed']:.1%}")
        if args.states:
            out = check_closed_loop(res, n=args.states, horizon_s=args.horizon, seed=1)
            row["closed_loop"] = out
            print(f"  closed loop, {out['states']} states x {out['horizon_s']:g} s: {out['criterion_violations']} "
                  f"criterion violations, {out['exits_from_invariant']} exits, min l {out['min_criterion_m']:.3f} m, "
                  f"FS in {out['fs_share']:.1%} of periods ({out['wall_s']} s)")
        if args.adversary:
            adv = adversarial_search(res, candidates=20 * args.adversary, worst=args.adversary,
                                     horizon_s=args.horizon, seed=1)
            row["adversary"] = adv
            print(f"  optimised leads, {adv['states']} worst states x {adv['horizon_s']:g} s, {adv['pieces']} pieces, "
                  f"{adv['evaluations']} runs: {adv['criterion_violations']} criterion violations, "
                  f"{adv['exits_from_invariant']} exits, min l {adv['min_criterion_m']:.3f} m ({adv['wall_s']} s)")
        report[name] = row
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
