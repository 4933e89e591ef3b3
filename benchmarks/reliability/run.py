"""`python -m benchmarks.reliability`: every reliability case, one table, written to an output folder.

    python -m benchmarks.reliability                      # 1,000,000 fuzz frames, 1 h soak, 10 min real time,
                                                          # 1,000,000 atheris executions per coverage-fuzz target
    python -m benchmarks.reliability --quick              # 50,000 frames, 5 min soak, 0.5 min real time, 20,000 execs
    python -m benchmarks.reliability --fuzz-frames 200000 --soak-hours 0.25 --realtime-minutes 2
    python -m benchmarks.reliability --write-docs         # also update docs/reliability_latest.txt and its figures

The report (reliability_latest.txt, the figures, --json) goes to --out (default ./bench_out, ignored by
git); the tracked copies in docs/ change only with --write-docs, so a benchmark run leaves the tree clean.

Exit status 1 if any case found an invariant violation or a lost frame.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import platform
import sys
import time
from pathlib import Path
from typing import Sequence

if __package__ in (None, ""):   # run as a script: python benchmarks/reliability/run.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    __package__ = "benchmarks.reliability"

from fs_ecu.model.atomic import atomic_output  # noqa: E402

from .common import CaseResult, ecu_setup, hours_text  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
LATEST = "reliability_latest.txt"
FIGURES = ("reliability_faults.png", "reliability_reactions.png", "reliability_soak_rss.png")


def _fmt_s(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.0f} ms"


def format_table(rows: Sequence[CaseResult]) -> str:
    head = ("case", "inputs tried", "violations", "reaction median", "reaction max", "frames lost")
    body = [(r.case, f"{r.inputs:,}", str(r.violations), _fmt_s(r.reaction_median_s), _fmt_s(r.reaction_max_s),
             "-" if r.lost is None else str(r.lost)) for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(b, widths))) for b in body]
    return "\n".join(out)


def format_notes(rows: Sequence[CaseResult]) -> str:
    out = []
    for r in rows:
        out.append(f"- {r.case}: {r.note}")
        for e in r.examples[:5]:
            out.append(f"    ! {e}")
    return "\n".join(out)


def _progress(label: str):
    last = [0.0]

    def cb(done: float, total: float) -> None:
        now = time.monotonic()
        if now - last[0] >= 5.0 or done >= total:
            last[0] = now
            print(f"  {label}: {done:,.0f} / {total:,.0f}", file=sys.stderr, flush=True)
    return cb


def coverage_fuzz_cases(runs: int, out: Path) -> list[CaseResult]:
    """One row per atheris target (benchmarks/fuzz): executions, edges reached, crashes."""
    from benchmarks.fuzz.run import available, fuzz_target
    from benchmarks.fuzz.targets import TARGETS

    why = available()
    if why:
        return [CaseResult("coverage fuzz (atheris)", 0, 0, lost=None, note=f"not run: {why}")]
    rows = []
    for name in TARGETS:
        r = fuzz_target(name, out.resolve(), runs=runs)
        note = (f"{r.edges} edges, {r.features} features, corpus {r.corpus}, {r.seconds:.0f} s"
                + (f"; {r.error}" if r.error else ""))
        rows.append(CaseResult(f"coverage fuzz: {name}", r.executions, len(r.crashes) + bool(r.error), lost=None,
                               note=note, details={"edges": r.edges, "features": r.features, "crashes": r.crashes},
                               examples=[f"crashing input {c}" for c in r.crashes]))
    return rows


def run_all(fuzz_frames: int, seed: int, soak_hours: float, realtime_minutes: float, quick: bool,
            ecu: tuple, fuzz_runs: int = 0, fuzz_out: Path = Path("bench_out") / "fuzz") -> list[CaseResult]:
    from .faultcases import run_fault_cases
    from .files import cli_table_case, config_cases, sigkill_case, table_cases
    from .fuzz import run_fuzz
    from .soak import lockstep_soak, realtime_soak

    config, table, note = ecu   # one setup for every case, even if a table is shipped meanwhile
    rows: list[CaseResult] = []

    def stage(name: str) -> None:
        print(f"[reliability] {name}", file=sys.stderr, flush=True)

    # fuzz: 90% with the table, 5% without a table (never engage), 5% without a table but --allow-unverified
    n_main = int(fuzz_frames * 0.9)
    n_side = max(1, (fuzz_frames - n_main) // 2)
    stage(f"fuzz {fuzz_frames:,} frames (seed {seed})")
    rows.append(run_fuzz(n_main, seed, config, table, label="fuzz: frames, guard table",
                         progress=_progress("fuzz")))
    rows.append(run_fuzz(n_side, seed + 1, config, None, allow_unverified=False, label="fuzz: frames, no table"))
    rows.append(run_fuzz(n_side, seed + 2, config, None, allow_unverified=True,
                         label="fuzz: frames, no table, --allow-unverified"))
    from .toyota_panda import run_toyota_panda_fuzz
    stage("toyota: fuzz through panda")
    rows.append(run_toyota_panda_fuzz(60.0 if quick else 600.0, seed))
    stage("fault injection in closed-loop HIL replay")
    rows += run_fault_cases(quick=quick, seed=seed, progress=lambda n: print(f"  fault: {n}", file=sys.stderr),
                            ecu=ecu)
    stage("files")
    rows.append(table_cases(n_flips=300 if quick else 2000, seed=seed))
    rows.append(cli_table_case())
    rows.append(config_cases(n_text=300 if quick else 2000, seed=seed))
    rows.append(sigkill_case((".log", ".asc", ".csv")))
    if fuzz_runs:
        stage(f"coverage-guided fuzzing, {fuzz_runs:,} executions per target")
        rows += coverage_fuzz_cases(fuzz_runs, fuzz_out)
    stage(f"soak {hours_text(soak_hours)} lockstep")
    rows.append(lockstep_soak(soak_hours, progress=_progress("soak s"), ecu=ecu))
    if realtime_minutes > 0:
        stage(f"soak {realtime_minutes:g} min real time")
        rows.append(realtime_soak(realtime_minutes, progress=_progress("real-time s"), ecu=ecu))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.reliability", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fuzz-frames", type=int, default=None, help="frames to fuzz (default 1,000,000; quick 50,000)")
    p.add_argument("--seed", type=int, default=1, help="seed of every random choice (default 1)")
    p.add_argument("--soak-hours", type=float, default=None, help="simulated hours of lockstep soak (default 1)")
    p.add_argument("--realtime-minutes", type=float, default=None,
                   help="minutes of real-time soak (default 10; quick 0.5; 0 skips it)")
    p.add_argument("--fuzz-runs", type=int, default=None,
                   help="atheris executions per coverage-fuzz target (default 1,000,000; quick 20,000; 0 skips)")
    p.add_argument("--quick", action="store_true", help="small counts: a few minutes in all")
    p.add_argument("--out", default="bench_out", metavar="DIR",
                   help=f"output folder for {LATEST} and the figures (default ./bench_out)")
    p.add_argument("--json", default=None, help="also write every row with details as JSON (a path)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--write-docs", action="store_true",
                   help=f"also copy the report to docs/{LATEST} and the figures to docs/figures/")
    a = p.parse_args(argv)
    fuzz = a.fuzz_frames if a.fuzz_frames is not None else (50_000 if a.quick else 1_000_000)
    soak = a.soak_hours if a.soak_hours is not None else (5 / 60 if a.quick else 1.0)
    rt = a.realtime_minutes if a.realtime_minutes is not None else (0.5 if a.quick else 10.0)
    fuzz_runs = a.fuzz_runs if a.fuzz_runs is not None else (20_000 if a.quick else 1_000_000)
    if fuzz < 100 or not soak > 0 or rt < 0 or fuzz_runs < 0:
        p.error("need --fuzz-frames >= 100, --soak-hours > 0, --realtime-minutes >= 0, --fuzz-runs >= 0")
    t0 = time.perf_counter()
    ecu = ecu_setup()
    table_note = ecu[2]
    rows = run_all(fuzz, a.seed, soak, rt, a.quick, ecu, fuzz_runs, Path(a.out) / "fuzz")
    wall = time.perf_counter() - t0
    header = (f"fs-ecu reliability report ({_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC, "
              f"{platform.node() or 'host'}, Python {platform.python_version()}); "
              f"fuzz {fuzz:,} frames seed {a.seed}, coverage fuzz {fuzz_runs:,} per target, "
              f"soak {hours_text(soak)}, real time {rt:g} min"
              f"{', --quick' if a.quick else ''}; guard: {table_note}; {wall:.0f} s wall")
    text = f"{header}\n\n{format_table(rows)}\n\nNotes\n{format_notes(rows)}\n"
    print(text)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    written = [_write(out / LATEST, text)]
    if not a.no_plots:
        written += _figures(rows, ecu, out)
    if a.json:
        written.append(_write(Path(a.json), json.dumps([r.__dict__ for r in rows], indent=1, default=str)))
    if a.write_docs:
        written.append(_write(DOCS / LATEST, text))
        for fig in list(written):
            if fig.name in FIGURES:
                written.append(_write(DOCS / "figures" / fig.name, fig.read_bytes()))
    print("wrote " + ", ".join(str(p) for p in written))
    bad = [r for r in rows if r.violations or (r.lost or 0)]
    return 1 if bad else 0


def _write(path: Path, data: str | bytes) -> Path:
    """Write atomically: a report is either the old one or the new one, never half of each."""
    with atomic_output(path, "wb") as fh:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def _figures(rows: Sequence[CaseResult], ecu: tuple, folder: Path) -> list[Path]:
    from .plots import plot_fault_timelines, plot_reactions, plot_soak_rss

    figs = [plot_fault_timelines(folder / FIGURES[0], ecu), plot_reactions(rows, folder / FIGURES[1])]
    soak = [r for r in rows if r.case.startswith("soak:") and "rss_mb" in r.details]
    if soak:
        figs.append(plot_soak_rss(soak[0], folder / FIGURES[2]))
    return [Path(f) for f in figs]


if __name__ == "__main__":
    sys.exit(main())
