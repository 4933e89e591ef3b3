"""The peer solve for bench_reach.py: the same problem in hj_reachability 0.7.0 (JAX, CPU).

Run by bench_reach.py in a separate interpreter that has hj_reachability, jax and
this project installed (e.g. a separate venv's bin/python). It builds the very
same per-point dynamics arrays (offline_reach.solver.dynamics, numpy only; a(z) from
the fs_ecu controller) and hands hj_reachability a Dynamics whose Hamiltonian
and partial max magnitudes look them up at each grid state, with its
'very_high' accuracy (WENO5 + TVD-RK3), local-local Lax-Friedrichs, linear
extrapolation boundaries, the backwards_reachable_tube postprocessor and the
same CFL number. One short warm-up solve pays the JIT compile first; it is
reported separately. Prints one JSON line; writes V to --out (npz) if given.

A config with an ego_accel axis (e.g. paper_lagged) poses the 4-D actuator
problem the same way: the arrays of offline_reach.solver.dynamics.ActuatorDynamics,
including the accel axis' adversarial rate interval [extra_lo, extra_hi], enter
the Hamiltonian as min(p_a * rate_lo, p_a * rate_hi) and the accel axis' partial
max magnitude as max(|rate_lo|, |rate_hi|), exactly as our kernel's fourth axis.

    python benchmarks/hj_peer.py --config paper --n 61 --horizon 10 [--out v.npz]
    python benchmarks/hj_peer.py --config paper_lagged --n 31 21 21 11 --horizon 10
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="paper")
    ap.add_argument("--n", type=int, nargs="+", default=None,
                    help="points per axis (one value: every axis of a 3-D grid); default 61^3, or a 4-D config's grid")
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--cfl", type=float, default=0.75)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    import jax
    import jax.numpy as jnp
    import hj_reachability as hj

    from offline_reach.solver.grid import Grid
    from offline_reach.tables.config import GridSpec, load_reach_config
    from offline_reach.tables.solve import target_values

    cfg = load_reach_config(args.config)
    ndim = len(cfg.grid.n)
    if args.n is None:
        n = (61,) * 3 if ndim == 3 else tuple(cfg.grid.n)
    else:
        n = tuple(args.n) * 3 if len(args.n) == 1 and ndim == 3 else tuple(args.n)
    if len(n) != ndim:
        print(f"hj_peer: --n needs {ndim} values for config {args.config!r}, got {list(n)}", file=sys.stderr)
        raise SystemExit(2)
    cfg = cfg.replace(grid=GridSpec(cfg.grid.lo, cfg.grid.hi, n), horizon_s=args.horizon, cfl=args.cfl)
    if cfg.grid.gap_grading != 1.0:
        raise SystemExit("hj_peer: graded gap axes are not supported by the peer (uniform grids only)")
    grid = Grid.from_spec(cfg.grid)
    dyn = cfg.dynamics.on_grid(grid)
    lo = jnp.array(cfg.grid.lo)
    dx = jnp.array(grid.spacing)
    tables = [jnp.asarray(a) for a in (dyn.gap_rate, dyn.lead_lo, dyn.lead_hi, dyn.ego_lo, dyn.ego_hi)]
    if ndim == 4:
        tables += [jnp.asarray(dyn.extra_lo[0]), jnp.asarray(dyn.extra_hi[0])]

    class GridLookupDynamics(hj.dynamics.Dynamics):
        """f looked up at the grid state (hj evaluates only at grid states)."""

        def __init__(self) -> None:
            box = hj.sets.Box(jnp.zeros(1), jnp.zeros(1))
            super().__init__("max", "min", box, box)

        def _at(self, state):
            i, j, k = [jnp.round(x).astype(jnp.int32) for x in (state - lo) / dx]
            gr, llo, lhi, elo, ehi = tables
            return gr[j, k], llo[j, k], lhi[j, k], elo[i, j, k], ehi[i, j, k]

        def __call__(self, state, control, disturbance, time):
            raise NotImplementedError

        def optimal_control_and_disturbance(self, state, time, grad_value):
            raise NotImplementedError

        def hamiltonian(self, state, time, value, grad_value):
            gr, llo, lhi, elo, ehi = self._at(state)
            p0, p1, p2 = grad_value
            q = p2 - p1
            return p0 * gr + jnp.minimum(p1 * llo, p1 * lhi) + jnp.maximum(q * elo, q * ehi)

        def partial_max_magnitudes(self, state, time, value, grad_value_box):
            gr, llo, lhi, elo, ehi = self._at(state)
            return jnp.array([jnp.abs(gr), jnp.maximum(jnp.abs(lhi - elo), jnp.abs(llo - ehi)),
                              jnp.maximum(jnp.abs(elo), jnp.abs(ehi))])

    class GridLookupDynamics4D(GridLookupDynamics):
        """The 4-D actuator model: the lead, the ego's actual acceleration a (held at standstill) and
        the adversarial rate of a, all looked up at the grid state."""

        def _at(self, state):
            i, j, k, m = [jnp.round(x).astype(jnp.int32) for x in (state - lo) / dx]
            gr, llo, lhi, elo, ehi, xlo, xhi = tables
            return (gr[j, k, m], llo[j, k, m], lhi[j, k, m], elo[i, j, k, m], ehi[i, j, k, m],
                    xlo[i, j, k, m], xhi[i, j, k, m])

        def hamiltonian(self, state, time, value, grad_value):
            gr, llo, lhi, elo, ehi, xlo, xhi = self._at(state)
            p0, p1, p2, p3 = grad_value
            q = p2 - p1
            return (p0 * gr + jnp.minimum(p1 * llo, p1 * lhi) + jnp.maximum(q * elo, q * ehi)
                    + jnp.minimum(p3 * xlo, p3 * xhi))

        def partial_max_magnitudes(self, state, time, value, grad_value_box):
            gr, llo, lhi, elo, ehi, xlo, xhi = self._at(state)
            return jnp.array([jnp.abs(gr), jnp.maximum(jnp.abs(lhi - elo), jnp.abs(llo - ehi)),
                              jnp.maximum(jnp.abs(elo), jnp.abs(ehi)), jnp.maximum(jnp.abs(xlo), jnp.abs(xhi))])

    hj_grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array(cfg.grid.lo), np.array(cfg.grid.hi)), cfg.grid.n,
        boundary_conditions=(hj.boundary_conditions.extrapolate,) * ndim)
    settings = hj.SolverSettings.with_accuracy(
        "very_high", hamiltonian_postprocessor=hj.solver.backwards_reachable_tube,
        artificial_dissipation_scheme=hj.artificial_dissipation.local_local_lax_friedrichs, CFL_number=cfg.cfl)
    dynamics = GridLookupDynamics4D() if ndim == 4 else GridLookupDynamics()
    v0 = jnp.asarray(target_values(cfg, grid))

    t0 = time.perf_counter()
    warm = hj.solve(settings, dynamics, hj_grid, jnp.array([0.0, -0.01]), v0, progress_bar=False)
    warm.block_until_ready()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    values = hj.solve(settings, dynamics, hj_grid, jnp.array([0.0, -cfg.horizon_s]), v0, progress_bar=False)
    values.block_until_ready()
    wall_s = time.perf_counter() - t0
    v = np.asarray(values[-1], dtype=np.float64)
    if args.out:
        np.savez(args.out, value=v)
    print(json.dumps({"peer": f"hj_reachability {getattr(hj, '__version__', '?')} / jax {jax.__version__}",
                      "config": args.config, "n": list(cfg.grid.n), "horizon_s": cfg.horizon_s,
                      "wall_s": wall_s, "compile_s": compile_s, "points": int(v.size)}))


if __name__ == "__main__":
    main()
