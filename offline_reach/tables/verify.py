"""`fs-reach verify`: check a table against adversarial closed-loop simulation.

Every simulated lead behaviour gives an upper bound min_t l(z(t)) of the true
value V(z), so a table value above it is an error of the table. From sampled
states (uniform over the grid box, and uniform inside the grid cells the
V = 0 boundary crosses) the closed loop is simulated under the adversary set
of :func:`offline_reach.sim.simulate.default_adversaries` (constant d_min and
d_max, bang-bang sequences, and the lead minimising grad V . f from the
table's own gradient), and three figures are reported:

1. unsafe-side excess: max over samples of V(z) - min_t l(z(t));
2. false-safe states: V(z) > 0 although an adversary drove l <= 0;
3. conservatism: the share of V <= 0 states from which no adversary found a
   violation.

A table fails when the excess exceeds `excess_tol` (0.05 m) or any state is
false-safe. A table with far-edge clamps (:mod:`offline_reach.tables.edges`) is also
sampled beyond them (`edge_frac` of the samples, drawn after the in-grid ones
from their own stream, so the in-grid samples of a seed never change), read
there the way the guard reads it, and counted in the same figures.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.table import SafetyTable

from offline_reach.progress import ProgressFn
from offline_reach.sim.simulate import ClosedLoop, default_adversaries, hold_steps, simulate_min_target

__all__ = ["VerifyReport", "sample_states", "sample_beyond_edges", "boundary_cells", "verify_table", "EXCESS_TOL", "DEFAULT_SEED"]

EXCESS_TOL = 0.05        # m, the largest tolerated unsafe-side excess
DEFAULT_SEED = 20260715  # verify's default seed; the tightening (and the first check, 20260714) used others
DEFAULT_DT = 0.01        # s, simulation step (dt = 0.005 changes min l by < 0.02 m)


def sample_beyond_edges(table: SafetyTable, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """n states beyond the table's clamped far edges (each sample beyond one of them, uniform); one array
    per table axis (a 4-D table's accel uniform over its axis)."""
    from offline_reach.tables.edges import BEYOND
    axes = dict(zip(table.axis_names, table.axes))
    clamped = [name for name, on in zip(("gap", "rel_speed"), table.edge_clamps) if on]
    if not clamped or n < 1:
        return tuple(np.zeros(0) for _ in axes)
    which = rng.integers(0, len(clamped), n)
    out = {name: rng.uniform(a[0], a[-1], n) for name, a in axes.items()}
    for i, name in enumerate(clamped):
        a = axes[name]
        m = which == i
        out[name][m] = rng.uniform(a[-1], a[-1] + BEYOND[name](a), int(m.sum()))
    return tuple(out[name] for name in axes)


def boundary_cells(value: np.ndarray) -> np.ndarray:
    """Indices (k, ndim) of the grid cells whose 2^ndim corners do not all share the sign of V > 0."""
    v = value > 0
    corners = [v[tuple(slice(b, v.shape[d] - 1 + b) for d, b in enumerate(bits))]
               for bits in itertools.product((0, 1), repeat=v.ndim)]
    any_safe = np.logical_or.reduce(corners)
    all_safe = np.logical_and.reduce(corners)
    return np.argwhere(any_safe & ~all_safe)


def sample_states(table: SafetyTable, n: int, rng: np.random.Generator,
                  boundary_frac: float = 0.5) -> tuple[np.ndarray, ...]:
    """n states: uniform over the grid box, and a share uniform inside boundary cells.

    Returns one array per table axis (gap, rel_speed, ego_speed[, ego_accel]) and a bool array
    `near` (from a boundary cell). Continuous uniform draws: with probability 1 no sample is a
    grid node.
    """
    if n < 1:
        raise ValueError(f"need at least 1 sample, got {n}")
    axes = table.axes
    cells = boundary_cells(table.value)
    n_b = int(round(n * boundary_frac)) if len(cells) else 0
    n_u = n - n_b
    uni = [rng.uniform(a[0], a[-1], n_u) for a in axes]
    pick = cells[rng.integers(0, len(cells), n_b)] if n_b else np.zeros((0, len(axes)), int)
    bnd = []
    for d, a in enumerate(axes):
        i = pick[:, d]
        bnd.append(a[i] + rng.uniform(0.0, 1.0, n_b) * (a[i + 1] - a[i]))
    out = [np.concatenate([u, b]) for u, b in zip(uni, bnd)]
    near = np.concatenate([np.zeros(n_u, bool), np.ones(n_b, bool)])
    return (*out, near)


@dataclass
class VerifyReport:
    """The verification figures (JSON-friendly via .to_dict())."""

    table: str
    n_samples: int
    n_near_boundary: int
    seed: int
    dt: float
    horizon_s: float
    adversaries: list[str]
    excess_max: float
    excess_state: dict[str, Any]
    excess_p99: float
    n_false_safe: int
    false_safe_examples: list[dict[str, Any]]
    n_unsafe_table: int
    n_unsafe_confirmed: int
    conservatism: float
    safe_share: float
    worst_adversary_counts: dict[str, int]
    excess_tol: float
    passed: bool
    wall_s: float
    hold_s: float = 0.0   # command zero-order hold actually simulated (whole dt steps; 0 = every step)
    n_beyond_edges: int = 0          # of n_samples: drawn beyond the clamped far edges
    edge_excess_max: float | None = None
    edge_false_safe: int = 0
    actuator: str | None = None      # a 4-D table's check: the actuator interval simulated
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def summary(self) -> str:
        ex = self.excess_state
        accel = f" accel={ex['ego_accel']:.3f}" if "ego_accel" in ex else ""
        lines = [
            f"table        {self.table}",
            f"samples      {self.n_samples} ({self.n_near_boundary} in V=0 boundary cells), seed {self.seed}, "
            f"dt {self.dt} s, horizon {self.horizon_s} s, {len(self.adversaries)} adversaries, "
            f"command hold {f'{self.hold_s:g} s' if self.hold_s > 0 else 'none (every step)'}",
            *([f"actuator     {self.actuator} (every lead adversary with every lag play)"] if self.actuator else []),
            f"(1) unsafe-side excess  max V - min_t l = {self.excess_max:+.4f} m (tolerance {self.excess_tol} m; "
            f"p99 {self.excess_p99:+.4f} m)",
            f"    at gap={ex.get('gap', float('nan')):.3f} rel={ex.get('rel_speed', float('nan')):.3f} "
            f"ego={ex.get('ego_speed', float('nan')):.3f}"
            f"{accel}: V={ex.get('V', float('nan')):.4f}, "
            f"min l={ex.get('min_l', float('nan')):.4f} ({ex.get('adversary', '')})",
            f"(2) false-safe states   {self.n_false_safe}",
            *([f"    beyond the clamped far edges: {self.n_beyond_edges} samples, excess max "
               f"{self.edge_excess_max:+.4f} m, {self.edge_false_safe} false-safe"] if self.n_beyond_edges else []),
            f"(3) conservatism        {self.conservatism * 100:.2f}% of the {self.n_unsafe_table} V<=0 states "
            f"had no violation found",
            f"    safe share {self.safe_share * 100:.1f}%, wall {self.wall_s:.1f} s",
            f"RESULT       {'PASS' if self.passed else 'FAIL'}",
        ]
        return "\n".join(lines)


def _state(pts: dict[str, np.ndarray], v: np.ndarray, s: np.ndarray, names: list[str],
           who: np.ndarray, i: int) -> dict[str, Any]:
    return {**{k: float(x[i]) for k, x in pts.items()}, "V": float(v[i]),
            "min_l": float(s[i]), "adversary": names[int(who[i])]}


@dataclass(frozen=True)
class VerifySettings:
    """How a table is checked: the samples, the simulation and the pass threshold (the defaults are the
    shipped tables' check)."""

    n_samples: int = 100_000
    seed: int = DEFAULT_SEED
    dt: float = DEFAULT_DT
    boundary_frac: float = 0.5      # share of the samples drawn near V = 0
    excess_tol: float = EXCESS_TOL
    horizon_s: float | None = None  # None: the table's own horizon
    chunk: int = 2000
    hold_s: float = 0.0             # the command period held (zero-order hold); 0: every step
    edge_frac: float = 0.1          # more states beyond the far-edge clamps, as a share of n_samples
    engine: str = "auto"
    actuator: ActuatorParams | None = None   # a 4-D table against another lag interval (the check's power)


def verify_table(table: SafetyTable, settings: VerifySettings = VerifySettings(),
                 progress: ProgressFn | None = None) -> VerifyReport:
    """Simulate sampled states under the adversary set; return the figures.

    settings.engine: the simulator (simulate_min_target's: compiled by default, 'numpy' the reference).
    With far-edge clamps, n_samples * edge_frac more states are drawn beyond them.
    `hold_s` > 0 holds the controller command over each command period (the
    ECU's sampling), rounded to a whole number of dt steps; 0 re-evaluates
    it every step (the loop the tables were solved for).

    A 4-D table (ego_accel axis) is checked on the loop with the car's actuator: its accel axis
    is sampled too, every lead adversary is played with every lag play of the table's interval
    (default_lag_plays) and the dead time at its bound. `actuator` checks it against another
    interval instead (a lag outside the table's must find violations: the check's power).
    """
    s = settings
    n_samples, seed, dt, boundary_frac, excess_tol = s.n_samples, s.seed, s.dt, s.boundary_frac, s.excess_tol
    horizon_s, chunk, hold_s, edge_frac, engine, actuator = s.horizon_s, s.chunk, s.hold_s, s.edge_frac, s.engine, s.actuator
    t0 = time.monotonic()
    k_hold = hold_steps(hold_s, dt)
    loop = ClosedLoop.from_meta(table.meta)
    if actuator is not None:
        if table.ndim != 4:
            raise ValueError(f"{table.source}: only a 4-D table (ego_accel axis) is checked against an actuator")
        loop = replace(loop, actuator=actuator)
    T = float(table.meta["horizon_s"] if horizon_s is None else horizon_s)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"table horizon_s must be a positive number, got {T!r}")
    rng = np.random.default_rng(seed)
    *pts, near = sample_states(table, n_samples, rng, boundary_frac)
    n_in = pts[0].size
    beyond_pts = sample_beyond_edges(table, int(round(n_samples * edge_frac)), np.random.default_rng([seed, 1]))
    if beyond_pts[0].size:
        pts = [np.concatenate([p, q]) for p, q in zip(pts, beyond_pts)]
        near = np.concatenate([near, np.zeros(beyond_pts[0].size, bool)])
    g, r, e = pts[:3]
    accel0 = pts[3] if table.ndim == 4 else None
    v = table.interpolate(*pts, clamp_edges=True)
    advs = default_adversaries(loop.disturbance, T, table)
    sim = simulate_min_target(loop, g, r, e, advs, T, dt=dt, chunk=chunk, progress=progress,
                              hold_s=hold_s, engine=engine, accel0=accel0)
    worst, who = sim.worst, sim.worst_adversary
    names = sim.adversaries
    excess = v - worst
    i_max = int(np.argmax(excess))
    false_safe = np.flatnonzero((v > 0) & (worst <= 0))
    order = false_safe[np.argsort(-excess[false_safe])][:10]
    unsafe = v <= 0
    n_unsafe = int(unsafe.sum())
    confirmed = int((unsafe & (worst <= 0)).sum())
    counts = np.bincount(who, minlength=len(names))
    ex_max = float(excess[i_max])
    beyond = slice(n_in, g.size)
    named = dict(zip(table.axis_names, pts))
    report = VerifyReport(
        table=table.source, n_samples=int(g.size), n_near_boundary=int(near.sum()), seed=int(seed),
        dt=float(dt), horizon_s=T, adversaries=names,
        excess_max=ex_max, excess_state=_state(named, v, worst, names, who, i_max),
        excess_p99=float(np.percentile(excess, 99)),
        n_false_safe=int(false_safe.size),
        false_safe_examples=[_state(named, v, worst, names, who, int(i)) for i in order],
        n_unsafe_table=n_unsafe, n_unsafe_confirmed=confirmed,
        conservatism=float((n_unsafe - confirmed) / n_unsafe) if n_unsafe else 0.0,
        safe_share=float((~unsafe).mean()),
        worst_adversary_counts={nm: int(c) for nm, c in zip(names, counts)},
        excess_tol=float(excess_tol),
        passed=bool(ex_max <= excess_tol and false_safe.size == 0),
        wall_s=time.monotonic() - t0,
        hold_s=float(k_hold * dt) if hold_s > 0 else 0.0,
        n_beyond_edges=int(g.size - n_in),
        edge_excess_max=float(excess[beyond].max()) if g.size > n_in else None,
        edge_false_safe=int(((v[beyond] > 0) & (worst[beyond] <= 0)).sum()),
        actuator=loop.actuator.describe() if table.ndim == 4 else None,
    )
    if hold_s > 0 and not math.isclose(report.hold_s, hold_s, rel_tol=1e-9, abs_tol=1e-12):
        report.notes.append(f"hold {hold_s:g} s rounded to {k_hold} step(s) of dt {dt:g} s = {k_hold * dt:g} s")
    return report
