"""`fs-ecu identify LOG`: the car's actuator from a bus log of the maneuvers, as the profile's block.

Prints ``vehicle.actuator`` as YAML (``-o FILE`` also writes it); ``--out DIR`` writes the report
(:mod:`fs_ecu.logs.identify.report`). Exit 2, one line: no such log, no request or no response in
it, no maneuver, too little excitation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from fs_ecu.cli_paths import check_output_file, check_output_folder
from fs_ecu.cli_runner import UsageError
from fs_ecu.vehicles import vehicle_names

__all__ = ["REPORT_NAMES", "block_yaml", "cmd_identify", "identify_log", "register"]


def _is_report_file(name: str) -> bool:
    return name in ("report.md", "identify.json") or name.endswith(".png")


REPORT_NAMES = _is_report_file


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "identify", help="fit the car's actuator (lag, dead time) to a log of the maneuvers",
        description="Fit the actuator model (a first-order lag tau_a behind a dead time theta) to the request "
                    "and the measured speed in a bus log of `fs-ecu maneuvers` / `fs-hil maneuvers` (any "
                    "python-can log, or a libpanda CSV), and print the profile's vehicle.actuator block.")
    p.add_argument("log", metavar="LOG")
    p.add_argument("--config", default=None, metavar="PROFILE_OR_YAML",
                   help="the profile the car ran (its velocity law's tau turns our DBC's SPEED_CMD into the "
                        "request; default: the log's vehicle's profile)")
    p.add_argument("--vehicle", choices=vehicle_names(), default=None,
                   help="whose bus the log is (default: the vehicle whose messages it carries)")
    p.add_argument("-o", "--output", default=None, metavar="FILE", help="also write the YAML block to FILE")
    p.add_argument("--out", default=None, metavar="DIR", help="write the report (PNGs, report.md, identify.json)")
    p.add_argument("--no-plots", action="store_true", help="report without the PNGs")
    p.set_defaults(func=cmd_identify)


def block_yaml(block: dict[str, float], comment: str = "") -> str:
    head = f"# {comment}\n" if comment else ""
    return head + "vehicle:\n  actuator:\n" + "".join(f"    {k}: {v:g}\n" for k, v in block.items())


def identify_log(log: str | Path, config: Any, vehicle: str | None = None) -> tuple[Any, str]:
    """(Identification, vehicle name) of a log (IdentifyError / LogFormatError on bad input)."""
    from fs_ecu.logs.identify.analysis import identify_cuts
    from fs_ecu.logs.identify.log import cut_segments, read_series
    series = read_series(log, config.vehicle, vehicle)
    return identify_cuts(cut_segments(series)), series.vehicle


def cmd_identify(args: argparse.Namespace) -> int:
    from fs_ecu.logs.formats import LogFormatError
    from fs_ecu.logs.identify.fit import IdentifyError
    from fs_ecu.model.atomic import atomic_folder, atomic_output
    from fs_ecu.model.config import ConfigError, load_config
    from fs_ecu.vehicles import default_profile

    log = Path(args.log)
    if not log.is_file():
        raise UsageError(f"{log}: no such log file")
    out = check_output_folder(args.out, "--out", _is_report_file) if args.out else None
    output = check_output_file(args.output, "-o") if args.output else None
    try:
        from fs_ecu.logs.identify.log import read_series
        spec = args.config
        if spec is None:
            # the profile follows the vehicle: find it first with any profile (the request needs its tau)
            probe = read_series(log, load_config("paper").vehicle, args.vehicle)
            spec = default_profile(probe.vehicle)
        config = load_config(spec)
        ident, vehicle = identify_log(log, config, args.vehicle)
    except ConfigError as exc:
        raise UsageError(f"--config: {exc}") from None
    except (IdentifyError, LogFormatError) as exc:
        raise UsageError(str(exc)) from None
    f = ident.fit
    comment = (f"fs-ecu identify {log.name} ({vehicle}, {len(ident.cuts)} runs): tau_a {f.tau:.3f} s, "
               f"theta {f.theta:.3f} s")
    text = block_yaml(ident.block, comment)
    sys.stdout.write(text)
    if ident.directions_differ:
        print("fs-ecu: braking and driving differ; the block is the hull of both (see the report)", file=sys.stderr)
    if output is not None:
        with atomic_output(output, "w", encoding="utf-8") as fh:
            fh.write(text)
    if out is not None:
        from fs_ecu.logs.identify.report import write_report
        with atomic_folder(out) as tmp:
            write_report(ident, tmp, source=log.name, vehicle=vehicle, plots=not args.no_plots)
    return 0
