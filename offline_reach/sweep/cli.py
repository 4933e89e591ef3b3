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


def _cmd_critical_lag(a: argparse.Namespace) -> int:
    """The largest actuator lag whose certificate still holds the target share of the real drives."""
    from pathlib import Path

    from tqdm import tqdm

    from fs_ecu.model.config import ConfigError, load_config
    from fs_ecu.model.controller import ParameterError
    from offline_reach.data.cli import load_drives
    from offline_reach.sweep.critical_lag import DEFAULT_TAUS, drive_states, sweep, write_report
    from offline_reach.certify.report import DEFAULT_DATA_DIR
    for x, what in ((a.dead_time, "--dead-time"), (a.tau_lo, "--tau-lo")):
        if x is not None and not 0.0 <= x <= 2.0:
            raise InputError(f"{what} must be in [0, 2] s, got {x:g}")
    if not 0.0 < a.target <= 1.0:
        raise InputError(f"--target must be a share in (0, 1], got {a.target:g}")
    if any(not 0.0 <= h <= 10.0 for h in a.h):
        raise InputError(f"--h values must be in [0, 10] s, got {a.h}")
    paths = list(a.data or [])
    if not paths and DEFAULT_DATA_DIR.is_dir():
        paths = sorted(str(p) for p in DEFAULT_DATA_DIR.glob("*_1hz.csv"))
    if not paths:
        raise InputError(f"no drive CSVs: pass --data FILE ... ({DEFAULT_DATA_DIR} is absent)")
    try:
        bases = [load_config(p) for p in a.profiles]
    except (ConfigError, ParameterError, OSError) as exc:
        raise InputError(f"cannot use profile: {exc}") from None
    states = drive_states(load_drives(paths))
    if not len(states):
        raise InputError(f"no moving state with a lead in {', '.join(paths)}")
    with tqdm(total=len(bases) * len(a.h), desc="critical lag", unit="sweep", disable=None) as bar:
        results = sweep(bases, states, a.h, a.dead_time, a.tau_lo, DEFAULT_TAUS, a.target, bar)
    for r in results:
        crit = f"{r.critical:.2f} s" if r.critical is not None else f"below {r.taus[0]:g} s"
        print(f"{r.profile}, criterion h {r.h:g} s, dead time {r.dead_time:g} s: critical tau_hi {crit} "
              f"(share >= {r.target:.0%} of {len(states)} moving states)")
    if a.out:
        for p in write_report(results, Path(a.out), len(states)):
            print(f"wrote {p}")
    return EXIT_OK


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
    k = sub.add_parser("critical-lag", help="largest actuator lag tau_hi whose certificate still holds 90 %% of the "
                                            "real drives' moving states, per profile and criterion headway")
    k.add_argument("profiles", nargs="+", help="profile names or YAML files")
    k.add_argument("--data", nargs="*", help="drive CSVs (default: ../shared/data/*_1hz.csv when present)")
    k.add_argument("--h", type=float, nargs="+", default=[0.2, 0.4, 0.8],
                   help="criterion headways h (s) to sweep (default 0.2 0.4 0.8)")
    k.add_argument("--dead-time", type=float, help="dead time bound (s; default: the profile's, 0.1 without one)")
    k.add_argument("--tau-lo", type=float, default=0.2,
                   help="the lag interval's fast end (s; default 0.2, the lagged profiles'; tau_hi below it: [tau_hi, tau_hi])")
    k.add_argument("--target", type=float, default=0.9, help="share of the moving states to hold (default 0.9)")
    k.add_argument("--out", help="folder for critical_lag.json / .md / .png")
    k.set_defaults(func=_cmd_critical_lag)
