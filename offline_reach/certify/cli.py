"""fs-reach certify: the invariant set W of a table's sampled loop, stored in the table."""

from __future__ import annotations

import argparse
from typing import Any

from fs_ecu.cli_paths import check_output_file
from fs_ecu.model.table import SafetyTable
from offline_reach.data.cli import load_drives
from offline_reach.cli_common import EXIT_OK, InputError, load_table


def _cmd_certify(a: argparse.Namespace) -> int:
    """Certify a table; print time, iterations, coverage; with --write / -o store the certificate."""
    from offline_reach.certify.report import DEFAULT_DATA_DIR, run_certify
    if a.output:
        check_output_file(a.output, "-o", (".npz",))
    for n in (a.soundness_samples, a.soundness_states):
        if n < 0:
            raise InputError(f"soundness sample counts must be >= 0, got {n}")
    table = load_table(a.table)
    paths = list(a.data or [])
    if not paths and a.data is None and DEFAULT_DATA_DIR.is_dir():
        paths = sorted(str(p) for p in DEFAULT_DATA_DIR.glob("*_1hz.csv"))
    drives = load_drives(paths) if paths else ()
    over: dict[str, Any] = {}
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
                    source=str(out), ego_accel=run.table.ego_accel).save(out)
        print(f"wrote {out}")
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    """Add this room's commands to fs-reach."""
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
