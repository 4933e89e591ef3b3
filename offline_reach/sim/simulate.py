"""Vectorized closed-loop simulation under adversarial lead behaviour.

This is the ground truth the tables are checked against: any lead behaviour
within [d_min, d_max] gives a trajectory, and its smallest target value
min_t l(z(t)) is an upper bound of the true V(z). A table whose V exceeds
such a bound is wrong at that state.

The closed loop is the one of the HJ solve, built from the fs_ecu functions
(one controller, one vehicle model): the state is (gap, rel_speed,
ego_speed),

    gap'  = lead_speed(v_lead) - v_ego
    v_lead' = lead_accel(d, v_lead)          v_lead = v_ego + rel_speed
    v_ego'  = ego_accel(controller_command(z), v_ego)

integrated with a fixed step (zero-order hold of d and of the command over
a step, speeds clamped at 0 when they cross it, the gap by the trapezoid
rule, exact for piecewise constant accelerations). All samples and all
adversaries advance together as one (adversaries, samples) array.

`hold_s` models the ECU's sampled command: controller_command is evaluated
only every hold_s seconds (at t = 0, hold_s, 2 hold_s, ...) and the speed
command v_cmd is held in between (zero-order hold), while the plant (lag
model, lead, gap) still integrates with dt. hold_s is rounded to the nearest
whole number of steps (at least one); hold_s = 0 (or any hold_s < 1.5 dt)
re-evaluates every step, exactly the analysed continuous-time loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from fs_ecu.model.config import Criterion, EcuConfig
from fs_ecu.model.controller import ControllerParams, controller_from_mapping
from fs_ecu.model.table import SafetyTable, trilinear
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams, ego_accel, lead_accel, lead_speed

from offline_reach.progress import ProgressFn
from offline_reach.law import command_array

__all__ = [
    "ClosedLoop",
    "Adversary",
    "ConstantAdversary",
    "ScheduleAdversary",
    "GradientAdversary",
    "default_adversaries",
    "simulate_min_target",
    "SimResult",
    "hold_steps",
]


@dataclass(frozen=True)
class ClosedLoop:
    """The analysed closed loop: controller, vehicle model, disturbance bounds, target."""

    controller: ControllerParams
    vehicle: VehicleParams
    disturbance: DisturbanceParams
    criterion: Criterion

    @classmethod
    def from_config(cls, cfg: EcuConfig) -> "ClosedLoop":
        return cls(cfg.controller, cfg.vehicle, cfg.disturbance, cfg.criterion)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> "ClosedLoop":
        """The closed loop a table was built for (its meta blocks)."""
        crit = dict(meta["criterion"])
        return cls(
            controller_from_mapping(meta["controller"], "meta.controller"),
            VehicleParams.from_mapping(meta["vehicle"], "meta.vehicle"),
            DisturbanceParams.from_mapping(meta["disturbance"], "meta.disturbance"),
            Criterion(kind=crit.get("kind", "headway"), h=crit.get("h", 0.4)),
        )

    def target(self, gap: Any, ego_speed: Any) -> Any:
        return self.criterion.target(gap, ego_speed)


# ---------------------------------------------------------------- adversaries
class Adversary:
    """A lead behaviour: the lead's requested acceleration d at each step."""

    name: str = "adversary"
    #: True when d depends only on time (then one value serves all samples).
    open_loop: bool = True

    def schedule(self, times: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def feedback(self, t: float, gap: np.ndarray, rel: np.ndarray, ego: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class ConstantAdversary(Adversary):
    d: float
    name: str = "constant"

    def schedule(self, times: np.ndarray) -> np.ndarray:
        return np.full(times.shape, float(self.d))


@dataclass(frozen=True)
class ScheduleAdversary(Adversary):
    """Piecewise-constant d: values[i] on [switch_times[i-1], switch_times[i]) (bang-bang sequences)."""

    switch_times: tuple[float, ...]
    values: tuple[float, ...]
    name: str = "schedule"

    def __post_init__(self) -> None:
        if len(self.values) != len(self.switch_times) + 1:
            raise ValueError("ScheduleAdversary needs len(values) == len(switch_times) + 1")
        if any(b <= a for a, b in zip(self.switch_times, self.switch_times[1:])):
            raise ValueError("ScheduleAdversary switch_times must increase")

    def schedule(self, times: np.ndarray) -> np.ndarray:
        seg = np.searchsorted(np.asarray(self.switch_times, float), times, side="right")
        return np.asarray(self.values, float)[seg]


class GradientAdversary(Adversary):
    """d minimising grad V . f, from the table's own gradient.

    Only the rel_speed component of f depends on d (rel' = d - a_ego), so the
    minimiser is d_min where dV/d(rel_speed) >= 0 and d_max elsewhere; off the
    grid it brakes (d_min).
    """

    open_loop = False

    def __init__(self, table: SafetyTable, disturbance: DisturbanceParams, name: str = "grad_V") -> None:
        self.name = name
        self.axes = (table.gap, table.rel_speed, table.ego_speed)
        self.dv_drel = np.gradient(table.value.astype(np.float64), table.rel_speed, axis=1).astype(np.float32)
        self.d_min, self.d_max = disturbance.d_min, disturbance.d_max

    def feedback(self, t: float, gap: np.ndarray, rel: np.ndarray, ego: np.ndarray) -> np.ndarray:
        grad = trilinear(self.axes, self.dv_drel, gap, rel, ego)
        return np.where(grad < 0.0, self.d_max, self.d_min)  # NaN (off-grid) -> d_min


def default_adversaries(disturbance: DisturbanceParams, horizon_s: float,
                        table: SafetyTable | None = None) -> list[Adversary]:
    """The adversary set of `verify` and of the tightening.

    constant d_min; constant speed (d = 0: the steady following that breaks
    the original FollowerStopper's time headway); 'lure then hold' (d_max,
    then d = 0 from t1); 'lure then brake' (d_max, then d_min from t1: the
    controller speeds the ego up, then the lead brakes); 'brake, release,
    brake' sequences; and, with a table, the lead that minimises grad V . f.
    """
    lo, hi = disturbance.d_min, disturbance.d_max
    T = float(horizon_s)
    advs: list[Adversary] = [ConstantAdversary(lo, name="const_dmin"), ConstantAdversary(0.0, name="const_zero")]
    # Switching times measured to matter (each lowers min l by up to 0.2-3.3 m
    # somewhere on a 31^3 paper grid, T = 10 s, where the others do not);
    # constant d_max, coasting first, luring for 7 s and a second brake at 2+2 s
    # never did there and were dropped. Constant speed (d = 0) was added after
    # the original FollowerStopper / headway table showed it matters there.
    for t1 in (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0):
        if t1 < T - 0.5:
            advs.append(ScheduleAdversary((t1,), (hi, lo), name=f"dmax_to_dmin@{t1:g}"))
    for t1 in (2.0, 4.0, 6.0):   # lure, then hold the speed: steady close following at high speed
        if t1 < T - 0.5:
            advs.append(ScheduleAdversary((t1,), (hi, 0.0), name=f"dmax_to_zero@{t1:g}"))
    for t1, t2 in ((0.5, 1.0), (1.0, 2.0), (1.0, 4.0)):
        if t1 + t2 < T - 0.5:
            advs.append(ScheduleAdversary((t1, t1 + t2), (lo, hi, lo), name=f"dmin_dmax_dmin@{t1:g}+{t2:g}"))
    if table is not None:
        advs.append(GradientAdversary(table, disturbance))
    return advs


# ----------------------------------------------------------------- simulation
@dataclass
class SimResult:
    """min_t l per adversary (shape (A, N)) and the worst over adversaries."""

    min_target: np.ndarray          # (A, N)
    adversaries: list[str]

    @property
    def worst(self) -> np.ndarray:
        return self.min_target.min(axis=0)

    @property
    def worst_adversary(self) -> np.ndarray:
        return self.min_target.argmin(axis=0)


def _step_speed(v: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """Explicit step; a speed that was > 0 stops at 0 instead of reversing."""
    nxt = v + a * dt
    return np.where((v > 0.0) & (nxt < 0.0), 0.0, nxt)


def hold_steps(hold_s: float, dt: float) -> int:
    """Steps per command period: hold_s / dt rounded to the nearest integer, at least 1 (hold_s = 0: 1)."""
    if not (math.isfinite(hold_s) and hold_s >= 0):
        raise ValueError(f"hold_s must be >= 0, got {hold_s!r}")
    return max(1, int(round(hold_s / dt)))


ENGINES = ("auto", "numba", "numpy")


def simulate_min_target(loop: ClosedLoop, gap0: Any, rel0: Any, ego0: Any, adversaries: Sequence[Adversary],
                        horizon_s: float, dt: float = 0.01, chunk: int = 40_000,
                        progress: ProgressFn | None = None, hold_s: float = 0.0,
                        engine: str = "auto") -> SimResult:
    """min over t in [0, horizon] of l(z(t)) for every sample and adversary.

    Samples are processed in chunks of `chunk` (all adversaries at once).
    `progress(frac, label)` is called along the way. `hold_s` > 0 evaluates
    the controller command only every hold_steps(hold_s, dt) steps and holds
    it in between (the ECU's zero-order hold); 0 evaluates it every step.
    engine: 'numpy' (the reference below), 'numba' (offline_reach.sim.kernels,
    the same arithmetic compiled, ~50x faster) or 'auto' (numba when it can
    play the adversary set: open-loop ones plus at most one GradientAdversary).
    """
    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise ValueError(f"horizon_s must be > 0, got {horizon_s!r}")
    if not (math.isfinite(dt) and 0 < dt <= horizon_s):
        raise ValueError(f"dt must be in (0, horizon], got {dt!r}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    k_hold = hold_steps(hold_s, dt)
    g0, r0, e0 = (np.ravel(np.asarray(x, float)) for x in np.broadcast_arrays(gap0, rel0, ego0))
    n = g0.size
    n_steps = int(math.ceil(horizon_s / dt - 1e-9))
    times = np.arange(n_steps) * dt
    open_idx = [i for i, a in enumerate(adversaries) if a.open_loop]
    fb_idx = [i for i, a in enumerate(adversaries) if not a.open_loop]
    sched = np.stack([adversaries[i].schedule(times) for i in open_idx], axis=1) if open_idx else np.zeros((n_steps, 0))
    n_adv = len(adversaries)
    order = open_idx + fb_idx
    compiled = len(fb_idx) <= 1 and all(isinstance(adversaries[i], GradientAdversary) for i in fb_idx)
    if engine == "numba" and not compiled:
        raise ValueError("engine 'numba' plays open-loop adversaries and at most one GradientAdversary")
    if engine != "numpy" and compiled:
        from offline_reach.sim.kernels import run_compiled
        fb = adversaries[fb_idx[0]] if fb_idx else None
        assert fb is None or isinstance(fb, GradientAdversary)     # what `compiled` checked
        out = run_compiled(loop, g0, r0, e0, np.ascontiguousarray(sched, dtype=np.float64), fb, dt, k_hold,
                           progress, order)
        return SimResult(out, [a.name for a in adversaries])
    model = loop.vehicle.model
    out = np.empty((n_adv, n))
    total_work = max(n, 1) * n_steps
    done_work = 0
    for c0 in range(0, n, chunk):
        c1 = min(n, c0 + chunk)
        m = c1 - c0
        shape = (n_adv, m)
        gap = np.broadcast_to(g0[c0:c1], shape).copy()
        ve = np.broadcast_to(e0[c0:c1], shape).copy()
        vl = ve + np.broadcast_to(r0[c0:c1], shape)
        lmin = loop.target(gap, ve)
        for s in range(n_steps):
            d = np.empty(shape)
            d[: len(open_idx)] = sched[s][:, None]
            for row, ai in enumerate(fb_idx, start=len(open_idx)):
                d[row] = adversaries[ai].feedback(times[s], gap[row], vl[row] - ve[row], ve[row])
            if s % k_hold == 0:   # command period starts: sample the controller, hold v_cmd until the next
                v_cmd, _ = command_array(gap, vl - ve, ve, loop.controller)   # the model's law, compiled
            a_e = ego_accel(v_cmd, ve, loop.vehicle)
            a_l = lead_accel(d, vl, model)
            vl_new = _step_speed(vl, a_l, dt)
            ve_new = np.maximum(ve + a_e * dt, 0.0)
            gap += 0.5 * dt * ((lead_speed(vl, model) + lead_speed(vl_new, model)) - (ve + ve_new))
            vl, ve = vl_new, ve_new
            np.minimum(lmin, loop.target(gap, ve), out=lmin)
            if progress is not None and (s & 31) == 31:
                progress((done_work + m * (s + 1)) / total_work, f"sim {c1}/{n} t={times[s]:.1f}s")
        out[order, c0:c1] = lmin
        done_work += m * n_steps
        if progress is not None:
            progress(done_work / total_work, f"sim {c1}/{n}")
    return SimResult(out, [a.name for a in adversaries])
