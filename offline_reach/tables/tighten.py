"""Make a solved table sound: never above what an adversary can force.

A WENO5/Lax-Friedrichs solve of this closed loop overstates V on the unsafe
side (the dynamics are only piecewise smooth, switching bands can be
narrower than a cell). Every simulated lead behaviour gives an upper bound
min_t l(z(t)) of the true V(z), so the table is tightened in two steps:

1. **Nodes.** V_node = min(V_hj, S_node), S_node = min over the adversary
   set of min_t l simulated from the node (the adversary set of
   :func:`offline_reach.sim.simulate.default_adversaries`, with the lead that
   minimises grad V . f from the HJ table's gradient). To save time every
   node is simulated with a coarse step (`screen_dt` = 0.025 s), whose
   error against dt = 0.01 s is bounded: S_node = S_screen - e with
   e = `screen_error` (0.25 m; 0.17 m was the largest seen on random states),
   checked on `check_nodes` random nodes simulated at dt (which keep their
   dt value) and raised to 1.5x the largest error seen there if that is
   larger. (`refine=True` instead re-simulates at dt every node with
   V_hj > S_screen - `screen_delta`: more precise, about twice the time.)
   A 4-D table (the loop with the actuator) is screened at dt itself
   (`lagged_screen_dt`): there a coarser step moves min l by metres (its
   feedback plays switch on other instants), so S_node is the dt simulation.
2. **Between nodes.** Multilinear interpolation of correct node values can
   still exceed the truth inside a cell where V is convex or kinked (a
   convex kink: the controller switching inside the cell). Every node is
   lowered by the largest of, over the cells it is a corner of,

   * the convexity margin: `curvature_factor` (0.5) times the sum over the
     axes of the positive second differences of the node simulations at the
     cell's corners (interpolation overshoots a convex function by f''h^2/8
     per axis, a convex kink by up to a quarter of its slope jump times h:
     both are at most half the second difference);
   * the sampled margin: for `rounds` rounds, off-node states are drawn
     (uniform over the box and inside the V = 0 boundary cells; seeds
     `seed`, `seed+1`, ..., never the seed of `fs-reach verify`), simulated,
     and each defect interp(z) - min_t l(z) is recorded for its cell, spread
     to the neighbouring cells (3^ndim max filter: kinks are surfaces that
     cross neighbouring cells) and multiplied by `factor`;

   plus a uniform `floor`. Lowering all 2^ndim corners of a cell by m lowers the
   interpolant in it by exactly m.
3. **Far field.** V -> V - far_delta * clip(|V| - far_band, 0, 1)
   (:func:`far_field_shift`): a strictly increasing map that lowers V by
   up to 0.75 m away from the boundary and leaves |V| < 1 m untouched.

Adversaries: the full verify set; under the guard's fallback only constant
d_min, which is then provably the worst case (see tightening_adversaries).
The result is then verified with `fs-reach verify` on samples of another
seed (off-node, independent of both steps). meta['soundness'] records what
was done and the figures.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np
from scipy.ndimage import maximum_filter

from fs_ecu.model.controller import FallbackParams
from fs_ecu.model.table import SafetyTable

from offline_reach.progress import ProgressFn
from offline_reach.sim.simulate import (ClosedLoop, ConstantAdversary, SimResult, default_adversaries,
                                        simulate_min_target)
from offline_reach.tables.verify import sample_states

__all__ = ["TightenSettings", "tighten_table", "tightening_adversaries", "convexity", "far_field_shift",
           "replace_value",
           "float32_floor", "TIGHTEN_SEED"]

TIGHTEN_SEED = 7100  # first seed of the between-node rounds (verify defaults to another)


@dataclass(frozen=True)
class TightenSettings:
    dt: float = 0.01              # s, simulation step (as verify)
    screen_dt: float = 0.025      # s, step of the screening pass over all nodes
    screen_delta: float = 0.5     # m, (refine mode) nodes with V_hj > S_screen - delta get the dt simulation
    refine: bool = False          # True: re-simulate those nodes at dt; False: use S_screen - screen_error
    screen_error: float = 0.25    # m, (bound mode) bound on |S_screen - S_dt|, checked on check_nodes
    check_nodes: int = 20_000     # (bound mode) random nodes simulated at dt to check screen_error
    curvature_factor: float = 0.5 # margin = factor * sum of positive 2nd differences of the node sims
    rounds: int = 1               # between-node sampling rounds
    samples_per_round: int = 30_000
    boundary_frac: float = 0.5    # share of each round's samples inside V = 0 boundary cells
    factor: float = 1.25          # safety factor on the measured cell defects
    floor: float = 0.02           # m, uniform margin subtracted everywhere
    far_delta: float = 0.75       # m, extra lowering where |V| >= far_band + 1 m (see far_field_shift)
    far_band: float = 1.0         # m, |V| below this is left as it is
    seed: int = TIGHTEN_SEED
    chunk: int = 2000
    #: s, the screen's step on a table with the actuator (4-D): dt itself, so the screen is the dt
    #: simulation (no step bound). Off dt the loop with the actuator moves by metres (the grad-V lead
    #: and the slow-brake lag are feedback on the state, and their switches fall on other instants).
    lagged_screen_dt: float = 0.01

    def to_meta(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("dt", "screen_dt", "screen_delta", "refine", "screen_error",
                                              "check_nodes", "curvature_factor", "rounds", "samples_per_round", "boundary_frac", "factor",
                                              "far_delta", "far_band",
                                              "floor", "seed")}


def float32_floor(v: np.ndarray) -> np.ndarray:
    """float32 values never above the float64 input (rounding must not raise V)."""
    out = np.asarray(v, np.float64).astype(np.float32)
    up = out.astype(np.float64) > v
    out[up] = np.nextafter(out[up], np.float32(-np.inf))
    return out


def replace_value(table: SafetyTable, value: np.ndarray, extra: dict[str, Any] | None = None) -> SafetyTable:
    """A copy of `table` with another value array (rounded down to float32) and extra meta keys."""
    meta = dict(table.meta)
    if extra:
        meta.update(extra)
    return SafetyTable(table.gap, table.rel_speed, table.ego_speed, float32_floor(value), meta, source=table.source,
                       ego_accel=table.ego_accel)


def far_field_shift(value: np.ndarray, delta: float, band: float = 1.0) -> np.ndarray:
    """phi(V) = V - delta * clip(|V| - band, 0, 1): lower V by up to delta away from V = 0.

    Why: the grad V . f adversary of verify follows the *tightened* table's
    gradient, a feedback law the node simulations (HJ gradient) never played;
    far from the boundary, where the margins bend V most, it found up to
    0.35 m below the tightened values (no false-safe state). phi is strictly
    increasing for delta < 1, so every finite difference keeps its sign (the
    adversary's choices on the node gradient are unchanged), V > 0 is kept
    exactly where it was (|V| < band untouched: the safe set, the data
    fractions and the conservatism do not change), and V only goes down.
    """
    if not (0.0 <= delta < 1.0) or band < 0:
        raise ValueError(f"need 0 <= far_delta < 1 and far_band >= 0, got {delta}, {band}")
    v = np.asarray(value, np.float64)
    return v - delta * np.clip(np.abs(v) - band, 0.0, 1.0)


def _cell_index(axes: tuple[np.ndarray, ...], pts: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    return tuple(np.clip(np.searchsorted(a, x, side="right") - 1, 0, a.size - 2) for a, x in zip(axes, pts))


def _corners(ndim: int) -> list[tuple[int, ...]]:
    return list(itertools.product((0, 1), repeat=ndim))


def _cells_to_nodes(cell: np.ndarray) -> np.ndarray:
    """Per node: the largest value among the up-to-2^ndim cells it is a corner of."""
    p = np.pad(cell, 1, mode="constant", constant_values=0.0)
    n = tuple(s + 1 for s in cell.shape)
    out = np.zeros(n)
    for bits in _corners(cell.ndim):
        np.maximum(out, p[tuple(slice(b, b + m) for b, m in zip(bits, n))], out=out)
    return out


def _nodes_to_cells(node: np.ndarray) -> np.ndarray:
    """Per cell: the largest value among its 2^ndim corner nodes."""
    c = tuple(n - 1 for n in node.shape)
    out = np.full(c, -np.inf)
    for bits in _corners(node.ndim):
        np.maximum(out, node[tuple(slice(b, b + m) for b, m in zip(bits, c))], out=out)
    return out


def convexity(s_node: np.ndarray) -> np.ndarray:
    """Sum over the axes of the positive parts of the second differences (m), per node.

    Multilinear interpolation overshoots a function by about f'' h^2 / 8 per axis
    where it is convex, and by up to a quarter of the slope jump times h at a
    convex kink (the second difference there is the slope jump times h).
    Edge nodes take their neighbour's value. Any number of axes (3, or 4 with ego_accel).
    """
    out = np.zeros_like(s_node, dtype=np.float64)
    nd = s_node.ndim
    for ax in range(nd):
        d2 = np.zeros_like(out)
        c = [slice(None)] * nd
        lo = [slice(None)] * nd
        hi = [slice(None)] * nd
        c[ax], lo[ax], hi[ax] = slice(1, -1), slice(0, -2), slice(2, None)
        d2[tuple(c)] = s_node[tuple(lo)] - 2.0 * s_node[tuple(c)] + s_node[tuple(hi)]
        for edge, inner in ((0, 1), (-1, -2)):
            e: list[slice | int] = [slice(None)] * nd
            i: list[slice | int] = [slice(None)] * nd
            e[ax], i[ax] = edge, inner
            d2[tuple(e)] = d2[tuple(i)]
        out += np.maximum(d2, 0.0)
    return out


def tightening_adversaries(loop: ClosedLoop, horizon_s: float, table: SafetyTable) -> list:
    """The adversary set used to tighten.

    Under the guard's fallback the ego's speed does not depend on the lead, so
    every lead position is smallest, at every time, when the lead brakes at
    d_min throughout: constant d_min is then the exact worst case and the
    only one simulated (with the actuator too: the request, the lag play and a
    depend on the ego alone). Otherwise: the full verify set.
    """
    if isinstance(loop.controller, FallbackParams):
        return [ConstantAdversary(loop.disturbance.d_min, name="const_dmin")]
    return default_adversaries(loop.disturbance, horizon_s, table)


def _simulate(loop: ClosedLoop, pts: Sequence[np.ndarray], advs: list, T: float, dt: float, chunk: int,
              engine: str, progress: ProgressFn | None) -> SimResult:
    """min_t l from (gap, rel, ego[, accel]) states: a fourth coordinate is the actuator's state."""
    return simulate_min_target(loop, pts[0], pts[1], pts[2], advs, T, dt=dt, chunk=chunk, engine=engine,
                               progress=progress, accel0=pts[3] if len(pts) == 4 else None)


def tighten_table(table: SafetyTable, settings: TightenSettings = TightenSettings(),
                  progress: ProgressFn | None = None, engine: str = "auto") -> tuple[SafetyTable, dict[str, Any]]:
    """Tighten a solved table (see the module docstring); returns the table and the record.

    engine: the simulator (simulate_min_target's; the results agree to 1e-9 m).
    """
    t0 = time.monotonic()
    s = settings
    if table.ndim == 4:
        s = replace(s, screen_dt=s.lagged_screen_dt)
    exact = math.isclose(s.screen_dt, s.dt, rel_tol=1e-12, abs_tol=0.0)   # the screen is the dt simulation
    loop = ClosedLoop.from_meta(table.meta)
    T = float(table.meta["horizon_s"])
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"table horizon_s must be a positive number, got {T!r}")
    axes = table.axes              # a 4-D table's nodes and samples carry the actual acceleration too
    v_hj = table.value.astype(np.float64)
    n_nodes = v_hj.size
    # progress work units: the screening pass costs ~screen_dt/dt of a dt pass
    n_screen = max(1, int(n_nodes * s.dt / s.screen_dt))
    total = n_screen + (0 if exact else n_nodes // 2) + s.rounds * s.samples_per_round  # refined after the screen

    def sub(offset: int, size: int) -> ProgressFn | None:
        if progress is None:
            return None
        return lambda f, label: progress((offset + f * size) / total, label)

    # 1. nodes: a screening pass at screen_dt over all nodes, then the dt pass where
    #    V_hj is within screen_delta of (or above) the screened bound.
    nodes = np.meshgrid(*axes, indexing="ij")
    advs = tightening_adversaries(loop, T, table)
    screen = _simulate(loop, nodes, advs, T, s.screen_dt, s.chunk, engine, sub(0, n_screen))
    s_screen = screen.worst.reshape(v_hj.shape)
    if exact:
        # Every node simulated at dt: S_node is the dt simulation itself, nothing to bound or refine.
        s_node = s_screen
        cand = np.ones(v_hj.shape, bool)
        screen_err_max, screen_bound, delta = 0.0, 0.0, None
    elif s.refine:
        # Nodes re-simulated with dt: V_hj within delta of the screened bound. If the
        # screen's step error (measured on those nodes) exceeds delta / 2, delta is
        # widened to 2x the largest error seen and the newly included nodes are
        # simulated too, until it does not.
        s_node = s_screen.copy()
        done_mask = np.zeros(v_hj.shape, bool)
        delta = s.screen_delta
        screen_err_max = 0.0
        while True:
            cand = (v_hj > s_screen - delta) & ~done_mask
            total = n_screen + int(done_mask.sum() + cand.sum()) + s.rounds * s.samples_per_round
            if cand.any():
                fine = _simulate(loop, [x[cand] for x in nodes], advs, T, s.dt, s.chunk, engine,
                                 sub(n_screen + int(done_mask.sum()), int(cand.sum())))
                s_node[cand] = fine.worst
                screen_err_max = max(screen_err_max, float(np.abs(s_screen[cand] - fine.worst).max()))
                done_mask |= cand
                del fine
            if screen_err_max <= 0.5 * delta:
                break
            delta = 2.0 * screen_err_max
        cand = done_mask
        screen_bound = None
    else:
        # Bound mode: S_dt >= S_screen - e. e is checked on random nodes simulated at dt
        # and raised to 1.5x the largest error seen there if that exceeds it.
        rng = np.random.default_rng(s.seed - 1)
        pick = rng.choice(n_nodes, size=min(s.check_nodes, n_nodes), replace=False)
        total = n_screen + pick.size + s.rounds * s.samples_per_round
        chk = _simulate(loop, [x.ravel()[pick] for x in nodes], advs, T, s.dt, s.chunk, engine,
                        sub(n_screen, pick.size))
        err = s_screen.ravel()[pick] - chk.worst
        screen_err_max = float(np.abs(err).max())
        screen_bound = max(s.screen_error, 1.5 * float(err.max()))
        s_node = s_screen - screen_bound
        s_node.ravel()[pick] = np.minimum(s_node.ravel()[pick], chk.worst)
        cand = np.zeros(v_hj.shape, bool)
        cand.ravel()[pick] = True
        delta = None
        del chk
    del nodes
    v1 = np.minimum(v_hj, s_node)
    lowered = v_hj - v1
    record: dict[str, Any] = {
        "method": "node_min_with_simulation+convexity_margin+sampled_cell_margin+floor",
        "settings": s.to_meta(),
        "node_adversaries": screen.adversaries,
        "nodes_simulated_at_dt": int(cand.sum()),
        "nodes_simulated_at_dt_share": float(cand.mean()),
        "screen_step_error_max_m": screen_err_max,
        "screen_delta_used_m": delta,
        "screen_bound_used_m": screen_bound,
        "nodes_lowered": int((lowered > 0).sum()),
        "nodes_lowered_share": float((lowered > 0).mean()),
        "node_lowering_max_m": float(lowered.max()),
        "node_lowering_p99_m": float(np.percentile(lowered, 99)),
        "hj_safe_nodes_made_unsafe": int(((v_hj > 0) & (v1 <= 0)).sum()),
    }
    del screen
    # 2a. deterministic convexity margin, per cell (max over its corners), back to nodes;
    #     from the screened bound (one step size everywhere: no seams between passes)
    conv_cell = s.curvature_factor * _nodes_to_cells(convexity(s_screen))
    base = replace_value(table, v1)
    # 2b. sampled cell defects, measured against the node-tightened table `base`
    cell_defect = np.zeros(conv_cell.shape)

    def margin_now() -> np.ndarray:
        spread = maximum_filter(cell_defect, size=3, mode="nearest")
        return _cells_to_nodes(np.maximum(conv_cell, s.factor * spread)) + s.floor

    margin = margin_now()
    current = replace_value(table, v1 - margin)
    rounds = []
    done = n_screen + (0 if exact else int(cand.sum()))
    total = done + s.rounds * s.samples_per_round
    for rnd in range(s.rounds):
        rng = np.random.default_rng(s.seed + rnd)
        *pts, _near = sample_states(current, s.samples_per_round, rng, s.boundary_frac)
        advs = tightening_adversaries(loop, T, current)
        res = _simulate(loop, pts, advs, T, s.dt, s.chunk, engine, sub(done, s.samples_per_round))
        done += s.samples_per_round
        before = current.interpolate(*pts)
        defect = base.interpolate(*pts) - res.worst
        idx = _cell_index(axes, tuple(pts))
        pos = defect > 0
        np.maximum.at(cell_defect, tuple(i[pos] for i in idx), defect[pos])
        margin = margin_now()
        current = replace_value(table, v1 - margin)
        after = current.interpolate(*pts)
        rounds.append({
            "seed": s.seed + rnd, "samples": int(s.samples_per_round),
            "defect_vs_node_tightened_max_m": float(defect.max()),
            "excess_before_m": float((before - res.worst).max()),
            "false_safe_before": int(((before > 0) & (res.worst <= 0)).sum()),
            "excess_after_m": float((after - res.worst).max()),
            "false_safe_after": int(((after > 0) & (res.worst <= 0)).sum()),
        })
    record.update(
        rounds=rounds,
        margin_max_m=float(margin.max()),
        margin_mean_m=float(margin.mean()),
        margin_p99_m=float(np.percentile(margin, 99)),
        safe_share_hj=float((v_hj > 0).mean()),
        safe_share_tightened=float((current.value > 0).mean()),
        wall_s=round(time.monotonic() - t0, 1),
    )
    record.update(far_field_shift={"delta_m": s.far_delta, "band_m": s.far_band})
    final = replace_value(table, far_field_shift(v1 - margin, s.far_delta, s.far_band), {"soundness": record})
    return final, record
