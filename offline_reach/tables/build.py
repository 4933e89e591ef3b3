"""The table pipeline: solve -> tighten -> far edges -> verify -> atomic write.

Why not in the CLI: scripts and tests build tables too, and they need the
figures, not text on a terminal. :func:`build_table` returns a
:class:`BuildResult` (the table, the verification record, the wall time of
each step, whether the file was written, the messages said on the way);
``fs-reach build`` only parses its options and prints.

Messages are said as they happen (the ``say`` callback: the expected duration
comes before the long steps, not after) and kept in the result. Nothing is
written when verification fails (unless ``keep_failed``) or on Ctrl-C: the
table is saved last, atomically (temp file + rename), so an interrupted build
leaves the previous table or none. ``save_hj`` also keeps the raw solve (a
complete file, written right after the solve); ``from_hj`` reuses one instead
of solving.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import ConfigError, EcuConfig
from fs_ecu.model.controller import ParameterError
from fs_ecu.model.table import SafetyTable, TableError

from offline_reach.tables.edges import with_edge_record
from offline_reach.eta import LAGGED_SAMPLE_COST, expected_line
from offline_reach.progress import ProgressFn, progress_bar, tee
from offline_reach.tables.config import ReachConfig, load_reach_config
from offline_reach.tables.solve import solve_config, to_table
from offline_reach.tables.tighten import TightenSettings, tighten_table
from offline_reach.tables.verify import DEFAULT_SEED, VerifySettings, verify_table
from fs_ecu.model.errors import FsEcuError

__all__ = ["BuildResult", "BuildInputError", "build_table"]

TAG = "[build]"


class BuildInputError(FsEcuError, ValueError):
    """The build cannot use its input (config, saved solve); nothing was done."""


@dataclass
class BuildResult:
    """What a build did: the table (as written, or as it would have been), its figures, its messages."""

    table: SafetyTable
    out: Path
    written: bool
    verification: dict[str, Any] | None            # the verify record (None: not verified)
    steps_wall_s: dict[str, float]                  # wall time per step: solve, tighten, verify
    messages: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Verification passed, or was not asked for."""
        return self.verification is None or bool(self.verification["passed"])


def _load(config: str | Path | ReachConfig) -> ReachConfig:
    if isinstance(config, ReachConfig):
        cfg = config
    else:
        try:
            cfg = load_reach_config(config)
        except (ConfigError, ParameterError) as exc:
            raise BuildInputError(f"cannot use reach config: {exc}") from None
    if cfg.system != "closed_loop":
        raise BuildInputError(f"{cfg.source}: system is {cfg.system!r}; only closed_loop solves make a guard table")
    act = cfg.ecu.vehicle.actuator_interval
    if not act.instant and cfg.grid.ndim == 3:
        # the (gap, rel, ego) solver has no actuator state: its table would claim an interval it never saw
        raise BuildInputError(f"{cfg.source}: profile {cfg.ecu.name!r} has vehicle.actuator ({act.describe()}); "
                              "the 3-D solver models no actuator (tau_a = dead time = 0)")
    return cfg


def _saved_solve(cfg: ReachConfig, path: str | Path) -> SafetyTable:
    """A raw solve written by ``save_hj`` for this config's closed loop and grid."""
    ecu, act = cfg.ecu, cfg.actuator_interval
    if cfg.actuator is not None and act is not None:
        # the config's own actuator block (a study on a profile without one): the loop the solve covers
        ecu = replace(ecu, vehicle=replace(ecu.vehicle, actuator=ActuatorParams(act.tau_lo, act.tau_hi,
                                                                                  act.dead_time_max)))
    try:
        table = SafetyTable.load(path)
        table.check_matches(ecu, controller=cfg.closed_loop_controller)
    except TableError as exc:
        raise BuildInputError(f"cannot reuse the solve: {exc}") from None
    if table.meta.get("reach", {}).get("grid") != cfg.grid.to_meta() or "soundness" in table.meta:
        raise BuildInputError(f"{path}: not a raw solve of this config's grid {cfg.grid.to_meta()}")
    return table


def _certified(table: SafetyTable, tell: Callable[[str], None], config: EcuConfig) -> SafetyTable:
    """The table with its certificate attached (skipped, said, for loops certify cannot handle).
    config: the reach config's profile: its command period, input ages and resolutions are the
    certificate's assumptions (the table carries no build record yet to find it by)."""
    from offline_reach.certify.report import run_certify
    try:
        run = run_certify(table, config=config)
    except ValueError as exc:
        tell(f"{TAG} certify: skipped ({exc})")
        return table
    tell(f"{TAG} certify: " + "; ".join(run.lines()[:2]))
    return run.table


@dataclass(frozen=True)
class BuildSettings:
    """Which steps a build runs and how hard (the defaults are `fs-reach build`'s)."""

    tighten: bool = True
    verify_samples: int = 100_000       # 0: no verification (an unverified table)
    verify_seed: int | None = None      # None: verify's DEFAULT_SEED
    rounds: int | None = None           # tightening rounds and samples per round; None: TightenSettings'
    samples_per_round: int | None = None
    keep_failed: bool = False           # write the table even when its verification failed
    certify: bool = True                # after a passed verification, attach the certificate (docs/certify.md)
    engine: str = "auto"                # tighten's and verify's simulator ('auto': compiled; 'numpy': the reference)


def build_table(config: str | Path | ReachConfig, out: str | Path, settings: BuildSettings = BuildSettings(), *,
                quiet: bool = False, progress: ProgressFn | None = None, say: Callable[[str], None] | None = None,
                save_hj: str | Path | None = None, from_hj: str | Path | None = None) -> BuildResult:
    """Solve, tighten, record the far edges, verify, then write `out` atomically (see the module doc).

    config: a shipped reach config name, a YAML path or a ReachConfig; settings: the steps (see
    BuildSettings). quiet: no progress bars. progress(frac, label) also gets every step's progress
    and may raise KeyboardInterrupt to abort. say(message) hears each message as it is made.
    save_hj: also write the raw solve there; from_hj: reuse such a raw solve instead of solving.
    Raises BuildInputError (before any work) for a config or saved solve it cannot use.
    """
    tighten, verify_samples, verify_seed = settings.tighten, settings.verify_samples, settings.verify_seed
    rounds, samples_per_round, keep_failed = settings.rounds, settings.samples_per_round, settings.keep_failed
    certify, engine = settings.certify, settings.engine
    t0 = time.monotonic()
    messages: list[str] = []

    def tell(message: str) -> None:
        messages.append(message)
        if say is not None:
            say(message)

    cfg = _load(config)
    tell(f"{TAG} {cfg.name}: grid {cfg.grid.n} over {cfg.grid.lo}..{cfg.grid.hi}, horizon {cfg.horizon_s} s, "
         f"{cfg.scheme}/{cfg.dissipation}")
    tighten_samples = (rounds or 1) * (samples_per_round or TightenSettings.samples_per_round) if tighten else 0
    if tighten and cfg.grid.ndim == 4:
        tighten_samples += math.prod(cfg.grid.n)     # a 4-D table's every node is simulated at dt too
    expected = expected_line(TAG, cfg.horizon_s, verify_samples, tighten_samples,
                             cost=LAGGED_SAMPLE_COST if cfg.grid.ndim == 4 else 1.0)
    if expected:
        tell(expected)
    steps: dict[str, float] = {}
    if from_hj is not None:
        table = _saved_solve(cfg, from_hj)
        steps["solve"] = float(table.meta.get("solve", {}).get("wall_s", 0.0))
        tell(f"{TAG} reusing the solve in {from_hj}")
    else:
        with progress_bar(f"{TAG} solve", quiet) as bar:
            result = solve_config(cfg, progress=tee(bar, progress))
        table = to_table(cfg, result)
        steps["solve"] = result.wall_s
        tell(f"{TAG} solve: {result.steps} steps, t={result.t_reached:.3f} s, converged={result.converged}, "
             f"{result.wall_s:.1f} s")
        if save_hj is not None:
            table.save(save_hj)

    if tighten:
        kw: dict[str, Any] = {k: v for k, v in (("rounds", rounds), ("samples_per_round", samples_per_round)) if v is not None}
        with progress_bar(f"{TAG} tighten", quiet) as bar:
            table, record = tighten_table(table, TightenSettings(**kw), progress=tee(bar, progress), engine=engine)
        tell(f"{TAG} tighten: {record['nodes_lowered']} nodes lowered (max {record['node_lowering_max_m']:.3f} m),"
             f" margin mean {record['margin_mean_m']:.3f} m / max {record['margin_max_m']:.3f} m,"
             f" {record['wall_s']:.0f} s")
        steps["tighten"] = record["wall_s"]
    table = with_edge_record(table)
    tell(f"{TAG} far edges: " + ", ".join(f"{a} clamp={'yes' if r['clamp'] else 'no'}"
                                          for a, r in table.meta["edges"].items()))
    verification = None
    if verify_samples > 0:
        with progress_bar(f"{TAG} verify", quiet) as bar:
            rep = verify_table(table, VerifySettings(n_samples=verify_samples, engine=engine,
                                                     seed=DEFAULT_SEED if verify_seed is None else verify_seed),
                               progress=tee(bar, progress))
        tell(rep.summary())
        verification = {k: v for k, v in rep.to_dict().items() if k not in ("false_safe_examples", "table")}
        steps["verify"] = rep.wall_s

    if certify and (verification is None or verification["passed"]):
        table = _certified(table, tell, cfg.ecu)

    meta = dict(table.meta)
    meta["build"] = {"config": cfg.to_meta(), "steps_wall_s": {k: round(v, 1) for k, v in steps.items()},
                     "total_wall_s": round(time.monotonic() - t0, 1), "tightened": bool(tighten)}
    if verification is not None:
        meta["verification"] = verification
    table = SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta, source=str(out),
                        ego_accel=table.ego_accel)
    built = BuildResult(table, Path(out), False, verification, steps, messages)
    if built.passed or keep_failed:
        table.save(out)
        built.written = True
        tell(f"{TAG} wrote {out} ({Path(out).stat().st_size / 1e6:.2f} MB)")
    else:
        tell(f"{TAG} verification FAILED: {out} not written (use --keep-failed to write it anyway)")
    return built
