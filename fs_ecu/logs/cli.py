"""`fs-ecu decode` and `fs-ecu overlay` (registered by fs_ecu.cli via ``register(subparsers)``).

Every argument and input file is checked before decoding starts; bad input is exit 2
(fs_ecu.cli_runner).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from fs_ecu.cli_paths import check_figure_file, check_output_file, check_parent_folder
from fs_ecu.cli_runner import UsageError, run_cli

__all__ = ["register", "cmd_decode", "cmd_overlay"]


def _profile_names() -> tuple[str, ...]:
    """auto, our DBC's, then every vehicle folder's (fs_ecu.vehicles: nothing heavy is imported)."""
    from fs_ecu.vehicles import log_profiles
    return ("auto", "fs_ecu", *(p.name for p in log_profiles()))


def register(subparsers: Any) -> None:
    d = subparsers.add_parser(
        "decode", help="decode CAN logs into gap / rel_speed / ego_speed time series",
        description="Decode recorded CAN logs (candump -L .log, .asc, .blf, .csv, .trc, .gz; or a drive CSV) "
                    "into a time series (CSV or .npz, plus a JSON summary beside each output).")
    d.add_argument("logs", nargs="+", metavar="LOG")
    d.add_argument("-o", "--out", required=True,
                   help="output file (.csv/.npz) for one log, else a folder (one output per log)")
    d.add_argument("--profile", default="auto", choices=_profile_names(),
                   help="decoding profile (default: auto = the profile whose message IDs the log holds; a log "
                        "with none of a profile's IDs is refused)")
    d.add_argument("--format", choices=("csv", "npz", "parquet"), default=None,
                   help="output format in folder mode (default csv); parquet: -o is one dataset, partitioned by drive")
    d.add_argument("--drive-id", default=None, metavar="ID",
                   help="with --format parquet and one log: the drive's id (default: from the log's file name)")
    d.add_argument("--rate", type=float, default=20.0, help="rows per second of the output grid (default 20)")
    d.add_argument("--workers", type=int, default=None, help="local processes (default: one per CPU)")
    d.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="decode on this dask.distributed scheduler (e.g. tcp://host:8786) instead of locally")
    d.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    d.add_argument("--plot", action="store_true", help="also draw <output>.png (gap, speeds, lead source)")
    d.set_defaults(func=cmd_decode)

    o = subparsers.add_parser(
        "overlay", help="overlay driving data on the safe sets of safety tables",
        description="Plot the V = 0 slices of each table per ego speed with the data points, and report the "
                    "fraction of points inside each safe set (printed, and as JSON with --json).")
    o.add_argument("data", nargs="+", metavar="DATA",
                   help="decoded series (.csv/.npz), a Parquet dataset folder (fs-ecu decode --format parquet), "
                        "drive CSVs, or raw logs (with --profile)")
    o.add_argument("--table", action="append", required=True, metavar="T.npz|NAME",
                   help="a safety table: a path or a shipped name (paper, original_distance, ...); repeatable")
    o.add_argument("-o", "--out", required=True, help="figure (.png)")
    o.add_argument("--json", default=None, metavar="OUT", help="write the report as JSON")
    o.add_argument("--speeds", type=float, nargs="+", default=None, help="panel ego speeds, m/s (default 5 10 .. 30)")
    o.add_argument("--band", type=float, default=1.0, help="half-width of each speed band, m/s (default 1)")
    o.add_argument("--worst", type=int, default=10, help="number of worst points to report (default 10)")
    o.add_argument("--profile", default="auto", choices=_profile_names(),
                   help="profile for raw CAN logs given as DATA (default: auto, from the IDs in each log)")
    o.set_defaults(func=cmd_overlay)


def _decode_output(logs: list[str], out: str, fmt: str | None) -> Path:
    """-o: one .csv/.npz file for one log, else a folder (existing, or new in an existing folder)."""
    p = Path(out)
    suffix = p.suffix.lower()
    if fmt == "parquet":                  # the dataset folder, whatever its name
        if p.exists() and not p.is_dir():
            raise UsageError(f"-o {p}: is a file; --format parquet writes a dataset folder")
        if not p.exists():
            check_parent_folder(p, "-o")
        return p
    if p.is_dir():
        return p
    if suffix in (".csv", ".npz"):
        if len(logs) > 1:
            raise UsageError(f"-o {p}: {len(logs)} logs need an output folder, not a file")
        if fmt is not None and fmt != suffix[1:]:
            raise UsageError(f"-o {p} and --format {fmt} disagree")
        return check_output_file(p, "-o")
    if suffix:
        raise UsageError(f"-o {p}: an output file ends in .csv or .npz, and a new output folder has no suffix")
    if p.exists():
        raise UsageError(f"-o {p}: is a file; expected a folder (or a .csv/.npz file name)")
    check_parent_folder(p, "-o")
    return p


def _decode_profiles(logs: list[str], profile: str) -> list[str]:
    """The profile of each log, detected from its IDs with --profile auto; bad logs are exit 2."""
    from fs_ecu.logs.decode.detect import check_profile, detect_profile
    from fs_ecu.logs.decode.frames import LogFormatError
    from fs_ecu.logs.decode.sniff import check_input
    from fs_ecu.logs.formats import is_drive_csv

    out = []
    for log in logs:
        try:
            check_input(log, accept=("drive", "can"))
            if is_drive_csv(log):
                out.append("fs_ecu" if profile == "auto" else profile)  # a time series: no profile used
            elif profile == "auto":
                out.append(detect_profile(log))
            else:
                check_profile(log, profile)
                out.append(profile)
        except LogFormatError as exc:
            raise UsageError(str(exc)) from None
    return out


def cmd_decode(args: argparse.Namespace) -> int:
    from fs_ecu.dask_scheduler import SchedulerError
    from fs_ecu.logs.decode import decode_many
    from fs_ecu.logs.decode.fleet import DecodeFailed, plan_outputs

    if args.drive_id is not None and args.format != "parquet":
        raise UsageError("--drive-id names a partition of a Parquet dataset: use it with --format parquet")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise UsageError(f"--rate must be a number > 0, got {args.rate}")
    out = _decode_output(args.logs, args.out, args.format)
    try:
        pairs = plan_outputs(args.logs, out, args.format, args.drive_id)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    inputs = {Path(log).resolve() for log in args.logs}
    for _, target in pairs:
        if Path(target).resolve() in inputs:
            raise UsageError(f"-o {args.out}: the output {target} would replace an input log")
    profiles = _decode_profiles(args.logs, args.profile)
    if not args.quiet:
        names = sorted(set(profiles))
        print(f"fs-ecu decode: {len(pairs)} log(s), profile {', '.join(names)}"
              f"{' (detected)' if args.profile == 'auto' else ''} -> {out}", file=sys.stderr, flush=True)

    def progress(res: dict, done: int, total: int) -> None:
        if res.get("skipped"):
            print(f"[{done}/{total}] {res['source']} -> {res['output']}: already in the dataset, skipped", flush=True)
            return
        rej = res.get("rejected_total") or 0
        fps = res.get("frames_per_second")
        print(f"[{done}/{total}] {res['source']} -> {res['output']}: {res.get('frames')} frames, "
              f"{res.get('rows')} rows, {rej} rejected {dict(res.get('rejected') or {})}"
              + (f", {fps:,} frames/s" if fps else ""), flush=True)
        for w in res.get("warnings") or ():
            print(f"fs-ecu decode: warning: {res['source']}: {w}", file=sys.stderr, flush=True)

    try:
        results = decode_many(args.logs, out, profile=profiles, fmt=args.format, rate_hz=args.rate,
                              workers=args.workers, scheduler=args.scheduler, progress=progress,
                              progress_every_s=0.0 if args.quiet else 5.0, drive_id=args.drive_id)
    except (DecodeFailed, SchedulerError) as exc:
        raise UsageError(str(exc), code=2 if exc.bad_input else 1) from None
    except RuntimeError as exc:  # --scheduler without dask.distributed
        raise UsageError(str(exc)) from None
    if args.plot and args.format == "parquet":
        raise UsageError("--plot draws a figure beside a .csv/.npz output; plot a dataset with fs-ecu overlay")
    if args.plot:
        from fs_ecu.logs.decode import load_series
        from fs_ecu.logs.decode.plot import plot_series

        for res in results:
            cols, _ = load_series(res["output"])
            png = plot_series(cols, Path(res["output"]).with_suffix(".png"), title=Path(res["source"]).name)
            print(f"figure: {png}")
    return 0


def _overlay_data(paths: list[str], profile: str) -> list:
    """The DATA files as DataSets; a missing, empty or header-only file is exit 2."""
    from fs_ecu.logs.decode.dataset import is_dataset
    from fs_ecu.logs.decode.frames import LogFormatError
    from fs_ecu.logs.decode.sniff import check_input
    from fs_ecu.logs.overlay import load_data

    try:
        for p in paths:
            if Path(p).is_dir():
                if not is_dataset(p):
                    raise UsageError(f"{p}: a folder, but not a decoded dataset (no drive=<id>/part-0.parquet)")
                continue
            check_input(p, accept=("drive", "series", "can"))
        data = load_data(paths, profile=None if profile == "auto" else profile)
    except (LogFormatError, FileNotFoundError, ValueError, OSError) as exc:
        raise UsageError(str(exc)) from None
    for d in data:
        if d.n_rows == 0:
            raise UsageError(f"{d.name}: no data rows (only a header?); nothing to overlay")
    if not any(d.gap.size for d in data):
        rows = sum(d.n_rows for d in data)
        raise UsageError(f"no state with a valid lead and ego speed in {', '.join(d.name for d in data)} "
                         f"({rows} rows, all without); nothing to overlay")
    return data


def cmd_overlay(args: argparse.Namespace) -> int:
    from fs_ecu.logs.overlay import DEFAULT_SPEEDS, format_report, overlay_report, write_json
    from fs_ecu.logs.overlay_plot import plot_overlay
    from fs_ecu.model.table import SafetyTable, TableError, resolve_table

    speeds = tuple(args.speeds) if args.speeds else DEFAULT_SPEEDS
    if not all(math.isfinite(s) and s >= 0 for s in speeds):
        raise UsageError(f"--speeds must be finite numbers >= 0, got {list(speeds)}")
    if not (math.isfinite(args.band) and args.band > 0):
        raise UsageError(f"--band must be > 0, got {args.band}")
    if args.worst < 0:
        raise UsageError(f"--worst must be >= 0, got {args.worst}")
    check_figure_file(args.out, "-o")
    if args.json:
        check_output_file(args.json, "--json")
    try:
        tables = [SafetyTable.load(resolve_table(t)) for t in args.table]
    except TableError as exc:
        raise UsageError(f"cannot use table: {exc}") from None
    data = _overlay_data(args.data, args.profile)
    rep = overlay_report(tables, data, speeds, band=args.band, worst=args.worst)
    # files first, so a closed stdout (`| head`) cannot lose them
    js = write_json(rep, args.json) if args.json else None
    png = plot_overlay(tables, data, args.out, speeds, band=args.band)
    print(format_report(rep))
    print(f"figure: {png}")
    if js:
        print(f"report: {js}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """`python -m fs_ecu.logs.cli decode|overlay ...` (the same commands without fs_ecu.cli)."""
    parser = argparse.ArgumentParser(prog="fs-ecu")
    register(parser.add_subparsers(dest="command", required=True))
    return run_cli("fs-ecu", parser, argv)


if __name__ == "__main__":
    sys.exit(main())
