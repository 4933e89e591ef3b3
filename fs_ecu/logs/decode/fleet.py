"""Decode many logs in parallel: local processes by default, or an existing Dask cluster.

With ``scheduler`` set, the jobs go to a dask.distributed scheduler at that
address (``tcp://host:8786``); dask does the scheduling, retries and data
movement; we only submit one task per log. The workers must have fs-ecu
installed and see the same paths (shared filesystem). Without it, a
``ProcessPoolExecutor`` with ``workers`` processes (default: one per CPU, at
most one per log).
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Sequence
from fs_ecu.dask_scheduler import dask_client
from fs_ecu.model.errors import FsEcuError
from fs_ecu.vehicles import default_log_profile

__all__ = ["decode_one", "decode_many", "plan_outputs", "DecodeFailed"]


class DecodeFailed(FsEcuError, RuntimeError):
    """Some logs failed; `bad_input` is True when every failure was an unreadable or wrong log."""

    def __init__(self, errors: list[str], bad_input: bool) -> None:
        super().__init__(f"{len(errors)} log(s) failed to decode: " + "; ".join(errors))
        self.errors, self.bad_input = errors, bad_input


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent (which stops them), instead of each printing a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def decode_one(log: str, out: str, profile: str, fmt: str | None, rate_hz: float,
               progress_every_s: float = 0.0) -> dict[str, Any]:
    """One job: decode `log` to `out` and return its summary (picklable, small).

    With `progress_every_s` > 0, long logs report progress on stderr (the worker's log on dask).
    """
    import sys
    import time

    from fs_ecu.logs.decode.decode import decode_log

    last = [time.perf_counter()]

    def progress(frames: int, elapsed: float) -> None:
        now = time.perf_counter()
        if progress_every_s > 0 and now - last[0] >= progress_every_s:
            last[0] = now
            print(f"  {Path(log).name}: {frames:,} frames, {frames / max(elapsed, 1e-9):,.0f} frames/s",
                  file=sys.stderr, flush=True)

    if fmt == "parquet":
        from fs_ecu.logs.decode.dataset import PART_FILE
        from fs_ecu.logs.decode.parquet import PartitionExists

        if (Path(out) / PART_FILE).is_file():
            return _skipped(log, out)
        try:
            res = decode_log(log, out, profile=profile, fmt=fmt, rate_hz=rate_hz, progress=progress,
                             extra_meta={"drive": Path(out).name[len("drive="):]})
        except PartitionExists:            # another worker or run published this drive meanwhile
            return _skipped(log, out)
    else:
        res = decode_log(log, out, profile=profile, fmt=fmt, rate_hz=rate_hz, progress=progress)
    return {"source": res.source, "output": res.output, "skipped": False, **{k: res.meta.get(k) for k in _SUMMARY}}


_SUMMARY = ("profile", "frames", "rows", "rejected", "rejected_total", "decode_seconds", "frames_per_second",
            "lead_switches", "warnings")


def _skipped(log: str, out: str) -> dict[str, Any]:
    """The summary of a drive already in the dataset (a re-run does not decode it again)."""
    import json

    from fs_ecu.logs.decode.dataset import SUMMARY_FILE

    side = Path(out) / SUMMARY_FILE
    meta = json.loads(side.read_text()) if side.is_file() else {}
    return {"source": str(log), "output": str(out), "skipped": True, **{k: meta.get(k) for k in _SUMMARY}}


def plan_outputs(logs: Sequence[str | Path], out: str | Path, fmt: str | None,
                 drive_id: str | None = None) -> list[tuple[str, str]]:
    """(log, output) pairs: `out` is a file for one log with a .csv/.npz suffix, else a folder.

    With fmt "parquet", `out` is the dataset and each output the drive's partition folder
    (the drive id from the log's name, or `drive_id` for a single log).
    """
    from fs_ecu.logs.decode.decode import output_name

    out = Path(out)
    if fmt == "parquet":
        from fs_ecu.logs.decode.dataset import drive_id as id_of, partition_dir

        if drive_id is not None and len(logs) != 1:
            raise ValueError(f"--drive-id names one drive; {len(logs)} logs were given")
        ids = [drive_id] if drive_id is not None else [id_of(log) for log in logs]
        dup = sorted({d for d in ids if ids.count(d) > 1})
        if dup:
            raise ValueError(f"several logs would be the same drive: {dup} (rename them, or decode them apart "
                             f"with --drive-id)")
        return [(str(log), str(partition_dir(out, d))) for log, d in zip(logs, ids)]
    if len(logs) == 1 and out.suffix.lower() in (".csv", ".npz"):
        return [(str(logs[0]), str(out))]
    if out.suffix.lower() in (".csv", ".npz"):
        raise ValueError(f"-o {out}: several logs need an output folder, not a file")
    fmt = fmt or "csv"
    pairs = [(str(log), str(out / output_name(log, fmt))) for log in logs]
    names = [p[1] for p in pairs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"several logs would write the same output: {dup}")
    return pairs


def decode_many(
    logs: Sequence[str | Path], out: str | Path, *, profile: str | Sequence[str] | None = None,
    fmt: str | None = None,
    rate_hz: float = 20.0, workers: int | None = None, scheduler: str | None = None,
    progress: Callable[[dict[str, Any], int, int], None] | None = None, progress_every_s: float = 0.0,
    drive_id: str | None = None,
) -> list[dict[str, Any]]:
    """Decode every log; results in the order of `logs`. A failed log raises after the others finish.

    `profile` is one name for all logs, or one per log (None: ``decode_log``'s default). With fmt "parquet" every job (a Dask
    worker's, a process's) writes its drive's partition of the dataset `out`; drives already
    present are skipped (``"skipped": True`` in their result).
    """
    pairs = plan_outputs(logs, out, fmt, drive_id)
    for log, _ in pairs:
        if not Path(log).is_file():
            raise FileNotFoundError(f"no such log file: {log}")
    if profile is None:
        profile = default_log_profile()
    profiles = [profile] * len(pairs) if isinstance(profile, str) else list(profile)
    if len(profiles) != len(pairs):
        raise ValueError(f"{len(profiles)} profiles for {len(pairs)} logs")
    results: list[dict[str, Any] | None] = [None] * len(pairs)
    errors: list[str] = []
    all_input = [True]

    def failed(log: str, exc: BaseException) -> None:
        text = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
        errors.append(text if text.startswith(str(log)) else f"{log}: {text}")
        all_input[0] = all_input[0] and isinstance(exc, ValueError)
    if scheduler:
        with dask_client(scheduler) as client:
            futures = [client.submit(decode_one, log, o, prof, fmt, rate_hz, progress_every_s, pure=False)
                       for (log, o), prof in zip(pairs, profiles)]
            index = {f.key: i for i, f in enumerate(futures)}
            from distributed import as_completed as dask_completed

            for fut in dask_completed(futures):
                i = index[fut.key]
                try:
                    results[i] = res = fut.result()
                except Exception as exc:
                    failed(pairs[i][0], exc)
                    continue
                if progress:
                    progress(res, sum(r is not None for r in results), len(pairs))
    else:
        n = workers or min(len(pairs), os.cpu_count() or 1)
        if n <= 1:
            for i, (log, o) in enumerate(pairs):
                try:
                    results[i] = res = decode_one(log, o, profiles[i], fmt, rate_hz, progress_every_s)
                except Exception as exc:
                    failed(log, exc)
                    continue
                if progress:
                    progress(res, i + 1, len(pairs))
        else:
            with ProcessPoolExecutor(max_workers=n, initializer=_ignore_sigint) as pool:
                futs = {pool.submit(decode_one, log, o, profiles[i], fmt, rate_hz, progress_every_s): i
                        for i, (log, o) in enumerate(pairs)}
                done = 0
                for fut in as_completed(futs):
                    i = futs[fut]
                    try:
                        results[i] = res = fut.result()
                    except Exception as exc:
                        failed(pairs[i][0], exc)
                        continue
                    done += 1
                    if progress:
                        progress(res, done, len(pairs))
    if errors:
        raise DecodeFailed(errors, all_input[0])
    return [r for r in results if r is not None]
