"""One sweep point: build and certify its table, measure it, replay the real drives with it, write the record.

Why a module of its own: this is the Dask task. It runs in a worker process,
takes only picklable values (the spec, the point, paths) and leaves exactly
two files, `points/<key>.npz` (the table, written atomically by build_table)
and `points/<key>.json` (written atomically last: its presence marks the point
done, so a killed sweep resumes by skipping the points that have one). A
design that cannot be built or measured is recorded with its error
(status 'failed') instead of raising, so the other points go on.

The certificate (offline_reach.certify.core, docs/certify.md) is computed here, not
by build_table, because the point also wants the share of the real drives'
states inside W, which needs the drives build_table does not see. The rule is
build's: only a table that passed verification is certified. The certified
table is what the npz holds and what the HIL replay's guard reads.
"""

from __future__ import annotations

import json
import math
import os
import time
import traceback
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.atomic import atomic_output
from fs_ecu.model.certificate import assumption_mismatches, set_aside_note

from offline_reach.sweep.spec import Point, SweepSpec, point_config

__all__ = ["run_point", "point_paths", "read_point", "drive_files", "HIL_KEYS", "CERT_KEYS"]

#: the HIL figures of a point (summed or pooled over the drives; see _pool)
HIL_KEYS = ("min_time_headway_s", "share_headway_below_1.0s", "time_below_1s_headway_s", "rms_accel_mps2",
            "rms_jerk_mps3", "engaged_share", "failsafe_events", "guard_overrides", "collisions")

#: the certificate's figures in a point's record (None when the point has no certificate):
#: shares of the HJ safe set (cell centres with V > 0, ego >= 1 m/s) inside W and allowing the
#: FollowerStopper, W beyond the HJ set (per HJ cell), the drives' states inside W, iterations, time
CERT_KEYS = ("cert_in_W", "cert_fs_allowed", "cert_W_outside_hj", "cert_data_in_W", "cert_data_fs",
             "cert_iterations", "cert_wall_s")


def point_paths(out_dir: str | Path, key: str) -> tuple[Path, Path]:
    folder = Path(out_dir) / "points"
    return folder / f"{key}.npz", folder / f"{key}.json"


def read_point(path: str | Path) -> dict[str, Any] | None:
    """A point record, or None when it is missing or unreadable (then it is computed again)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def drive_files(data_dir: str | Path | None) -> list[Path]:
    """The real drives (`*_1hz.csv`) in data_dir; none when it is not given or absent."""
    if data_dir is None or not Path(data_dir).is_dir():
        return []
    return sorted(Path(data_dir).glob("*_1hz.csv"))


def _safe_metrics(table: Any) -> dict[str, Any]:
    safe = table.value > 0
    box = float(np.prod([a[-1] - a[0] for a in (table.gap, table.rel_speed, table.ego_speed)]))
    return {"safe_share": float(safe.mean()), "safe_volume": float(safe.mean() * box)}


def _pool(per_drive: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Sweep figures over all drives: min of minima, sums of counts, time-weighted RMS."""
    def vals(k: str) -> list[float]:
        return [float(m[k]) for m in per_drive if m.get(k) is not None]

    w = [float(m.get("time_with_lead_s") or 0.0) for m in per_drive]
    out: dict[str, Any] = {}
    hw = vals("min_time_headway_s")
    out["min_time_headway_s"] = min(hw) if hw else None
    below = [float(m.get("share_headway_below_1.0s") or 0.0) * wi for m, wi in zip(per_drive, w)]
    out["time_below_1s_headway_s"] = round(sum(below), 1)
    out["share_headway_below_1.0s"] = sum(below) / sum(w) if sum(w) > 0 else None
    dur = [float(m.get("duration_s") or 1.0) for m in per_drive]
    for k in ("rms_accel_mps2", "rms_jerk_mps3", "engaged_share"):
        pairs = [(float(m[k]), d) for m, d in zip(per_drive, dur) if m.get(k) is not None]
        if k == "engaged_share":          # a share: duration-weighted mean, not RMS
            out[k] = sum(v * d for v, d in pairs) / sum(d for _, d in pairs) if pairs else None
        else:
            out[k] = math.sqrt(sum(v * v * d for v, d in pairs) / sum(d for _, d in pairs)) if pairs else None
    for k in ("failsafe_events", "guard_overrides", "collisions"):
        out[k] = int(sum(int(m.get(k) or 0) for m in per_drive))
    return out


def _replay(cfg: Any, table: Any, drives: Sequence[Path], max_drive_s: float | None) -> dict[str, Any]:
    from hil.drives import load_drive
    from hil.harness import EcuSetup, run_replay
    from hil.metrics import replay_metrics

    setup = EcuSetup(cfg.ecu, table, False, f"sweep table {table.source}")
    per = []
    for path in drives:
        drive = load_drive(f"{path}@0:{max_drive_s}" if max_drive_s else path)
        res = run_replay(drive, setup, label=path.stem)
        m = replay_metrics(res, drive)
        m["duration_s"] = float(res.sim_s)
        per.append({k: m.get(k) for k in HIL_KEYS + ("time_with_lead_s", "duration_s")})
    return {"hil": _pool(per), "hil_per_drive": {p.stem: m for p, m in zip(drives, per)}}


def _data_share(table: Any, drives: Sequence[Any]) -> dict[str, Any]:
    from offline_reach.data.fractions import fractions
    f = fractions(table, drives)
    return {"data_inside": f.inside, "data_inside_on_grid": f.on_grid_inside, "data_off_grid": f.off_grid,
            "data_states": f.n_states}


def _certify(table: Any, drives: Sequence[Any]) -> tuple[Any, dict[str, Any]]:
    """(the table with its certificate attached, the record's certificate figures) (see CERT_KEYS)."""
    from offline_reach.certify.report import run_certify
    run = run_certify(table, drives=drives)
    m, cov, d = run.result.meta, run.coverage, run.drives
    rec = {"cert_in_W": cov["in_W"], "cert_fs_allowed": cov["fs_allowed"], "cert_W_outside_hj": cov["W_outside_hj"],
           "cert_data_in_W": d["in_W"] if d else None, "cert_data_fs": d["fs"] if d else None,
           "cert_iterations": int(m["iterations"]), "cert_wall_s": float(m["wall_s"]["total"]),
           "certificate": {"method": m["method"], "hj_cells": cov["hj_cells"], "cells": m["summary"],
                           "wall_s": m["wall_s"], "data_states": d["states"] if d else None,
                           "data_fallback_only": d["fallback_only"] if d else None}}
    return run.table, rec


def run_point(spec: SweepSpec, point: Point, out_dir: str, data_dir: str | None, run_id: str,
              numba_threads: int | None = None) -> dict[str, Any]:
    """Compute one point and write its record (see the module doc); returns the record."""
    if numba_threads:
        import numba
        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    t0 = time.monotonic()
    npz, js = point_paths(out_dir, point.key)
    npz.parent.mkdir(parents=True, exist_ok=True)
    rec: dict[str, Any] = {"key": point.key, "values": point.values, "params": point.params,
                           "blocks": point.blocks, "settings": spec.settings_meta(), "run_id": run_id,
                           "pid": os.getpid(), "notes": []}
    rec.update(dict.fromkeys(CERT_KEYS), certificate=None)
    try:
        from offline_reach.tables.build import BuildSettings, build_table
        from offline_reach.data.fractions import load_drive
        cfg = point_config(spec, point)
        b = spec.build
        built = build_table(cfg, npz, BuildSettings(verify_samples=int(b["verify_samples"]), rounds=int(b["rounds"]),
                                                    samples_per_round=int(b["samples_per_round"]), keep_failed=True,
                                                    certify=False), quiet=True)
        ver = built.verification or {}
        table = built.table
        rec.update(_safe_metrics(table), verified=bool(built.passed), excess_max=ver.get("excess_max"),
                   n_false_safe=ver.get("n_false_safe"), conservatism=ver.get("conservatism"),
                   steps_wall_s=built.steps_wall_s, table=npz.name)
        drives = drive_files(data_dir)
        loaded = [load_drive(p) for p in drives]
        if b["certify"] and built.passed:
            try:
                table, cert = _certify(table, loaded)
            except ValueError as exc:       # a loop certify cannot handle: said, as fs-reach build does
                rec["notes"].append(f"certify skipped: {exc}")
            else:
                rec.update(cert)
                table.save(npz)             # atomic; the JSON (written last) still marks the point done
        elif b["certify"]:
            rec["notes"].append("verification failed: no certificate (as fs-reach build)")
        if drives:
            rec.update(_data_share(table, loaded))
            # the guard of the replay uses the certificate when the table has one and the replayed loop
            # is covered by its assumptions (fs_ecu.ecu.guard); a set-aside one is said, not hidden
            table_cert = table.certificate()
            mismatches = assumption_mismatches(table_cert, cfg.ecu) if table_cert is not None else []
            rec["hil_certified"] = table_cert is not None and not mismatches
            if mismatches:
                rec["notes"].append("HIL replay uncertified: " + set_aside_note(mismatches))
            rec.update(_replay(cfg, table, drives, spec.hil.get("max_drive_s")))
        else:
            rec["notes"].append(f"no real drives (*_1hz.csv) in {data_dir}: data share and HIL replay skipped")
        rec["status"] = "ok"
    except Exception as exc:  # a failed design is a result too: record it, the sweep goes on
        rec.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc(limit=6))
    rec["wall_s"] = round(time.monotonic() - t0, 2)
    with atomic_output(js, "w", encoding="utf-8") as fh:
        json.dump(rec, fh, indent=1, sort_keys=True, allow_nan=True, default=float)
        fh.write("\n")
    return rec
