"""The adversarial closed-loop simulation as one compiled (numba) kernel.

Why: :func:`offline_reach.sim.simulate.simulate_min_target` advances all samples
and adversaries as numpy arrays, a dozen temporaries per time step; the
tightening and `fs-reach verify` spend ~95 % of a build there. This kernel
runs each (sample, adversary) trajectory in registers, in parallel over the
samples (prange), and returns the same min_t l.

The controller is the model's own: fs_ecu.model.controller.fs_law and
fallback_law, compiled by :mod:`offline_reach.law`. The plant step
(ego_accel, lead_accel, lead_speed, trapezoid gap) and the grad-V lookup
(trilinear) are transcriptions that keep the numpy path's operation order,
so that the results agree to rounding (tests/test_reach_sim_kernel.py:
<= 1e-9 m on random states, every adversary, with and without the command
hold, region switches included). Open-loop adversaries come as a
precomputed (steps, adversaries) schedule of d; the feedback adversary
(grad V . f) as the table's dV/d(rel_speed) array, read with the project's
trilinear rule.

Threads: numba's (NUMBA_NUM_THREADS, default: all cores); the threading layer
is the one offline_reach.solver.kernels selects (workqueue: sleeps, does not spin).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np
from numba import njit, prange

from fs_ecu.model.controller import FallbackParams, FollowerStopperParams, FsLaw

from offline_reach.progress import ProgressFn
from offline_reach.law import advance_actuator, fallback_law, fs_law, hold_at_standstill, law_jit

from offline_reach.solver import kernels as _layer  # noqa: F401  (selects numba's threading layer before the first parallel call)

if TYPE_CHECKING:
    from offline_reach.sim.simulate import ClosedLoop, GradientAdversary

__all__ = ["min_target_kernel", "lagged_min_target_kernel", "run_compiled", "run_compiled_lagged", "Command",
           "Plant", "Feedback", "Feedback4", "Actuator", "Branches", "branch_plan", "cell_signs", "LAG_LO", "LAG_HI", "LAG_SLOW_BRAKE"]

#: samples per kernel call: progress is reported between calls (~0.1-1 s each)
CALL_SAMPLES = 8192
#: samples advanced together by one thread (their trajectories interleave; see _min_target_block)
BLOCK = 8


class Command(NamedTuple):
    """Which controller the loop runs: the FollowerStopper (fs_law on the kernels' `law` argument; the
    law tuple travels beside this one, as numba's parallel loops take no tuple nested in a tuple) or
    the fallback."""

    fallback: bool        # True: fallback_law(ego, fb_offset); False: fs_law(..., law)
    fb_offset: float


class Plant(NamedTuple):
    """The vehicle model, the criterion's headway and the time grid of the simulation."""

    tau: float
    u_min: float
    u_max: float
    literal: bool         # the paper's literal model (no standstill rules)
    crit_h: float         # l = gap - crit_h * ego
    dt: float
    k_hold: int           # the command is sampled every k_hold steps


class Feedback(NamedTuple):
    """The grad-V feedback adversary (n_fb = 1) or none (n_fb = 0, placeholder arrays)."""

    n_fb: int
    ax0: np.ndarray
    ax1: np.ndarray
    ax2: np.ndarray
    dv: np.ndarray        # dV/d(rel_speed) on the table's nodes
    d_min: float
    d_max: float


@njit(cache=True, error_model="numpy")
def _cell(axis: np.ndarray, x: float) -> tuple[int, float]:
    """searchsorted(axis, x, 'right') - 1 clipped to a cell, and the clipped fraction (trilinear's rule).

    The axes are uniform: a first guess from the spacing, corrected to the exact search result.
    """
    last = axis.size - 1
    i = int((x - axis[0]) * (last / (axis[last] - axis[0])))
    i = 0 if i < 0 else (last if i > last else i)
    while i < last and axis[i + 1] <= x:
        i += 1
    while i >= 0 and axis[i] > x:
        i -= 1
    i = 0 if i < 0 else (last - 1 if i > last - 1 else i)
    t = (x - axis[i]) / (axis[i + 1] - axis[i])
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    return i, t


@njit(cache=True, error_model="numpy")
def _grad_d(gap: float, rel: float, ego: float, fb: Feedback) -> float:
    """GradientAdversary.feedback: d_max where dV/d(rel) < 0, else (and off the grid) d_min."""
    ax0, ax1, ax2, dv = fb.ax0, fb.ax1, fb.ax2, fb.dv
    if not (ax0[0] <= gap <= ax0[-1] and ax1[0] <= rel <= ax1[-1] and ax2[0] <= ego <= ax2[-1]):
        return fb.d_min
    i, tx = _cell(ax0, gap)
    j, ty = _cell(ax1, rel)
    k, tz = _cell(ax2, ego)
    out = 0.0
    for di in range(2):
        wx = tx if di else 1.0 - tx
        for dj in range(2):
            wy = ty if dj else 1.0 - ty
            for dk in range(2):
                wz = tz if dk else 1.0 - tz
                out += wx * wy * wz * np.float64(dv[i + di, j + dj, k + dk])
    return fb.d_max if out < 0.0 else fb.d_min


@njit(cache=True, error_model="numpy")
def _request(v_cmd: float, ve: float, plant: Plant) -> float:
    """ego_accel: the velocity law's acceleration for v_cmd (clipped; a stopped car does not roll back)."""
    tau, u_min, u_max, literal = plant.tau, plant.u_min, plant.u_max, plant.literal
    a_e = (v_cmd - ve) / tau
    a_e = u_min if a_e < u_min else a_e
    a_e = u_max if a_e > u_max else a_e
    a_e_stop = 0.0 if literal else (a_e if a_e > 0.0 else 0.0)
    return a_e_stop if ve <= 0.0 else a_e


@njit(cache=True, error_model="numpy")
def _move(gap: float, vl: float, ve: float, a_e: float, d: float, plant: Plant) -> tuple[float, float, float]:
    """The motion over one step with the ego's acceleration a_e (lead_accel, _step_speed, lead_speed, trapezoid gap)."""
    literal, dt = plant.literal, plant.dt
    moving = vl > 0.0
    d_stop = 0.0 if literal else (d if d > 0.0 else 0.0)
    a_l = d if moving else d_stop
    vl_new = vl + a_l * dt
    vl_new = 0.0 if (moving and vl_new < 0.0) else vl_new
    ve_new = ve + a_e * dt
    ve_new = ve_new if ve_new > 0.0 else 0.0
    ls0 = vl if (literal or vl > 0.0) else 0.0
    ls1 = vl_new if (literal or vl_new > 0.0) else 0.0
    return gap + (0.5 * dt) * ((ls0 + ls1) - (ve + ve_new)), vl_new, ve_new


@njit(cache=True, error_model="numpy")
def _step(gap: float, vl: float, ve: float, v_cmd: float, d: float, plant: Plant) -> tuple[float, float, float]:
    """One plant step of the numpy simulator without an actuator: the request is the acceleration.

    Written with selects only (no branches), so the loop over adversaries vectorises.
    """
    return _move(gap, vl, ve, _request(v_cmd, ve, plant), d, plant)


@law_jit(error_model="numpy")
def _command(gap: float, rel: float, ve: float, law: FsLaw, cmd: Command) -> float:
    """controller_command: the model's fs_law or fallback_law (both formed, one selected: no branch)."""
    v_fs = fs_law(gap, rel, ve, law)[0]
    v_fb = fallback_law(ve, cmd.fb_offset)
    return v_fb if cmd.fallback else v_fs


@law_jit(error_model="numpy")
def _min_target_block(n0: int, n1: int, g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, d_sched: np.ndarray,
                      fb: Feedback, law: FsLaw, cmd: Command, plant: Plant, out: np.ndarray) -> None:
    """All adversaries of samples n0..n1-1, advanced together.

    The open-loop adversaries of a sample run in one loop (vectorised by LLVM
    where it can); the feedback trajectories of the block's samples in
    another, where their independence hides the table lookup's latency.
    """
    n_open = d_sched.shape[1]
    n_adv = n_open + fb.n_fb
    nb = n1 - n0
    crit_h, k_hold = plant.crit_h, plant.k_hold
    gap = np.empty((nb, n_adv))
    ve = np.empty((nb, n_adv))
    vl = np.empty((nb, n_adv))
    lmin = np.empty((nb, n_adv))
    v_cmd = np.zeros((nb, n_adv))
    for b in range(nb):
        n = n0 + b
        for a in range(n_adv):
            gap[b, a] = g0[n]
            ve[b, a] = e0[n]
            vl[b, a] = e0[n] + r0[n]
            lmin[b, a] = g0[n] - crit_h * e0[n]
    for s in range(d_sched.shape[0]):
        sample = s % k_hold == 0
        for b in range(nb):
            for a in range(n_open):     # the open-loop adversaries: one straight-line body
                g, l_, e = gap[b, a], vl[b, a], ve[b, a]
                vc = _command(g, l_ - e, e, law, cmd)
                vc = vc if sample else v_cmd[b, a]
                v_cmd[b, a] = vc
                g, l_, e = _step(g, l_, e, vc, d_sched[s, a], plant)
                gap[b, a], vl[b, a], ve[b, a] = g, l_, e
                l_now = g - crit_h * e
                lmin[b, a] = l_now if l_now < lmin[b, a] else lmin[b, a]
        for b in range(nb if fb.n_fb else 0):   # the block's feedback lanes: independent chains, interleaved
            a = n_open
            g, l_, e = gap[b, a], vl[b, a], ve[b, a]
            rel = l_ - e
            d = _grad_d(g, rel, e, fb)
            vc = _command(g, rel, e, law, cmd)
            vc = vc if sample else v_cmd[b, a]
            v_cmd[b, a] = vc
            g, l_, e = _step(g, l_, e, vc, d, plant)
            gap[b, a], vl[b, a], ve[b, a] = g, l_, e
            l_now = g - crit_h * e
            lmin[b, a] = l_now if l_now < lmin[b, a] else lmin[b, a]
    for b in range(nb):
        for a in range(n_adv):
            out[a, n0 + b] = lmin[b, a]


@law_jit(parallel=True, error_model="numpy")
def min_target_kernel(g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, d_sched: np.ndarray, fb: Feedback,
                      law: FsLaw, cmd: Command, plant: Plant, out: np.ndarray) -> None:
    """out[a, n] = min over the steps of l(z) for sample n under adversary a.

    Adversaries 0..d_sched.shape[1]-1 play the schedule's column; the fb.n_fb (0 or
    1) after them the grad-V feedback on fb.dv. The step is the numpy
    simulator's: command sampled every k_hold steps, lag model with
    saturation, speeds stopped at 0, gap by the trapezoid rule.
    """
    n_blocks = (g0.size + BLOCK - 1) // BLOCK
    for b in prange(n_blocks):
        n1 = min(g0.size, (b + 1) * BLOCK)
        _min_target_block(b * BLOCK, n1, g0, r0, e0, d_sched, fb, law, cmd, plant, out)


def command_of(controller: FollowerStopperParams | FallbackParams) -> tuple[FsLaw, Command]:
    """The kernels' law and Command for a controller (the fallback's loop carries a valid, unused law)."""
    if isinstance(controller, FallbackParams):
        return FollowerStopperParams().law, Command(True, float(controller.offset))
    return controller.law, Command(False, 0.0)


def plant_of(loop: "ClosedLoop", dt: float, k_hold: int) -> Plant:
    """The kernels' Plant record of a closed loop: its velocity law, criterion, step and command hold."""
    v = loop.vehicle
    return Plant(float(v.tau), float(v.u_min), float(v.u_max), v.model == "literal", float(loop.criterion.h),
                 float(dt), int(k_hold))


def run_compiled(loop: "ClosedLoop", g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, d_sched: np.ndarray,
                 fb: "GradientAdversary | None", dt: float, k_hold: int, progress: ProgressFn | None,
                 order: Sequence[int]) -> np.ndarray:
    """(adversaries, samples) min_t l, rows in the caller's adversary order (`order`: kernel row -> caller row)."""
    law, cmd = command_of(loop.controller)
    plant = plant_of(loop, dt, k_hold)
    if fb is not None:
        ax0, ax1, ax2 = (np.ascontiguousarray(a, dtype=np.float64) for a in fb.axes)
        feedback = Feedback(1, ax0, ax1, ax2, np.ascontiguousarray(fb.dv_drel), float(fb.d_min), float(fb.d_max))
    else:
        feedback = Feedback(0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((2, 2, 2), np.float32), 0.0, 0.0)
    n = g0.size
    kern = np.empty((d_sched.shape[1] + feedback.n_fb, n))
    for c0 in range(0, n, CALL_SAMPLES):
        c1 = min(n, c0 + CALL_SAMPLES)
        part = np.empty((kern.shape[0], c1 - c0))
        min_target_kernel(g0[c0:c1], r0[c0:c1], e0[c0:c1], d_sched, feedback, law, cmd, plant, part)
        kern[:, c0:c1] = part
        if progress is not None:
            progress(c1 / max(n, 1), f"sim {c1}/{n}")
    out = np.empty_like(kern)
    out[list(order)] = kern
    return out


# --------------------------------------------------------------------------- the loop with the actuator
#: a lag play's code per step: tau_a at the interval's low end, at its high end, or the feedback choice
#: "slow to brake, quick to pull" (tau_hi while the delayed request is below a, tau_lo otherwise)
LAG_LO, LAG_HI, LAG_SLOW_BRAKE = 0, 1, 2


class Actuator(NamedTuple):
    """The car's actuator: the lag's exact step factors (fs_ecu.model.actuator.actuator_factors) at both
    ends of the interval, and the dead time as whole steps of the delay line."""

    decay_lo: float
    gain_lo: float
    decay_hi: float
    gain_hi: float
    n_delay: int


class Feedback4(NamedTuple):
    """The grad-V feedback adversary on a 4-D table (n_fb = 1) or none (n_fb = 0, placeholder arrays)."""

    n_fb: int
    ax0: np.ndarray
    ax1: np.ndarray
    ax2: np.ndarray
    ax3: np.ndarray
    dv: np.ndarray        # dV/d(rel_speed) on the 4-D table's nodes
    d_min: float
    d_max: float
    sign: np.ndarray      # per cell (int8): SIGN_NEG, SIGN_NONNEG or SIGN_MIXED, its 16 corners' dv (cell_signs)


#: a cell's corners all have dV/d(rel) < 0 (the lead's answer is d_max anywhere in it), all >= 0 (d_min), or not
SIGN_NONNEG, SIGN_NEG, SIGN_MIXED = 0, 1, 2


def cell_signs(dv: np.ndarray) -> np.ndarray:
    """Per cell of a 4-D grid: SIGN_NEG where its 16 corners' dv are all < 0, SIGN_NONNEG where all are >= 0,
    else SIGN_MIXED (a NaN corner too).

    Why: the grad-V lead only needs the sign of the multilinear dv, and inside a cell it is a sum of
    the corners' dv times weights >= 0 (at least one > 0): all corners < 0 give a sum < 0 and all >= 0 a
    sum >= 0, in floating point too. So the 16-corner sum, the lead's whole cost, is formed only in the
    cells where dv changes sign; the lead is the same, bit for bit.
    """
    neg = np.ones(tuple(n - 1 for n in dv.shape), bool)
    nonneg = neg.copy()
    for bits in itertools.product((0, 1), repeat=dv.ndim):
        corner = dv[tuple(slice(b, b + n - 1) for b, n in zip(bits, dv.shape))]
        neg &= corner < 0
        nonneg &= corner >= 0
    return np.where(neg, SIGN_NEG, np.where(nonneg, SIGN_NONNEG, SIGN_MIXED)).astype(np.int8)


@njit(cache=True, error_model="numpy", inline="always")
def _cell_at(axis: np.ndarray, x: float, i: int) -> int:
    """_cell's index of x (inside the axis), `i` a guess: kept when x is in its cell, else searched as _cell does.

    Why: a trajectory stays in a cell for many steps, so the last step's index is nearly always right
    and the check is two comparisons (no division, no conversion)."""
    last = axis.size - 1
    if 0 <= i < last and axis[i] <= x < axis[i + 1]:
        return i
    i = int((x - axis[0]) * (last / (axis[last] - axis[0])))
    i = 0 if i < 0 else (last if i > last else i)
    while i < last and axis[i + 1] <= x:
        i += 1
    while i >= 0 and axis[i] > x:
        i -= 1
    return 0 if i < 0 else (last - 1 if i > last - 1 else i)


@njit(cache=True, error_model="numpy", inline="always")
def _frac(axis: np.ndarray, x: float, i: int) -> float:
    """_cell's clipped fraction of x in cell i."""
    t = (x - axis[i]) / (axis[i + 1] - axis[i])
    return 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)


@njit(cache=True, error_model="numpy", inline="always")
def _grad_d4(gap: float, rel: float, ego: float, acc: float, ax0: np.ndarray, ax1: np.ndarray, ax2: np.ndarray,
             ax3: np.ndarray, dv: np.ndarray, signs: np.ndarray, d_min: float, d_max: float,
             cells: np.ndarray, b: int, c: int) -> float:
    """GradientAdversary.feedback on a 4-D table (Feedback4's arrays, taken out of it once per block): the
    multilinear rule's 16 corners in its order, formed only in a cell whose corners' dv differ in sign.
    cells[b, c] holds the trajectory's last cell (4 indices, updated here): the guess of _cell_at."""
    if not (ax0[0] <= gap <= ax0[-1] and ax1[0] <= rel <= ax1[-1] and ax2[0] <= ego <= ax2[-1]
            and ax3[0] <= acc <= ax3[-1]):
        return d_min
    i = _cell_at(ax0, gap, cells[b, c, 0])
    j = _cell_at(ax1, rel, cells[b, c, 1])
    k = _cell_at(ax2, ego, cells[b, c, 2])
    m = _cell_at(ax3, acc, cells[b, c, 3])
    cells[b, c, 0], cells[b, c, 1], cells[b, c, 2], cells[b, c, 3] = i, j, k, m
    sign = signs[i, j, k, m]
    if sign != SIGN_MIXED:
        return d_max if sign == SIGN_NEG else d_min
    tx, ty, tz, tw = _frac(ax0, gap, i), _frac(ax1, rel, j), _frac(ax2, ego, k), _frac(ax3, acc, m)
    out = 0.0
    for di in range(2):
        wx = tx if di else 1.0 - tx
        for dj in range(2):
            wy = wx * (ty if dj else 1.0 - ty)
            for dk in range(2):
                wz = wy * (tz if dk else 1.0 - tz)
                for dm in range(2):
                    ww = wz * (tw if dm else 1.0 - tw)
                    out += ww * np.float64(dv[i + di, j + dj, k + dk, m + dm])
    return d_max if out < 0.0 else d_min


class Branches(NamedTuple):
    """The columns of the loop with the actuator in the order they are advanced (slots), and where each
    one branches off another (:func:`branch_plan`).

    Many (lead, lag play) columns play the same schedule for a while (every "lure" lead is at d_max
    until its switch, the alternating lag is tau_lo for its first second): such a column is not
    advanced until its schedule departs from an earlier one's, then starts from that column's state
    (copied whole: the same arithmetic on the same numbers, so every result is bit for bit the one
    of a column advanced from t = 0). Slots are sorted by their start step: the columns advanced at
    step s are slots 0 .. n_active(s) - 1.
    """

    column: np.ndarray    # slot -> column (lead * n_lag + play)
    start: np.ndarray     # slot -> first step it is advanced itself (nondecreasing; 0 for a root)
    parent: np.ndarray    # slot -> slot it copies at its start step (-1 for a root)


def branch_plan(d_sched: np.ndarray, lag_sched: np.ndarray, n_fb: int) -> Branches:
    """The Branches of the columns: open-loop leads (d_sched's columns) then n_fb grad-V leads, each with
    every lag play (lag_sched's columns; a feedback play, code LAG_SLOW_BRAKE, has its own signature).

    A column copies the earlier column that shares its longest prefix of (lead schedule, lag code),
    taken back along that column's own branches until one started strictly before the copy (so the
    parent's state at the copy is its own, advanced through the shared prefix).
    """
    n_steps, n_open = d_sched.shape
    n_lag = lag_sched.shape[1]
    n_col = (n_open + n_fb) * n_lag
    # per column: its lead's d each step (NaN for the feedback lead: equal only to itself, by the flag)
    leads = np.concatenate([d_sched, np.full((n_steps, n_fb), np.nan)], axis=1)
    fb = np.arange(n_open + n_fb) >= n_open
    start = np.zeros(n_col, np.int64)
    parent = np.full(n_col, -1, np.int64)
    for c in range(n_col):
        lc, pc = divmod(c, n_lag)
        best, best_len = -1, 0
        for q in range(c):
            lq, pq = divmod(q, n_lag)
            if fb[lq] != fb[lc]:
                continue
            same = lag_sched[:, pq] == lag_sched[:, pc]
            if not fb[lc]:
                same &= leads[:, lq] == leads[:, lc]
            elif lq != lc:
                continue            # two feedback leads: the same rule, but not assumed the same lead
            n_same = n_steps if same.all() else int(np.argmin(same))
            if n_same > best_len:
                best, best_len = q, n_same
        while best >= 0 and best_len > 0 and start[best] >= best_len:
            best = int(parent[best])   # that column is still its parent's copy then: go back along it
        if best >= 0 and best_len > 0:
            start[c], parent[c] = min(best_len, n_steps), best
    order = np.argsort(start, kind="stable")
    slot_of = np.empty(n_col, np.int64)
    slot_of[order] = np.arange(n_col)
    par = np.where(parent[order] >= 0, slot_of[np.maximum(parent[order], 0)], -1)
    return Branches(order.astype(np.int64), start[order].astype(np.int64), par.astype(np.int64))


@law_jit(error_model="numpy")
def _lagged_block(n0: int, n1: int, g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, a0: np.ndarray,
                  d_sched: np.ndarray, lag_sched: np.ndarray, fb: Feedback4, law: FsLaw, cmd: Command,
                  plant: Plant, act: Actuator, br: Branches, out: np.ndarray) -> None:
    """Samples n0..n1-1 under every (lead adversary, lag play), the actuator's state a in the loop.

    Per step: the command (sampled every k_hold steps), the request it makes (the velocity law),
    the request the actuator sees (the delay line: the dead time), the lag's exact step
    (the model's advance_actuator) with tau_a as the play chooses, the motion with the step's mean
    acceleration, and the standstill rule (the model's hold_at_standstill). The delay line starts
    filled with the request at t = 0. Column of (lead a, play p): a * n_lag + p. A column whose
    schedule is an earlier one's so far is not advanced until it departs (`br`, :class:`Branches`);
    the columns advanced run in one straight-line loop (selects only, so LLVM can vectorise it),
    the grad-V leads' accelerations filled first.
    """
    n_open = d_sched.shape[1]
    n_lag = lag_sched.shape[1]
    n_col = br.column.size
    nb = n1 - n0
    crit_h, k_hold, nd = plant.crit_h, plant.k_hold, act.n_delay
    nbuf = nd if nd > 0 else 1
    delayed = nd > 0
    dlo, glo, dhi, ghi = act.decay_lo, act.gain_lo, act.decay_hi, act.gain_hi
    f0, f1, f2, f3, fdv, fsign, fd_min, fd_max = fb.ax0, fb.ax1, fb.ax2, fb.ax3, fb.dv, fb.sign, fb.d_min, fb.d_max
    lead_of = np.empty(n_col, np.int64)     # per slot: its open-loop lead's column in d_sched (0: grad-V's)
    play_of = np.empty(n_col, np.int64)
    fb_slots = np.empty(n_col, np.int64)
    n_fbs = 0
    for c in range(n_col):
        lead = br.column[c] // n_lag
        play_of[c] = br.column[c] % n_lag
        lead_of[c] = lead if lead < n_open else 0
        if lead >= n_open:
            fb_slots[n_fbs] = c
            n_fbs += 1
    gap = np.empty((nb, n_col))
    ve = np.empty((nb, n_col))
    vl = np.empty((nb, n_col))
    acc = np.empty((nb, n_col))
    lmin = np.empty((nb, n_col))
    v_cmd = np.zeros((nb, n_col))
    line = np.empty((nb, nbuf, n_col))
    codes = np.empty(n_col, np.int8)
    dcol = np.empty((nb, n_col))     # each slot's lead acceleration in the current step
    last_cell = np.zeros((nb, max(n_fbs, 1), 4), np.int64)   # the grad-V trajectories' last cells (a guess only)
    for b in range(nb):
        n = n0 + b
        req0 = _request(_command(g0[n], r0[n], e0[n], law, cmd), e0[n], plant)
        for c in range(n_col):
            gap[b, c] = g0[n]
            ve[b, c] = e0[n]
            vl[b, c] = e0[n] + r0[n]
            acc[b, c] = a0[n]
            lmin[b, c] = g0[n] - crit_h * e0[n]
            for q in range(nbuf):
                line[b, q, c] = req0
    n_active = 0
    for s in range(d_sched.shape[0]):
        sample = s % k_hold == 0
        slot = s % nbuf
        while n_active < n_col and br.start[n_active] <= s:    # columns departing now: their parent's state
            c, p = n_active, br.parent[n_active]
            if p >= 0:
                for b in range(nb):
                    gap[b, c], ve[b, c], vl[b, c], acc[b, c] = gap[b, p], ve[b, p], vl[b, p], acc[b, p]
                    lmin[b, c], v_cmd[b, c] = lmin[b, p], v_cmd[b, p]
                    for q in range(nbuf):
                        line[b, q, c] = line[b, q, p]
            n_active += 1
        for c in range(n_active):
            codes[c] = lag_sched[s, play_of[c]]
        # each slot's lead acceleration for this step: the open-loop leads' from the schedule, the
        # grad-V lead's from the state at the step's start; then one straight-line body for every slot
        for b in range(nb if n_open else 0):
            for c in range(n_active):
                dcol[b, c] = d_sched[s, lead_of[c]]
        for i in range(n_fbs):
            c = fb_slots[i]
            if c < n_active:
                for b in range(nb):
                    dcol[b, c] = _grad_d4(gap[b, c], vl[b, c] - ve[b, c], ve[b, c], acc[b, c], f0, f1, f2, f3, fdv,
                                          fsign, fd_min, fd_max, last_cell, b, i)
        for b in range(nb):
            for c in range(n_active):
                g, l_, e, x = gap[b, c], vl[b, c], ve[b, c], acc[b, c]
                vc = _command(g, l_ - e, e, law, cmd)
                vc = vc if sample else v_cmd[b, c]
                v_cmd[b, c] = vc
                req = _request(vc, e, plant)
                held = line[b, slot, c]
                line[b, slot, c] = req
                seen = held if delayed else req
                code = codes[c]
                hi = (code == LAG_HI) | ((code == LAG_SLOW_BRAKE) & (seen < x))
                x, mean = advance_actuator(x, seen, dhi if hi else dlo, ghi if hi else glo)
                g, l_, e = _move(g, l_, e, mean, dcol[b, c], plant)
                gap[b, c], vl[b, c], ve[b, c] = g, l_, e
                acc[b, c] = hold_at_standstill(x, e)
                l_now = g - crit_h * e
                lmin[b, c] = l_now if l_now < lmin[b, c] else lmin[b, c]
    while n_active < n_col:      # columns that never departed (a duplicate schedule): their parent's result
        p = br.parent[n_active]
        for b in range(nb):
            lmin[b, n_active] = lmin[b, p]
        n_active += 1
    for b in range(nb):
        for c in range(n_col):
            out[br.column[c], n0 + b] = lmin[b, c]


@law_jit(parallel=True, error_model="numpy")
def lagged_min_target_kernel(g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, a0: np.ndarray,
                             d_sched: np.ndarray, lag_sched: np.ndarray, fb: Feedback4, law: FsLaw,
                             cmd: Command, plant: Plant, act: Actuator, br: Branches, out: np.ndarray) -> None:
    """out[a * n_lag + p, n] = min over the steps of l(z) for sample n, lead adversary a, lag play p."""
    n_blocks = (g0.size + BLOCK - 1) // BLOCK
    for b in prange(n_blocks):
        n1 = min(g0.size, (b + 1) * BLOCK)
        _lagged_block(b * BLOCK, n1, g0, r0, e0, a0, d_sched, lag_sched, fb, law, cmd, plant, act, br, out)


def run_compiled_lagged(loop: "ClosedLoop", g0: np.ndarray, r0: np.ndarray, e0: np.ndarray, a0: np.ndarray,
                        d_sched: np.ndarray, lag_sched: np.ndarray, fb: "GradientAdversary | None",
                        act: Actuator, dt: float, k_hold: int, progress: ProgressFn | None,
                        order: Sequence[int]) -> np.ndarray:
    """(adversaries x lag plays, samples) min_t l; row caller_lead * n_lag + play (`order` as run_compiled's)."""
    law, cmd = command_of(loop.controller)
    plant = plant_of(loop, dt, k_hold)
    if fb is not None:
        if len(fb.axes) != 4:
            raise ValueError("the loop with the actuator reads the grad-V adversary from a 4-D table")
        ax = [np.ascontiguousarray(a, dtype=np.float64) for a in fb.axes]
        dv = np.ascontiguousarray(fb.dv_drel)
        feedback = Feedback4(1, ax[0], ax[1], ax[2], ax[3], dv, float(fb.d_min), float(fb.d_max), cell_signs(dv))
    else:
        z = np.zeros(2)
        feedback = Feedback4(0, z, z, z, z, np.zeros((2, 2, 2, 2), np.float32), 0.0, 0.0,
                             np.zeros((1, 1, 1, 1), np.int8))
    n_lag = lag_sched.shape[1]
    n = g0.size
    rows = (d_sched.shape[1] + feedback.n_fb) * n_lag
    kern = np.empty((rows, n))
    step = max(1, CALL_SAMPLES // max(1, n_lag))
    br = branch_plan(d_sched, lag_sched, feedback.n_fb)
    for c0 in range(0, n, step):
        c1 = min(n, c0 + step)
        part = np.empty((rows, c1 - c0))
        lagged_min_target_kernel(g0[c0:c1], r0[c0:c1], e0[c0:c1], a0[c0:c1], d_sched, lag_sched, feedback, law,
                                 cmd, plant, act, br, part)
        kern[:, c0:c1] = part
        if progress is not None:
            progress(c1 / max(n, 1), f"sim {c1}/{n}")
    out = np.empty_like(kern)
    for k_row, c_row in enumerate(order):
        out[c_row * n_lag:(c_row + 1) * n_lag] = kern[k_row * n_lag:(k_row + 1) * n_lag]
    return out
