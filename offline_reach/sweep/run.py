"""`fs-reach sweep`: run a design sweep's points as Dask tasks, resumably; write the summary and plots.

Why Dask: a point is minutes of independent work (solve, tighten, verify, certify,
HIL replays), the natural unit of a task. By default a LocalCluster of
`workers` processes (one thread each) runs them; with `scheduler` they go to
an existing dask.distributed cluster (`tcp://host:8786`, as `fs-ecu
decode --scheduler`), whose workers must have fs-ecu installed and see
`out_dir` and `data_dir` (a shared filesystem).

Threads: each point's simulations are numba-parallel. On a LocalCluster each
worker gets NUMBA_NUM_THREADS = cores // workers (so workers x threads =
cores, no oversubscription); on a remote cluster set NUMBA_NUM_THREADS in the
workers' environment (or pass numba_threads, applied with
numba.set_num_threads in every task).

Resume: a point is done when `points/<key>.json` exists with the same
settings (grid, horizon, sample counts, certificate method); those are skipped, so a killed
sweep picks up where it stopped. Failed points are recorded and not retried
unless retry_failed.
"""

from __future__ import annotations

import csv
import os
import signal
import threading
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from fs_ecu.model.atomic import atomic_output

from offline_reach.cli_common import NOTHING_CHANGED, Interrupted, Terminated
from offline_reach.sweep.point import CERT_KEYS, HIL_KEYS, point_paths, read_point, run_point
from offline_reach.sweep.spec import SweepSpec

__all__ = ["SweepResult", "run_sweep", "write_summary", "pending_points", "SUMMARY_COLUMNS"]

SUMMARY_COLUMNS = ("key", "status", "verified", "safe_share", "safe_volume", "data_inside", "data_inside_on_grid",
                   "conservatism", "excess_max", "n_false_safe") + CERT_KEYS + HIL_KEYS + ("wall_s", "error")


@dataclass
class SweepResult:
    records: list[dict[str, Any]]               # every point of the spec, in spec order
    computed: list[str]                         # keys computed by this run
    skipped: list[str]                          # keys found done
    summary: Path
    plots: list[Path] = field(default_factory=list)
    dashboard: str | None = None

    @property
    def failed(self) -> list[str]:
        return [r["key"] for r in self.records if r.get("status") != "ok"]


def pending_points(spec: SweepSpec, out_dir: str | Path, retry_failed: bool = False) -> tuple[list, list]:
    """(points to compute, keys already done) for this spec in out_dir."""
    todo, done, seen = [], [], set()
    want = spec.settings_meta()
    for p in spec.points():
        if p.key in seen:                      # two axis combinations giving one closed loop
            continue
        seen.add(p.key)
        rec = read_point(point_paths(out_dir, p.key)[1])
        if rec is not None and rec.get("settings") == want and (rec.get("status") == "ok" or not retry_failed):
            done.append(p.key)
        else:
            todo.append(p)
    return todo, done


def _client(workers: int | None, scheduler: str | None) -> Any:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError("fs-reach sweep needs dask.distributed: pip install 'fs-ecu[fleet]'") from None
    if scheduler:
        from fs_ecu.dask_scheduler import dask_client
        return dask_client(scheduler)
    n = max(1, workers or min(2, os.cpu_count() or 1))
    threads = str(max(1, (os.cpu_count() or 1) // n))
    # the worker processes start with SIGINT ignored (inherited through exec): a terminal's Ctrl-C reaches
    # the whole process group, and each worker would print its own traceback; the sweep stops them itself
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               env={"NUMBA_NUM_THREADS": threads}, silence_logs=40)
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
    return Client(cluster)


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, data_dir: str | Path | None = None,
              workers: int | None = None, scheduler: str | None = None, numba_threads: int | None = None,
              retry_failed: bool = False, plots: bool = True, quiet: bool = False,
              say: Callable[[str], None] = print) -> SweepResult:
    """Compute the spec's pending points on Dask, then write summary.csv (and the plots)."""
    out = Path(out_dir)
    created = [d for d in (out, out / "points") if not d.exists()]   # removed again if Ctrl-C leaves them empty
    (out / "points").mkdir(parents=True, exist_ok=True)
    todo, done = pending_points(spec, out, retry_failed)
    run_id = uuid.uuid4().hex[:12]
    n_all = len(todo) + len(done)
    say(f"[sweep] {spec.name}: {n_all} points ({len(done)} done, {len(todo)} to compute), grid {spec.base.grid.n}, "
        f"horizon {spec.base.horizon_s} s -> {out}")
    if data_dir is None or not Path(data_dir).is_dir():
        say(f"[sweep] note: no driving data folder ({data_dir}): data share and HIL replay are skipped")
    computed: list[str] = []
    dashboard = None
    if todo:
        try:
            dashboard = _compute(spec, todo, out, data_dir, run_id, workers, scheduler, numba_threads, quiet, say,
                                 computed)
        except KeyboardInterrupt as exc:
            raise _interrupted(todo, out, run_id, created, exc) from None
        except BaseException:
            _remove_empty(created)
            raise
    records = [r for r in (read_point(point_paths(out, k)[1]) for k in _keys(spec)) if r is not None]
    summary = write_summary(spec, records, out / "summary.csv")
    result = SweepResult(records, computed, done, summary, dashboard=dashboard)
    if plots:
        from offline_reach.sweep.plots import plot_sweep
        result.plots = plot_sweep(spec, records, out)
    say(f"[sweep] wrote {summary} ({len(records)} points, {len(result.failed)} failed)"
        + "".join(f"\n[sweep] wrote {p}" for p in result.plots))
    return result


def _compute(spec: SweepSpec, todo: list, out: Path, data_dir: str | Path | None, run_id: str, workers: int | None,
             scheduler: str | None, numba_threads: int | None, quiet: bool, say: Callable[[str], None],
             computed: list[str]) -> str | None:
    """Run the pending points on Dask; each finished key goes into `computed`. Returns the dashboard link."""
    client = _client(workers, scheduler)
    try:
        dashboard = client.dashboard_link
        say(f"[sweep] dask dashboard: {dashboard}")
        dd = None if data_dir is None else str(data_dir)
        futures = [client.submit(run_point, spec, p, str(out), dd, run_id, numba_threads, pure=False,
                                 key=f"point-{p.key}-{run_id}") for p in todo]
        by_key = {f.key: p for f, p in zip(futures, todo)}
        from distributed import as_completed
        from tqdm import tqdm
        with tqdm(total=len(futures), desc="[sweep] points", disable=quiet, unit="pt") as bar:
            for fut in as_completed(futures):
                p = by_key[fut.key]
                try:
                    rec = fut.result()
                except Exception as exc:      # the worker died: record it here
                    rec = _lost(spec, p, out, run_id, exc)
                computed.append(p.key)
                bar.update(1)
                if rec.get("status") != "ok":
                    bar.write(f"[sweep] point {p.key} {p.values} failed: {rec.get('error')}")
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
    return dashboard


def _interrupted(todo: list, out: Path, run_id: str, created: list[Path], exc: KeyboardInterrupt) -> Interrupted:
    """After Ctrl-C / SIGTERM (the workers are stopped): drop what unfinished points left, say what is kept.

    A point is finished when its JSON of this run is written (written last, atomically; a worker may
    finish one the loop had not collected yet); a table (npz) of any other point of this run is a part
    of the interrupted work and is removed, as are atomic writers' temp files.
    """
    kept = 0
    for p in todo:
        npz, js = point_paths(out, p.key)
        rec = read_point(js)
        if rec is not None and rec.get("run_id") == run_id:
            kept += 1
        elif rec is None:
            npz.unlink(missing_ok=True)
    for tmp in (out / "points").glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    _remove_empty(created)
    note = (f"{kept} finished point(s) kept in {out / 'points'} (the same command resumes); no unfinished "
            f"point left" if kept else NOTHING_CHANGED)
    return Interrupted(note, terminated=isinstance(exc, Terminated))


def _remove_empty(created: list[Path]) -> None:
    """The folders this run created, innermost first, where nothing is in them."""
    for d in reversed(created):
        try:
            d.rmdir()
        except OSError:   # not empty (kept points) or gone
            pass


def _keys(spec: SweepSpec) -> list[str]:
    return list(dict.fromkeys(p.key for p in spec.points()))


def _lost(spec: SweepSpec, point: Any, out: Path, run_id: str, exc: BaseException) -> dict[str, Any]:
    import json
    rec = {"key": point.key, "values": point.values, "params": point.params, "blocks": point.blocks,
           "settings": spec.settings_meta(), "run_id": run_id, "status": "failed",
           "error": f"task lost: {type(exc).__name__}: {exc}"}
    with atomic_output(point_paths(out, point.key)[1], "w", encoding="utf-8") as fh:
        json.dump(rec, fh, indent=1, sort_keys=True)
    return rec


def write_summary(spec: SweepSpec, records: list[dict[str, Any]], path: Path) -> Path:
    """One CSV row per point: the swept values, the absolute parameters, the figures."""
    labels = [a.label for a in spec.axes]
    params = [a.key for a in spec.axes if a.offset_from]
    header = labels + params + list(SUMMARY_COLUMNS)
    with atomic_output(path, "w", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in records:
            hil = r.get("hil", {})
            row = [r["values"].get(k) for k in labels] + [r["params"].get(k) for k in params]
            row += [hil.get(c, r.get(c)) if c in HIL_KEYS else r.get(c) for c in SUMMARY_COLUMNS]
            w.writerow(["" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for v in row])
    return path
