"""fs-reach data-fractions: the share of recorded drive states inside each table's safe set."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from fs_ecu.cli_paths import check_output_file
from offline_reach.cli_common import EXIT_OK, InputError, load_table, write_json


def load_drives(paths: Sequence[str]) -> list:
    from offline_reach.data.fractions import DataError, load_drive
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


def _cmd_data_fractions(a: argparse.Namespace) -> int:
    from offline_reach.data.fractions import fractions, fractions_table
    from fs_ecu.logs.decode.dataset import is_dataset

    from offline_reach.data.fractions import DataError, load_dataset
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
    drives = (load_drives(paths) if paths else []) + decoded
    tables = [load_table(t) for t in (a.tables or ["original_distance", "original_headway", "paper"])]
    results = [fractions(t, drives) for t in tables]
    print(f"{sum(d.n for d in drives)} states with a lead from {len(drives)} drive(s) "
          f"({sum(d.rows_total for d in drives)} rows)")
    print(fractions_table(results))
    if a.json:
        write_json(a.json, [r.to_dict() for r in results])
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    """Add this room's commands to fs-reach."""
    d = sub.add_parser("data-fractions", help="fractions of driving-data states inside each safe set")
    d.add_argument("tables", nargs="*", help="tables (default: shipped original_distance original_headway paper)")
    d.add_argument("--data", nargs="*", help="drive CSVs (t_s, ego_speed_mps, lead_gap_m, rel_speed_mps, ...)")
    d.add_argument("--data-dir", help="folder of *_1hz.csv drives (e.g. ../shared/data), or a Parquet dataset "
                                      "of fs-ecu decode --format parquet")
    d.add_argument("--json", help="write the results as JSON here")
    d.set_defaults(func=_cmd_data_fractions)
