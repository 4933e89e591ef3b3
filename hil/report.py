"""The comparison report: human vs original FollowerStopper vs modified, as a table and JSON.

Which original: ``original_distance`` by default. Both original profiles run
the same controller (h = 0); they differ in the criterion their guard table
certifies. Under the distance criterion the paper finds the original
FollowerStopper safe (sec. IV), so its guard has no reason to intervene and
the column shows the controller's own following behaviour, which is what the
paper's comparison figures show. Under the headway criterion the original is
*not* safe (sec. V): its guard would keep overriding it with fallback
braking, and the column would measure the guard rather than the controller.
``--original original_headway`` runs that variant.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

from fs_ecu.logs.drive import Drive
from fs_ecu.model.atomic import atomic_output

from .comparison import Comparison
from .harness import EcuSetup, ReplayOptions, ReplayResult, actuator_note, resolve_ecu, run_replay, sensor_note
from .lead import LeadTrajectory
from .metrics import PANDA_KEYS, human_metrics, replay_metrics

__all__ = ["run_comparison", "resolve_columns", "format_table", "write_report", "report_file", "ROWS",
           "Comparison"]

# names write_report puts in its folder (the folder is replaced as a whole, see hil.cli)
REPORT_FILES = ("metrics.json", "report.txt", "overview.png", "excerpt_low_speed.png", "excerpt_high_speed.png",
                "headway_vs_speed.png")


def report_file(name: str) -> bool:
    """True for a file name a report folder holds."""
    return name in REPORT_FILES


def _is_modified(setup: EcuSetup) -> bool:
    return any(float(h) != 0.0 for h in getattr(setup.config.controller, "h", (0.0,)))


def resolve_columns(modified: str = "paper", original: str | None = "original_distance", *,
                    table: str | None = "default", original_table: str | None = "default",
                    allow_unverified: bool | None = None,
                    cmd_rate_hz: float | None = None) -> list[tuple[str, EcuSetup]]:
    """Load every column's profile and table before any simulation (bad input fails in a second).

    Keys say what runs: 'modified_fs' / 'original_fs' only when the controller is that one
    (h != 0 / h = 0); otherwise 'tested_fs' (the --config column) and 'comparison_fs'.
    """
    cols: list[tuple[str, EcuSetup]] = []
    if original:
        setup = resolve_ecu(original, original_table, allow_unverified=allow_unverified, cmd_rate_hz=cmd_rate_hz)
        cols.append(("comparison_fs" if _is_modified(setup) else "original_fs", setup))
    setup = resolve_ecu(modified, table, allow_unverified=allow_unverified, cmd_rate_hz=cmd_rate_hz)
    cols.append(("modified_fs" if _is_modified(setup) else "tested_fs", setup))
    return cols

# (key, label) in the order of the printed table
ROWS: tuple[tuple[str, str], ...] = (
    ("profile", "profile"),
    ("guard", "guard"),
    ("time_with_lead_s", "time with a lead (s)"),
    ("min_gap_m", "min gap (m)"),
    ("min_time_headway_s", "min time headway (s, v > 5 m/s)"),
    ("share_headway_below_0.4s", "share of time headway < 0.4 s"),
    ("share_headway_below_1.0s", "share of time headway < 1.0 s"),
    ("min_ttc_s", "min time to collision (s)"),
    ("collisions", "collisions"),
    ("collisions_at_acquisition", "  of which at target acquisition"),
    ("targets_behind_deferred", "recorded targets met behind the ego (deferred)"),
    ("guard_overrides", "guard overrides"),
    ("guard_override_time_s", "time in guard override (s)"),
    ("failsafe_events", "fail-safe events"),
    ("engaged_share", "share of time engaged"),
    ("rms_accel_mps2", "RMS accel (m/s^2)"),
    ("rms_jerk_mps3", "RMS jerk (m/s^3)"),
    ("rms_jerk_0-5_mps3", "  at 0-5 m/s"),
    ("rms_jerk_5-15_mps3", "  at 5-15 m/s"),
    ("rms_jerk_15+_mps3", "  at 15+ m/s"),
    ("limit_cycle_share_1_5hz", "accel power in 1-5 Hz (limit cycle)"),
    ("max_decel_mps2", "max decel (m/s^2)"),
    ("mean_speed_mps", "mean speed (m/s)"),
    ("frames_sent", "frames sent"),
    ("frames_received", "frames received (accepted)"),
    ("frames_rejected", "frames rejected"),
    ("frames_lost", "frames lost"),
    ("panda_blocked", "panda: TX blocked"),
    ("panda_invalid_rx", "panda: RX invalid"),
    ("panda_relay_malfunction", "panda: relay malfunction"),
    ("panda_rx_checks_valid_from_s", "panda: RX checks valid from (s)"),
    ("panda_rx_checks_invalid_ticks", "panda: RX-check invalid ticks"),
    ("panda_controls_allowed_share", "panda: controls allowed after engaging"),
    ("panda_controls_allowed_while_cruise_share", "panda: controls allowed while cruise on"),
    ("acc_control_rate_hz", "ACC_CONTROL rate (Hz)"),
    ("acc_control_max_gap_ms", "ACC_CONTROL max gap (ms)"),
    ("sim_per_wall", "replay speed (sim s / wall s)"),
)


def run_comparison(drive: Drive, *, modified: str = "paper", original: str | None = "original_distance",
                   table: str | None = "default", original_table: str | None = "default",
                   allow_unverified: bool | None = None, cmd_rate_hz: float | None = None,
                   options: ReplayOptions | None = None, log_path: str | None = None,
                   say: Callable[[str], None] | None = None,
                   columns: list[tuple[str, EcuSetup]] | None = None) -> Comparison:
    """Replay `drive` against the modified and the original FollowerStopper; add the human.

    `columns` (from :func:`resolve_columns`) replaces the profile/table arguments. `log_path`
    records the bus of the last column (the --config run) only.
    """
    opt = options or ReplayOptions()
    lead = LeadTrajectory(drive)
    say = say or (lambda _m: None)
    if columns is None:
        columns = resolve_columns(modified, original, table=table, original_table=original_table,
                                  allow_unverified=allow_unverified, cmd_rate_hz=cmd_rate_hz)
    results: dict[str, ReplayResult] = {}
    metrics: dict[str, dict[str, Any]] = {"human": human_metrics(drive)}
    tested = columns[-1][0]
    for column, setup in columns:
        say(f"{column}: profile {setup.config.name}, {setup.table_note}")
        if (sn := sensor_note(opt, setup.table)) is not None:
            say(f"{column}: note: {sn}")
        if (an := actuator_note(opt, setup.config)) is not None:
            say(f"{column}: note: {an}")
        run_opt = replace(opt, log_path=log_path) if (log_path and column == tested) else opt
        res = run_replay(drive, setup, run_opt, lead=lead, label=column)
        results[column] = res
        metrics[column] = replay_metrics(res, drive)
        say(f"{column}: {res.sim_s:.0f} s simulated in {res.wall_s:.1f} s wall "
            f"({res.sim_s / max(res.wall_s, 1e-9):.0f}x), {metrics[column]['collisions']} collision(s)")
    return Comparison(drive, results, metrics, opt)


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.3f}".rstrip("0").rstrip(".") if abs(v) < 1e5 else f"{v:.3g}"
    return str(v)


def format_table(cmp: Comparison) -> str:
    cols = list(cmp.metrics)
    head = ["metric"] + cols
    # panda's rows only where a column ran behind a panda
    rows = [[label] + [_cell(cmp.metrics[c].get(key)) for c in cols] for key, label in ROWS
            if key not in PANDA_KEYS or any(cmp.metrics[c].get(key) is not None for c in cols)]
    # the guard note is long: print it below the table instead
    rows = [r for r in rows if r[0] != "guard"]
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    lines = [f"drive: {cmp.drive.name} ({cmp.drive.duration:.0f} s, {cmp.drive.source})"]
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    for c in cols:
        note = cmp.metrics[c].get("guard")
        if note:
            lines.append(f"{c}: {note}")
    hw = {c: cmp.metrics[c].get("median_headway_by_speed_s", {}) for c in cols}
    bins = list(next(iter(hw.values())).keys()) if hw else []
    if bins:
        lines.append("median time headway (s) by ego speed:")
        lines.append("  " + "speed".ljust(12) + "".join(c.rjust(14) for c in cols))
        for b in bins:
            lines.append("  " + b.ljust(12) + "".join(_cell(hw[c].get(b)).rjust(14) for c in cols))
    return "\n".join(lines)


def write_report(cmp: Comparison, out_dir: str | Path, *, plots: bool = True,
                 windows: dict[str, tuple[float, float]] | None = None) -> dict[str, Path]:
    """metrics.json, report.txt and (optionally) the PNG plots in `out_dir`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    texts = {"metrics": ("metrics.json", json.dumps(_finite(cmp.as_json()), indent=1, default=_json_default,
                                                   allow_nan=False)),
             "report": ("report.txt", format_table(cmp))}
    for key, (name, text) in texts.items():
        with atomic_output(out / name, "w", encoding="utf-8") as fh:   # a reader never sees half a report
            fh.write(text + "\n")
        paths[key] = out / name
    if plots:
        from .plots import plot_comparison
        paths.update(plot_comparison(cmp, out, windows=windows))
    return paths


def _finite(o: Any) -> Any:
    """Strict JSON: non-finite floats become null."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def _json_default(o: Any) -> Any:
    try:
        import numpy as np
        if isinstance(o, np.generic):
            return o.item()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
