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
from typing import Any, Mapping, Sequence, cast

import numpy as np

from fs_ecu.model.actuator import INSTANT, ActuatorParams, actuator_factors, advance_actuator, delay_steps
from fs_ecu.model.config import Criterion, EcuConfig
from fs_ecu.model.controller import ControllerParams, controller_from_mapping
from fs_ecu.model.table import SafetyTable, multilinear, table_actuator, trilinear
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams, ego_accel, lead_accel, lead_speed

from offline_reach.progress import ProgressFn
from offline_reach.law import command_array

__all__ = [
    "ClosedLoop",
    "Adversary",
    "ConstantAdversary",
    "ScheduleAdversary",
    "GradientAdversary",
    "LagPlay",
    "default_adversaries",
    "default_lag_plays",
    "simulate_min_target",
    "SimResult",
    "hold_steps",
]


@dataclass(frozen=True)
class ClosedLoop:
    """The analysed closed loop: controller, vehicle model, disturbance bounds, target, and the actuator
    interval it holds for (:data:`INSTANT`: the model without an actuator)."""

    controller: ControllerParams
    vehicle: VehicleParams
    disturbance: DisturbanceParams
    criterion: Criterion
    actuator: ActuatorParams = INSTANT

    @classmethod
    def from_config(cls, cfg: EcuConfig) -> "ClosedLoop":
        return cls(cfg.controller, cfg.vehicle, cfg.disturbance, cfg.criterion, cfg.vehicle.actuator_interval)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> "ClosedLoop":
        """The closed loop a table was built for (its meta blocks)."""
        crit = dict(meta["criterion"])
        return cls(
            controller_from_mapping(meta["controller"], "meta.controller"),
            VehicleParams.from_mapping(meta["vehicle"], "meta.vehicle"),
            DisturbanceParams.from_mapping(meta["disturbance"], "meta.disturbance"),
            Criterion(kind=crit.get("kind", "headway"), h=crit.get("h", 0.4)),
            table_actuator(meta),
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

    def feedback(self, t: float, gap: np.ndarray, rel: np.ndarray, ego: np.ndarray,
                 accel: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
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
        self.axes = table.axes            # (gap, rel, ego) or, on a 4-D table, (gap, rel, ego, ego_accel)
        self.dv_drel = np.gradient(table.value.astype(np.float64), table.rel_speed, axis=1).astype(np.float32)
        self.d_min, self.d_max = disturbance.d_min, disturbance.d_max

    def feedback(self, t: float, gap: np.ndarray, rel: np.ndarray, ego: np.ndarray,
                 accel: np.ndarray | None = None) -> np.ndarray:
        if len(self.axes) == 4:      # on a 4-D table rel' = d - a still holds: the same rule on its gradient
            grad = multilinear(self.axes, self.dv_drel, gap, rel, ego, accel)
        else:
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


# ------------------------------------------------------------ the actuator's lag, played
@dataclass(frozen=True)
class LagPlay:
    """How the adversary plays the actuator's lag tau_a in [tau_lo, tau_hi] (the dead time sits at its bound).

    kind 'lo' / 'hi': tau_a at that end throughout; 'slow_brake': feedback, tau_hi while the request the
    actuator sees is below the actual acceleration (braking builds up slowly) and tau_lo otherwise
    (pulling is quick), the worst end for a state whose value falls with a; 'alternate': the two ends
    in turn every period_s, starting with tau_lo.
    """

    kind: str
    period_s: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("lo", "hi", "slow_brake", "alternate"):
            raise ValueError(f"LagPlay kind must be lo, hi, slow_brake or alternate, got {self.kind!r}")
        if self.kind == "alternate" and not self.period_s > 0:
            raise ValueError(f"an alternating lag needs period_s > 0, got {self.period_s!r}")
        if not self.name:
            label = {"lo": "tau_lo", "hi": "tau_hi", "slow_brake": "slow_brake"}.get(self.kind,
                                                                                f"alternate@{self.period_s:g}")
            object.__setattr__(self, "name", label)

    def codes(self, times: np.ndarray) -> np.ndarray:
        """Per step: 0 = tau_lo, 1 = tau_hi, 2 = the feedback choice (offline_reach.sim.kernels' LAG_*)."""
        if self.kind == "alternate":
            return (np.floor(times / self.period_s + 1e-9).astype(np.int64) % 2).astype(np.int8)
        return np.full(times.shape, {"lo": 0, "hi": 1, "slow_brake": 2}[self.kind], dtype=np.int8)


def default_lag_plays(actuator: ActuatorParams) -> list[LagPlay]:
    """Both ends of the lag interval, the feedback switch between them, and a switch every second;
    one play when the interval is a point."""
    if actuator.tau_lo == actuator.tau_hi:
        return [LagPlay("lo", name=f"tau={actuator.tau_lo:g}")]
    return [LagPlay("lo"), LagPlay("hi"), LagPlay("slow_brake"), LagPlay("alternate", 1.0)]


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
                        engine: str = "auto", accel0: Any = None,
                        lags: Sequence[LagPlay] | None = None) -> SimResult:
    """min over t in [0, horizon] of l(z(t)) for every sample and adversary.

    Samples are processed in chunks of `chunk` (all adversaries at once).
    `progress(frac, label)` is called along the way. `hold_s` > 0 evaluates
    the controller command only every hold_steps(hold_s, dt) steps and holds
    it in between (the ECU's zero-order hold); 0 evaluates it every step.
    engine: 'numpy' (the reference below), 'numba' (offline_reach.sim.kernels,
    the same arithmetic compiled, ~50x faster) or 'auto' (numba when it can
    play the adversary set: open-loop ones plus at most one GradientAdversary).

    With the actuator (a loop whose interval is not INSTANT, or `accel0` given) the state gains
    the ego's actual acceleration a (`accel0`, required then): every lead adversary is played
    with every lag play (`lags`, default :func:`default_lag_plays`; rows adversary-major, named
    'lead|lag') and the dead time at its bound (:func:`_lagged_numpy`). tau_a = dead time = 0
    is the loop without the actuator, bit for bit.
    """
    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise ValueError(f"horizon_s must be > 0, got {horizon_s!r}")
    if not (math.isfinite(dt) and 0 < dt <= horizon_s):
        raise ValueError(f"dt must be in (0, horizon], got {dt!r}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    k_hold = hold_steps(hold_s, dt)
    lagged = accel0 is not None or not loop.actuator.instant
    if lagged and accel0 is None:
        raise ValueError(f"the loop has an actuator ({loop.actuator.describe()}): its state needs accel0")
    if lagged:
        g0, r0, e0, a0 = (np.ravel(np.asarray(x, float)) for x in np.broadcast_arrays(gap0, rel0, ego0, accel0))
    else:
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
    if lagged:
        plays = list(default_lag_plays(loop.actuator) if lags is None else lags)
        if not plays:
            raise ValueError("the loop with the actuator needs at least one lag play")
        names = [f"{a.name}|{p.name}" for a in adversaries for p in plays]
        lag_codes = np.ascontiguousarray(np.stack([p.codes(times) for p in plays], axis=1))
        act = _actuator_of(loop.actuator, dt)
        if engine != "numpy" and compiled:
            from offline_reach.sim.kernels import run_compiled_lagged
            fb = cast(GradientAdversary, adversaries[fb_idx[0]]) if fb_idx else None
            out = run_compiled_lagged(loop, g0, r0, e0, a0, np.ascontiguousarray(sched, dtype=np.float64),
                                      lag_codes, fb, act, dt, k_hold, progress, order)
        else:
            out = _lagged_numpy(loop, g0, r0, e0, a0, adversaries, open_idx, fb_idx, sched, lag_codes, act,
                                times, dt, k_hold, chunk, progress)
        return SimResult(out, names)
    if engine != "numpy" and compiled:
        from offline_reach.sim.kernels import run_compiled
        fb3 = adversaries[fb_idx[0]] if fb_idx else None
        assert fb3 is None or isinstance(fb3, GradientAdversary)     # what `compiled` checked
        out = run_compiled(loop, g0, r0, e0, np.ascontiguousarray(sched, dtype=np.float64), fb3, dt, k_hold,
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


def _actuator_of(actuator: ActuatorParams, dt: float) -> Any:
    """The kernels' Actuator record: the exact step's factors at both ends, the dead time in steps.

    A dead-time bound that is not a whole number of steps (an identified 0.11 s against a 0.025 s
    step) is played rounded up: a longer delay than the bound, so the check is the stricter one."""
    from offline_reach.sim.kernels import Actuator
    lo, hi = actuator_factors(actuator.tau_lo, dt), actuator_factors(actuator.tau_hi, dt)
    theta = actuator.dead_time_max
    try:
        steps = delay_steps(theta, dt)
    except ValueError:
        steps = int(math.ceil(theta / dt - 1e-9))
    return Actuator(lo[0], lo[1], hi[0], hi[1], steps)


def _lagged_numpy(loop: ClosedLoop, g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, a0: np.ndarray,
                  adversaries: Sequence[Adversary], open_idx: list[int], fb_idx: list[int], sched: np.ndarray,
                  lag_codes: np.ndarray, act: Any, times: np.ndarray, dt: float, k_hold: int, chunk: int,
                  progress: ProgressFn | None) -> np.ndarray:
    """The numpy reference of the loop with the actuator, arrays (adversaries, plays, samples).

    Per step, as the HIL plant steps the car: the request (ego_accel of the held command), the
    request the actuator sees (a delay line of n_delay steps, filled with the request at t = 0:
    the table's state carries no request history), the model's exact lag step (advance_actuator)
    with tau_a as each play chooses, the speed moved by the step's mean acceleration, then the
    standstill rule on a (hold_at_standstill's, on arrays).
    """
    model, veh = loop.vehicle.model, loop.vehicle
    n_adv, n_lag, n = len(adversaries), lag_codes.shape[1], g0.size
    n_open, n_steps = len(open_idx), times.size
    order = open_idx + fb_idx
    out = np.empty((n_adv * n_lag, n))
    total_work = max(n, 1) * n_steps
    for c0 in range(0, n, max(1, chunk // n_lag)):
        c1 = min(n, c0 + max(1, chunk // n_lag))
        m = c1 - c0
        shape = (n_adv, n_lag, m)
        gap = np.broadcast_to(g0[c0:c1], shape).copy()
        ve = np.broadcast_to(e0[c0:c1], shape).copy()
        vl = ve + np.broadcast_to(r0[c0:c1], shape)
        acc = np.broadcast_to(a0[c0:c1], shape).copy()
        req0 = ego_accel(command_array(g0[c0:c1], r0[c0:c1], e0[c0:c1], loop.controller)[0], e0[c0:c1], veh)
        line = np.broadcast_to(req0, (max(act.n_delay, 1), *shape)).copy()
        lmin = loop.target(gap, ve)
        for s in range(n_steps):
            d = np.empty(shape)
            d[:n_open] = sched[s][:, None, None]
            for row, ai in enumerate(fb_idx, start=n_open):
                d[row] = adversaries[ai].feedback(times[s], gap[row], vl[row] - ve[row], ve[row], acc[row])
            if s % k_hold == 0:
                v_cmd, _ = command_array(gap, vl - ve, ve, loop.controller)
            req = ego_accel(v_cmd, ve, veh)
            if act.n_delay:
                slot = s % act.n_delay
                seen = line[slot].copy()
                line[slot] = req
            else:
                seen = req
            code = lag_codes[s][None, :, None]
            hi = (code == 1) | ((code == 2) & (seen < acc))
            acc, mean = advance_actuator(acc, seen, np.where(hi, act.decay_hi, act.decay_lo),
                                         np.where(hi, act.gain_hi, act.gain_lo))
            a_l = lead_accel(d, vl, model)
            vl_new = _step_speed(vl, a_l, dt)
            ve_new = np.maximum(ve + mean * dt, 0.0)
            gap += 0.5 * dt * ((lead_speed(vl, model) + lead_speed(vl_new, model)) - (ve + ve_new))
            vl, ve = vl_new, ve_new
            acc = np.where((ve <= 0.0) & (acc < 0.0), 0.0, acc)
            np.minimum(lmin, loop.target(gap, ve), out=lmin)
            if progress is not None and (s & 31) == 31:
                progress((c0 * n_steps + m * (s + 1)) / total_work, f"sim {c1}/{n} t={times[s]:.1f}s")
        for k_row, c_row in enumerate(order):
            out[c_row * n_lag:(c_row + 1) * n_lag, c0:c1] = lmin[k_row]
    return out
