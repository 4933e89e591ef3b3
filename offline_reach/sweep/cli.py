"""fs-reach sweep: a design sweep of parameter points on Dask."""

from __future__ import annotations

import argparse
from pathlib import Path
from offline_reach.cli_common import EXIT_FAILED, EXIT_OK, InputError, say


def _cmd_sweep(a: argparse.Namespace) -> int:
    """A design sweep on Dask (offline_reach/sweep/run.py); exit 1 when a point failed."""
    from fs_ecu.dask_scheduler import SchedulerError
    from fs_ecu.model.config import ConfigError
    from offline_reach.sweep.run import run_sweep
    from offline_reach.sweep.spec import load_sweep_spec
    if a.workers is not None and a.workers < 1:
        raise InputError(f"--workers must be >= 1, got {a.workers}")
    try:
        spec = load_sweep_spec(a.spec)
    except ConfigError as exc:
        raise InputError(f"cannot use sweep spec: {exc}") from None
    try:   # an absent --data-dir is not an error: the data share and the replays are skipped with a note
        result = run_sweep(spec, a.output, data_dir=a.data_dir, workers=a.workers, scheduler=a.scheduler,
                           numba_threads=a.numba_threads, retry_failed=a.retry_failed, plots=not a.no_plots,
                           quiet=a.quiet, say=say)
    except SchedulerError as exc:
        raise InputError(str(exc), code=2 if exc.bad_input else 1) from None
    except RuntimeError as exc:   # no dask.distributed
        raise InputError(str(exc)) from None
    return EXIT_OK if not result.failed else EXIT_FAILED


def register(sub: argparse._SubParsersAction) -> None:
    """Add this room's commands to fs-reach."""
    w = sub.add_parser("sweep", help="design sweep on Dask: a table + figures + HIL replays per parameter point")
    w.add_argument("spec", help="sweep spec YAML (or a shipped one by name, e.g. headway)")
    w.add_argument("-o", "--output", required=True, help="output folder (points/, summary.csv, plots)")
    w.add_argument("--data-dir", default=str(Path("..") / "shared" / "data"),
                   help="folder of *_1hz.csv real drives (default ../shared/data; skipped with a note if absent)")
    w.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default 2)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this dask.distributed scheduler (e.g. tcp://host:8786) instead of a LocalCluster")
    w.add_argument("--numba-threads", type=int, default=None,
                   help="numba threads per task (default: cores // workers on a LocalCluster, else the workers' "
                        "NUMBA_NUM_THREADS)")
    w.add_argument("--retry-failed", action="store_true", help="compute the failed points again")
    w.add_argument("--no-plots", action="store_true", help="skip the Pareto and slice figures")
    w.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)
