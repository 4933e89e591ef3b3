"""`fs-reach`: build, verify, show and export safety tables (argument parsing and printing only).

    fs-reach build CONFIG -o TABLE       solve (HJ) + tighten (soundness) + verify, atomic write
    fs-reach verify TABLE [--samples N] [--seed S] [--hold SECONDS] [--json OUT]
    fs-reach show TABLE -o fig.png [--data CSV ...]   (+ slices of W when the table is certified)
    fs-reach export TABLE --format c -o table.h
    fs-reach edges TABLE [-o OUT]        check the far-edge clamps, re-verify, write the record
    fs-reach data-fractions [TABLE ...] --data CSV ...
    fs-reach certify TABLE [--write] [-o OUT]   the sampled-data invariant set W (docs/certify.md)
    fs-reach sweep SPEC.yaml -o DIR [--workers N | --scheduler tcp://host:8786] [--data-dir DIR]

Exit status (fs_ecu.cli_runner): 0 success, 1 the table failed verification,
2 bad input (usage, missing or corrupt table/config/data file, an output that
cannot be written; all checked before any work), 130 interrupted (Ctrl-C; no
partial table is ever left behind: writes are temp file + rename). `verify`
and `build` say up front how long the sampled checks will take; `--quick`
makes them a smoke test of seconds. The build pipeline itself is
offline_reach/build.py; progress bars (tqdm, stderr) are silent with -q.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from fs_ecu.model.atomic import atomic_output
from fs_ecu.cli_paths import check_figure_file, check_output_file
from fs_ecu.cli_runner import UsageError, run_cli
from fs_ecu.model.table import SafetyTable, TableError, resolve_table

from .progress import progress_bar

__all__ = ["main", "EXIT_OK", "EXIT_FAILED", "EXIT_INPUT", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

# --quick: a smoke test of seconds, not a certification (the shipped tables use the defaults)
QUICK_VERIFY_SAMPLES = 3_000
QUICK_TIGHTEN_SAMPLES = 3_000


class InputError(UsageError):
    """Bad input the user can fix; printed without a traceback, exit status 2."""


def _write_json(path: str | Path, data: Any) -> None:
    with atomic_output(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, sort_keys=True, allow_nan=True)
        fh.write("\n")


def _load_table(spec: str) -> SafetyTable:
    """A table by path, or a shipped one by name ('paper', 'original_distance', ...)."""
    try:
        return SafetyTable.load(resolve_table(spec))
    except TableError as exc:
        raise InputError(f"cannot use table: {exc}") from None


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _say_expected(tag: str, horizon_s: float, samples: int, dt: float = 0.01) -> None:
    """The expected time of the sampled checks, before they start (they dominate on small grids)."""
    from .eta import expected_line
    line = expected_line(tag, horizon_s, samples, 0, dt)
    if line:
        _say(line)


# ------------------------------------------------------------------ commands
def _cmd_build(a: argparse.Namespace) -> int:
    check_output_file(a.output, "-o", (".npz",))
    if a.save_hj:
        check_output_file(a.save_hj, "--save-hj", (".npz",))
    if a.verify_samples is None:
        a.verify_samples = QUICK_VERIFY_SAMPLES if a.quick else 100_000
    if a.samples_per_round is None and a.quick:
        a.samples_per_round = QUICK_TIGHTEN_SAMPLES
    if a.verify_samples < 0:
        raise InputError(f"--verify-samples must be >= 0, got {a.verify_samples}")
    from .build import BuildInputError, build_table
    try:
        result = build_table(
            a.config, a.output, tighten=not a.no_tighten, verify_samples=a.verify_samples, verify_seed=a.seed,
            rounds=a.rounds, samples_per_round=a.samples_per_round, keep_failed=a.keep_failed, quiet=a.quiet,
            say=_say, save_hj=a.save_hj, from_hj=a.from_hj, certify=not a.no_certify)
    except BuildInputError as exc:
        raise InputError(str(exc)) from None
    return EXIT_OK if result.passed and result.written else EXIT_FAILED


def _cmd_verify(a: argparse.Namespace) -> int:
    from .verify import DEFAULT_SEED, verify_table
    if a.samples is None:
        a.samples = QUICK_VERIFY_SAMPLES if a.quick else 100_000
    if a.seed is None:
        a.seed = DEFAULT_SEED
    if a.samples < 1:
        raise InputError(f"--samples must be >= 1, got {a.samples}")
    if not (a.hold >= 0 and a.hold < float("inf")):
        raise InputError(f"--hold must be a finite number >= 0, got {a.hold}")
    if not (a.dt > 0 and a.dt < float("inf")):
        raise InputError(f"--dt must be a finite number > 0, got {a.dt}")
    if a.json:
        check_output_file(a.json, "--json")
    table = _load_table(a.table)
    if not a.quiet:
        _say_expected("verify", float(table.meta["horizon_s"]), a.samples, dt=a.dt)
    with progress_bar("verify", a.quiet) as bar:
        rep = verify_table(table, n_samples=a.samples, seed=a.seed, dt=a.dt, progress=bar, hold_s=a.hold)
    print(rep.summary())
    for note in rep.notes:
        print(f"note: {note}")
    if a.json:
        _write_json(a.json, rep.to_dict())
    return EXIT_OK if rep.passed else EXIT_FAILED


def _cmd_edges(a: argparse.Namespace) -> int:
    """Add (or renew) a table's far-edge record, re-verify it (beyond-edge samples included), write it."""
    from .edges import with_edge_record
    from .verify import DEFAULT_SEED, verify_table
    if a.samples < 1:
        raise InputError(f"--samples must be >= 1, got {a.samples}")
    if a.output:
        check_output_file(a.output, "-o", (".npz",))
    table = with_edge_record(_load_table(a.table))
    for axis, rec in table.meta["edges"].items():
        print(f"{axis:9s} edge {rec['edge']:g}: clamp {'yes' if rec['clamp'] else 'NO'} "
              f"({rec['monotone_violations']} of {rec['face_nodes_safe']} safe edge nodes decrease towards it)")
    if not a.quiet:
        _say_expected("edges", float(table.meta["horizon_s"]), int(a.samples * 1.1))
    with progress_bar("verify", a.quiet) as bar:
        rep = verify_table(table, n_samples=a.samples, seed=DEFAULT_SEED if a.seed is None else a.seed,
                           progress=bar)
    print(rep.summary())
    if not rep.passed:
        print("edges: verification FAILED; nothing written")
        return EXIT_FAILED
    meta = dict(table.meta)
    meta["verification"] = {k: v for k, v in rep.to_dict().items() if k not in ("false_safe_examples", "table")}
    out = a.output or table.source
    SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=str(out)).save(out)
    print(f"wrote {out}")
    return EXIT_OK


def _load_drives(paths: Sequence[str]) -> list:
    from .data_fractions import DataError, load_drive
    try:
        drives = [load_drive(p) for p in paths]
    except DataError as exc:
        raise InputError(str(exc)) from None
    for p, d in zip(paths, drives):
        if d.rows_total == 0:
            raise InputError(f"{p}: a drive CSV with a header but no data rows")
    if not any(d.n for d in drives):
        raise InputError(f"no state with a lead in {', '.join(paths)} ({sum(d.rows_total for d in drives)} rows, "
                         f"all without a gap)")
    return drives


def _cmd_show(a: argparse.Namespace) -> int:
    import numpy as np

    from .show import SLICE_SPEEDS, save_figure
    check_figure_file(a.output, "-o")
    table = _load_table(a.table)
    data = None
    if a.data:
        drives = _load_drives(a.data)
        data = tuple(np.concatenate([getattr(d, k) for d in drives]) for k in ("gap", "rel_speed", "ego_speed"))
    # a certificate adds the W row; a table without one keeps the HJ figure (and says so)
    try:
        cert = table.certificate()
        why = "" if cert is not None else "the table has no certificate (fs-reach certify TABLE --write adds one)"
    except TableError as exc:
        cert, why = None, str(exc)
    path = save_figure(table, a.output, data=data, gap_max=a.gap_max, certificate=cert)
    print(f"wrote {path}")
    if cert is None:
        print(f"note: W panels skipped: {why}")
    else:
        print("W panels: slices of the certified invariant set at ego "
              + ", ".join(f"{e:g}" for e in SLICE_SPEEDS) + " m/s against the HJ boundary V = 0")
    return EXIT_OK


def _cmd_export(a: argparse.Namespace) -> int:
    from .export_c import write_header
    check_output_file(a.output, "-o")
    table = _load_table(a.table)
    try:
        path = write_header(table, a.output, prefix=a.prefix)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    print(f"wrote {path} ({Path(path).stat().st_size / 1e6:.2f} MB, {table.value.size} values)")
    return EXIT_OK


def _cmd_data_fractions(a: argparse.Namespace) -> int:
    from .data_fractions import fractions, fractions_table
    from fs_ecu.logs.decode.dataset import is_dataset

    from .data_fractions import DataError, load_dataset
    paths = list(a.data or [])
    decoded = []
    if a.data_dir:
        folder = Path(a.data_dir)
        if not folder.is_dir():
            raise InputError(f"{folder}: no such data folder")
        if is_dataset(folder):          # a Parquet dataset of `fs-ecu decode --format parquet`
            try:
                decoded = load_dataset(folder)
            except DataError as exc:
                raise InputError(str(exc)) from None
        else:
            paths += sorted(str(p) for p in folder.glob("*_1hz.csv"))
    if not paths and not decoded:
        raise InputError("give driving data with --data CSV ... or --data-dir DIR (e.g. ../shared/data)")
    if a.json:
        check_output_file(a.json, "--json")
    drives = (_load_drives(paths) if paths else []) + decoded
    tables = [_load_table(t) for t in (a.tables or ["original_distance", "original_headway", "paper"])]
    results = [fractions(t, drives) for t in tables]
    print(f"{sum(d.n for d in drives)} states with a lead from {len(drives)} drive(s) "
          f"({sum(d.rows_total for d in drives)} rows)")
    print(fractions_table(results))
    if a.json:
        _write_json(a.json, [r.to_dict() for r in results])
    return EXIT_OK


def _cmd_certify(a: argparse.Namespace) -> int:
    """Certify a table; print time, iterations, coverage; with --write / -o store the certificate."""
    from .certify_report import DEFAULT_DATA_DIR, run_certify
    if a.output:
        check_output_file(a.output, "-o", (".npz",))
    for n in (a.soundness_samples, a.soundness_states):
        if n < 0:
            raise InputError(f"soundness sample counts must be >= 0, got {n}")
    table = _load_table(a.table)
    paths = list(a.data or [])
    if not paths and a.data is None and DEFAULT_DATA_DIR.is_dir():
        paths = sorted(str(p) for p in DEFAULT_DATA_DIR.glob("*_1hz.csv"))
    drives = _load_drives(paths) if paths else ()
    over = {}
    if a.latency:
        over.update(latency_radar_s=a.latency[0], latency_ego_s=a.latency[1])
    if a.errors:
        over.update(e_gap=a.errors[0], e_rel=a.errors[1], e_ego=a.errors[2])
    try:
        run = run_certify(table, drives=drives, soundness_samples=a.soundness_samples if a.write or a.output else 0,
                          soundness_states=a.soundness_states if a.write or a.output else 0, **over)
    except ValueError as exc:
        raise InputError(f"cannot certify {a.table}: {exc}") from None
    for line in run.lines():
        print(line)
    if a.write or a.output:
        out = a.output or table.source
        SafetyTable(run.table.gap, run.table.rel_speed, run.table.ego_speed, run.table.value, run.table.meta,
                    source=str(out)).save(out)
        print(f"wrote {out}")
    return EXIT_OK


def _cmd_sweep(a: argparse.Namespace) -> int:
    """A design sweep on Dask (offline_reach/sweep.py); exit 1 when a point failed."""
    from fs_ecu.model.config import ConfigError
    from .sweep import run_sweep
    from .sweep_spec import load_sweep_spec
    if a.workers is not None and a.workers < 1:
        raise InputError(f"--workers must be >= 1, got {a.workers}")
    try:
        spec = load_sweep_spec(a.spec)
    except ConfigError as exc:
        raise InputError(f"cannot use sweep spec: {exc}") from None
    try:   # an absent --data-dir is not an error: the data share and the replays are skipped with a note
        result = run_sweep(spec, a.output, data_dir=a.data_dir, workers=a.workers, scheduler=a.scheduler,
                           numba_threads=a.numba_threads, retry_failed=a.retry_failed, plots=not a.no_plots,
                           quiet=a.quiet, say=_say)
    except RuntimeError as exc:   # no dask.distributed
        raise InputError(str(exc)) from None
    return EXIT_OK if not result.failed else EXIT_FAILED


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fs-reach", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    b = sub.add_parser("build", help="solve + tighten + verify a reach config, write the table atomically")
    b.add_argument("config", help="reach config: a shipped name (paper, original_distance, ...) or a YAML path")
    b.add_argument("-o", "--output", required=True, help="table file to write (.npz)")
    b.add_argument("--no-tighten", action="store_true", help="skip the soundness tightening (raw HJ table)")
    b.add_argument("--rounds", type=int, default=None, help="between-node sampling rounds (default 1)")
    b.add_argument("--samples-per-round", type=int, default=None,
                   help="tightening samples per round (default 30000)")
    b.add_argument("--verify-samples", type=int, default=None,
                   help="verification samples (default 100000, about 20 s on 2 cores; 0: skip; a few "
                        "thousand for a quick check)")
    b.add_argument("--quick", action="store_true",
                   help=f"smoke test: {QUICK_VERIFY_SAMPLES} verification and {QUICK_TIGHTEN_SAMPLES} tightening "
                        "samples (seconds, not a certification); explicit options win")
    b.add_argument("--seed", type=int, default=None, help="verification seed (default: verify's default)")
    b.add_argument("--keep-failed", action="store_true", help="write the table even if verification fails")
    b.add_argument("--save-hj", help="also write the raw (untightened) solve here")
    b.add_argument("--from-hj", help="reuse a raw solve written by --save-hj instead of solving")
    b.add_argument("--no-certify", action="store_true", help="do not attach the certificate (fs-reach certify)")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    b.set_defaults(func=_cmd_build)

    v = sub.add_parser("verify", help="adversarial closed-loop simulation check of a table")
    v.add_argument("table", help="table path or shipped name")
    v.add_argument("--samples", type=int, default=None,
                   help="sampled states (default 100000: about 20 s on a shipped table on 2 cores; "
                        "2000-5000 for a quick check)")
    v.add_argument("--quick", action="store_true",
                   help=f"smoke test with {QUICK_VERIFY_SAMPLES} samples (seconds); --samples wins")
    v.add_argument("--seed", type=int, default=None, help="sampling seed")
    v.add_argument("--dt", type=float, default=0.01, help="simulation step, s (default 0.01)")
    v.add_argument("--hold", type=float, default=0.0, metavar="SECONDS",
                   help="command period: evaluate the controller every SECONDS and hold the command in between "
                        "(zero-order hold, rounded to a whole number of --dt steps; e.g. 0.05 = the ECU's 20 Hz); "
                        "default 0 = every step, the analysed continuous-time loop")
    v.add_argument("--json", help="write the report as JSON here")
    v.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    v.set_defaults(func=_cmd_verify)

    s = sub.add_parser("show", help="PNG: 3-D boundary view and 2-D slices at ego 5..30 m/s; "
                                    "with a certificate, slices of W too")
    s.add_argument("table", help="table path or shipped name")
    s.add_argument("-o", "--output", required=True, help="PNG to write")
    s.add_argument("--data", nargs="*", help="driving-data CSVs to overlay on the slices")
    s.add_argument("--gap-max", type=float, default=None, help="top of the gap axis in the plots (m)")
    s.set_defaults(func=_cmd_show)

    e = sub.add_parser("export", help="export a table (C header with a trilinear lookup)")
    e.add_argument("table", help="table path or shipped name")
    e.add_argument("--format", choices=["c"], default="c", help="output format (c)")
    e.add_argument("-o", "--output", required=True, help="header to write")
    e.add_argument("--prefix", default="fs_table", help="C identifier prefix (default fs_table)")
    e.set_defaults(func=_cmd_export)

    g = sub.add_parser("edges", help="check a table's far-edge clamps, re-verify (beyond the edges too), "
                                     "write the record into the table")
    g.add_argument("table", help="table path or shipped name")
    g.add_argument("-o", "--output", help="table to write (default: in place)")
    g.add_argument("--samples", type=int, default=100_000, help="verification samples (default 100000)")
    g.add_argument("--seed", type=int, default=None, help="verification seed")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=_cmd_edges)

    d = sub.add_parser("data-fractions", help="fractions of driving-data states inside each safe set")
    d.add_argument("tables", nargs="*", help="tables (default: shipped original_distance original_headway paper)")
    d.add_argument("--data", nargs="*", help="drive CSVs (t_s, ego_speed_mps, lead_gap_m, rel_speed_mps, ...)")
    d.add_argument("--data-dir", help="folder of *_1hz.csv drives (e.g. ../shared/data), or a Parquet dataset "
                                      "of fs-ecu decode --format parquet")
    d.add_argument("--json", help="write the results as JSON here")
    d.set_defaults(func=_cmd_data_fractions)
    c = sub.add_parser("certify", help="certified invariant set W of the sampled, delayed, noisy loop; "
                                       "coverage against the HJ set; --write stores it in the table")
    c.add_argument("table", help="table path or shipped name (= its profile)")
    c.add_argument("--write", action="store_true", help="store the certificate in the table file (atomic)")
    c.add_argument("-o", "--output", help="write the certified table here instead (implies --write)")
    c.add_argument("--latency", type=float, nargs=2, metavar=("RADAR_S", "EGO_S"),
                   help="oldest input ages, radar and ego speed (default: the freshness limits of the table's "
                        "profile, stale_periods x period: 0.15 s for the 20 Hz radar, 0.06 s for the 50 Hz "
                        "EGO_SPEED or the vehicle's own speed message)")
    c.add_argument("--errors", type=float, nargs=3, metavar=("GAP_M", "REL_MPS", "EGO_MPS"),
                   help="measurement error bounds (default: one encoding step of each input, the "
                        "profile's ecu.*_resolution keys: 0.01 each on fs_ecu, a vehicle's own elsewhere)")
    c.add_argument("--data", nargs="*", help="drive CSVs for the share inside W (default: ../shared/data/*_1hz.csv "
                                             "when present; --data with no file: none)")
    c.add_argument("--soundness-samples", type=int, default=200_000,
                   help="one-period soundness samples recorded with --write (default 200000; 0: skip)")
    c.add_argument("--soundness-states", type=int, default=2000,
                   help="closed-loop states x 60 s recorded with --write (default 2000; 0: skip)")
    c.set_defaults(func=_cmd_certify)

    w = sub.add_parser("sweep", help="design sweep on Dask: a table + figures + HIL replays per parameter point")
    w.add_argument("spec", help="sweep spec YAML (or a shipped one by name, e.g. headway)")
    w.add_argument("-o", "--output", required=True, help="output folder (points/, summary.csv, plots)")
    w.add_argument("--data-dir", default=str(Path("..") / "shared" / "data"),
                   help="folder of *_1hz.csv real drives (default ../shared/data; skipped with a note if absent)")
    w.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default 2)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this dask.distributed scheduler (e.g. tcp://host:8786) instead of a LocalCluster")
    w.add_argument("--numba-threads", type=int, default=None,
                   help="numba threads per task (default: cores // workers on a LocalCluster, else the workers' "
                        "NUMBA_NUM_THREADS)")
    w.add_argument("--retry-failed", action="store_true", help="compute the failed points again")
    w.add_argument("--no-plots", action="store_true", help="skip the Pareto and slice figures")
    w.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("fs-reach", _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
