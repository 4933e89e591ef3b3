"""`fs-ecu decode` and `fs-ecu overlay` (registered by fs_ecu.cli via ``register(subparsers)``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register", "cmd_decode", "cmd_overlay"]


def register(subparsers: Any) -> None:
    d = subparsers.add_parser(
        "decode", help="decode CAN logs into gap / rel_speed / ego_speed time series",
        description="Decode recorded CAN logs (candump -L .log, .asc, .blf, .csv, .trc, .gz; or a drive CSV) "
                    "into a time series (CSV or .npz, plus a JSON summary beside each output).")
    d.add_argument("logs", nargs="+", metavar="LOG")
    d.add_argument("-o", "--out", required=True,
                   help="output file (.csv/.npz) for one log, else a folder (one output per log)")
    d.add_argument("--profile", default="toyota_rav4_tssp", choices=("fs_ecu", "toyota_rav4_tssp"))
    d.add_argument("--format", choices=("csv", "npz"), default=None, help="output format in folder mode (default csv)")
    d.add_argument("--rate", type=float, default=20.0, help="rows per second of the output grid (default 20)")
    d.add_argument("--workers", type=int, default=None, help="local processes (default: one per CPU)")
    d.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="decode on this dask.distributed scheduler (e.g. tcp://host:8786) instead of locally")
    d.add_argument("--quiet", action="store_true", help="no progress lines for long logs")
    d.add_argument("--plot", action="store_true", help="also draw <output>.png (gap, speeds, lead source)")
    d.set_defaults(func=cmd_decode)

    o = subparsers.add_parser(
        "overlay", help="overlay driving data on the safe sets of safety tables",
        description="Plot the V = 0 slices of each table per ego speed with the data points, and report the "
                    "fraction of points inside each safe set (printed, and as JSON with --json).")
    o.add_argument("data", nargs="+", metavar="DATA",
                   help="decoded series (.csv/.npz), drive CSVs, or raw logs (with --profile)")
    o.add_argument("--table", action="append", required=True, metavar="T.npz", help="a safety table (repeatable)")
    o.add_argument("-o", "--out", required=True, help="figure (.png)")
    o.add_argument("--json", default=None, metavar="OUT", help="write the report as JSON")
    o.add_argument("--speeds", type=float, nargs="+", default=None, help="panel ego speeds, m/s (default 5 10 .. 30)")
    o.add_argument("--band", type=float, default=1.0, help="half-width of each speed band, m/s (default 1)")
    o.add_argument("--worst", type=int, default=10, help="number of worst points to report (default 10)")
    o.add_argument("--profile", default=None, choices=("fs_ecu", "toyota_rav4_tssp"),
                   help="decode raw CAN logs given as DATA with this profile")
    o.set_defaults(func=cmd_overlay)


def cmd_decode(args: argparse.Namespace) -> int:
    from .logdecode import decode_many
    from .logdecode.frames import LogFormatError

    if args.workers is not None and args.workers < 1:
        print("fs-ecu decode: --workers must be >= 1", file=sys.stderr)
        return 2

    def progress(res: dict, done: int, total: int) -> None:
        rej = res.get("rejected_total") or 0
        fps = res.get("frames_per_second")
        print(f"[{done}/{total}] {res['source']} -> {res['output']}: {res.get('frames')} frames, "
              f"{res.get('rows')} rows, {rej} rejected {dict(res.get('rejected') or {})}"
              + (f", {fps:,} frames/s" if fps else ""), flush=True)
        for w in res.get("warnings") or ():
            print(f"fs-ecu decode: warning: {res['source']}: {w}", file=sys.stderr, flush=True)

    try:
        results = decode_many(args.logs, args.out, profile=args.profile, fmt=args.format, rate_hz=args.rate,
                    workers=args.workers, scheduler=args.scheduler, progress=progress,
                    progress_every_s=0.0 if args.quiet else 5.0)
    except (FileNotFoundError, ValueError, LogFormatError, RuntimeError, OSError) as exc:
        print(f"fs-ecu decode: {exc}", file=sys.stderr)
        return 1
    if args.plot:
        from .logdecode import load_series
        from .logdecode.plot import plot_series

        for res in results:
            cols, _ = load_series(res["output"])
            png = plot_series(cols, Path(res["output"]).with_suffix(".png"), title=Path(res["source"]).name)
            print(f"figure: {png}")
    return 0


def cmd_overlay(args: argparse.Namespace) -> int:
    from .overlay import DEFAULT_SPEEDS, format_report, load_data, overlay_report, write_json
    from .overlay_plot import plot_overlay
    from .table import SafetyTable, TableError

    speeds = tuple(args.speeds) if args.speeds else DEFAULT_SPEEDS
    try:
        tables = [SafetyTable.load(t) for t in args.table]
        data = load_data(args.data, profile=args.profile)
    except (TableError, FileNotFoundError, ValueError, OSError) as exc:
        print(f"fs-ecu overlay: {exc}", file=sys.stderr)
        return 1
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
    """`python -m fs_ecu.cli_logs decode|overlay ...` (the same commands without fs_ecu.cli)."""
    parser = argparse.ArgumentParser(prog="fs-ecu")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
