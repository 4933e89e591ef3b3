"""fs-reach build, verify, edges, export: the table pipeline's commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from fs_ecu.cli_paths import check_output_file
from fs_ecu.model.table import SafetyTable
from offline_reach.progress import progress_bar
from offline_reach.cli_common import EXIT_FAILED, EXIT_OK, QUICK_TIGHTEN_SAMPLES, QUICK_VERIFY_SAMPLES, InputError, load_table, say, say_expected, write_json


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
    from offline_reach.tables.build import BuildInputError, BuildSettings, build_table
    settings = BuildSettings(tighten=not a.no_tighten, verify_samples=a.verify_samples, verify_seed=a.seed,
                             rounds=a.rounds, samples_per_round=a.samples_per_round, keep_failed=a.keep_failed,
                             certify=not a.no_certify)
    try:
        result = build_table(a.config, a.output, settings, quiet=a.quiet, say=say, save_hj=a.save_hj,
                             from_hj=a.from_hj)
    except BuildInputError as exc:
        raise InputError(str(exc)) from None
    return EXIT_OK if result.passed and result.written else EXIT_FAILED


def _cmd_verify(a: argparse.Namespace) -> int:
    from offline_reach.tables.verify import DEFAULT_SEED, VerifySettings, verify_table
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
    table = load_table(a.table)
    if not a.quiet:
        say_expected("verify", float(table.meta["horizon_s"]), a.samples, dt=a.dt, ndim=table.ndim)
    with progress_bar("verify", a.quiet) as bar:
        rep = verify_table(table, VerifySettings(n_samples=a.samples, seed=a.seed, dt=a.dt, hold_s=a.hold), progress=bar)
    print(rep.summary())
    for note in rep.notes:
        print(f"note: {note}")
    if a.json:
        write_json(a.json, rep.to_dict())
    return EXIT_OK if rep.passed else EXIT_FAILED


def _cmd_edges(a: argparse.Namespace) -> int:
    """Add (or renew) a table's far-edge record, re-verify it (beyond-edge samples included), write it."""
    from offline_reach.tables.edges import with_edge_record
    from offline_reach.tables.verify import DEFAULT_SEED, VerifySettings, verify_table
    if a.samples < 1:
        raise InputError(f"--samples must be >= 1, got {a.samples}")
    if a.output:
        check_output_file(a.output, "-o", (".npz",))
    table = load_table(a.table)
    table = with_edge_record(table)
    for axis, rec in table.meta["edges"].items():
        print(f"{axis:9s} edge {rec['edge']:g}: clamp {'yes' if rec['clamp'] else 'NO'} "
              f"({rec['monotone_violations']} of {rec['face_nodes_safe']} safe edge nodes decrease towards it)")
    if not a.quiet:
        say_expected("edges", float(table.meta["horizon_s"]), int(a.samples * 1.1), ndim=table.ndim)
    with progress_bar("verify", a.quiet) as bar:
        rep = verify_table(table, VerifySettings(n_samples=a.samples, seed=DEFAULT_SEED if a.seed is None else a.seed),
                           progress=bar)
    print(rep.summary())
    if not rep.passed:
        print("edges: verification FAILED; nothing written")
        return EXIT_FAILED
    meta = dict(table.meta)
    meta["verification"] = {k: v for k, v in rep.to_dict().items() if k not in ("false_safe_examples", "table")}
    out = a.output or table.source
    SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=str(out),
                ego_accel=table.ego_accel).save(out)
    print(f"wrote {out}")
    return EXIT_OK


def _cmd_export(a: argparse.Namespace) -> int:
    from offline_reach.tables.export_c import write_header
    check_output_file(a.output, "-o", (".h",))   # --format c writes a C header
    table = load_table(a.table)
    try:
        path = write_header(table, a.output, prefix=a.prefix)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    print(f"wrote {path} ({Path(path).stat().st_size / 1e6:.2f} MB, {table.value.size} values)")
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    """Add this room's commands to fs-reach."""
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
    g = sub.add_parser("edges", help="check a table's far-edge clamps, re-verify (beyond the edges too), "
                                     "write the record into the table")
    g.add_argument("table", help="table path or shipped name")
    g.add_argument("-o", "--output", help="table to write (default: in place)")
    g.add_argument("--samples", type=int, default=100_000, help="verification samples (default 100000)")
    g.add_argument("--seed", type=int, default=None, help="verification seed")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=_cmd_edges)
    e = sub.add_parser("export", help="export a table (C header with a trilinear lookup)")
    e.add_argument("table", help="table path or shipped name")
    e.add_argument("--format", choices=["c"], default="c", help="output format (c)")
    e.add_argument("-o", "--output", required=True, help="C header to write (.h)")
    e.add_argument("--prefix", default="fs_table", help="C identifier prefix (default fs_table)")
    e.set_defaults(func=_cmd_export)
