"""fs-reach show: the figure of a table (and of its certificate)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from fs_ecu.cli_paths import check_figure_file
from fs_ecu.model.certificate import Certificate, decode_mask
from fs_ecu.model.table import SafetyTable, TableError
from offline_reach.data.cli import load_drives
from offline_reach.data.fractions import pooled_states
from offline_reach.cli_common import EXIT_OK, InputError, load_table


def _cmd_show(a: argparse.Namespace) -> int:
    from offline_reach.show.figure import SLICE_SPEEDS, accel_slice, save_figure
    check_figure_file(a.output, "-o")
    table = load_table(a.table)
    layer = None
    if table.ndim == 4:
        try:
            layer = lag_certificate_layer(table, a.accel)
            table = accel_slice(table, a.accel)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        print(f"4-D table: the view at actual acceleration {a.accel:g} m/s^2 (--accel)")
    lowest = float(table.gap[0])
    if a.gap_max is not None and not (math.isfinite(a.gap_max) and a.gap_max > lowest):
        raise InputError(f"--gap-max must be a number above the table's lowest gap {lowest:g} m, got {a.gap_max}")
    data = None
    if a.data:
        drives = load_drives(a.data)
        data = pooled_states(drives)[:3]
    # a certificate adds the W row; a table without one keeps the HJ figure (and says so)
    try:
        cert = layer if layer is not None else table.certificate()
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


def lag_certificate_layer(table: SafetyTable, accel: float) -> Certificate | None:
    """The cells of a 4-D table's certificate behind the actuator whose accel interval holds `accel`, as a
    3-D certificate for the W panels (None without one)."""
    rec = table.meta.get("certificate")
    if not isinstance(rec, dict) or "lag_fallback_bound" not in rec or table.ego_accel is None:
        return None
    mask = decode_mask(rec)
    aa = table.ego_accel
    q = int(np.clip(np.searchsorted(aa, accel, side="right") - 1, 0, aa.size - 2))
    veh, dist = table.meta["vehicle"], table.meta["disturbance"]
    return Certificate(tuple(float(x) for x in table.gap), tuple(float(x) for x in table.rel_speed),
                       tuple(float(x) for x in table.ego_speed), np.ascontiguousarray(mask[..., q]),
                       dict(rec["meta"]), float(veh["u_min"]), float(veh["u_max"]), float(dist["d_min"]),
                       float(dist["d_max"]))


def register(sub: argparse._SubParsersAction) -> None:
    """Add this room's commands to fs-reach."""
    s = sub.add_parser("show", help="PNG: 3-D boundary view and 2-D slices at ego 5..30 m/s; "
                                    "with a certificate, slices of W too")
    s.add_argument("table", help="table path or shipped name")
    s.add_argument("-o", "--output", required=True, help="PNG to write")
    s.add_argument("--data", nargs="*", help="driving-data CSVs to overlay on the slices")
    s.add_argument("--gap-max", type=float, default=None, help="top of the gap axis in the plots (m)")
    s.add_argument("--accel", type=float, default=0.0,
                   help="4-D tables: the actual acceleration (m/s^2) the view is cut at (default 0)")
    s.set_defaults(func=_cmd_show)
