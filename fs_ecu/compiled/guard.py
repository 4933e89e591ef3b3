"""The guard's per-cycle reads behind the actuator, compiled: :func:`fs_ecu.model.lag_certified_rule.lag_decide`
and :func:`fs_ecu.model.uniform_lookup.lookup4_uniform` (a 4-D table's value).

A numba dispatcher resolves the types of its arguments on every call; a named tuple holding a named
tuple costs it about as much as the decision itself, so the kernel takes the certificate's numbers
as flat arrays, rebuilds :class:`LagDecisionData` inside, and calls the very ``lag_decide`` the ECU
and the offline certificate run. :func:`lag_decider` binds one certificate's
arrays once and compiles (or loads from numba's cache) before the first cycle, never in one.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numba import njit

import fs_ecu.compiled.register  # noqa: F401  (the shared definitions, registered once)
from fs_ecu.model.lag_certified_rule import LagDecisionData, lag_decide
from fs_ecu.model.lag_fallback_bound import LagLattice
from fs_ecu.model.uniform_lookup import lookup4_uniform

__all__ = ["lag_decider", "lookup4", "LagDecider"]

#: decide(gap, rel, ego, accel upper bound, FS's command, known) -> DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE
LagDecider = Callable[[float, float, float, float, float, bool], int]

_N_PARAMS = 14      # LagDecisionData's fields but the lattice, in order (the kernel rebuilds it field by field)


@njit(cache=True)
def _lag_decide_flat(mg: float, mr: float, me: float, a_hi: float, v_fs: float, known: bool, p: np.ndarray,
                     dims: np.ndarray, origin: np.ndarray, m: np.ndarray) -> int:  # pragma: no cover - compiled
    f = LagLattice(m, dims[0], dims[1], dims[2], origin[0], origin[1], origin[2], origin[3], origin[4])
    d = LagDecisionData(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], f)
    return lag_decide(mg, mr, me, a_hi, v_fs, known, d)


def lag_decider(data: LagDecisionData) -> LagDecider:
    """``lag_decide`` with `data` bound, compiled; loaded (or compiled, once per install) here."""
    f = data.f
    p = np.array(data[:_N_PARAMS], dtype=np.float64)   # the 14 numbers before the lattice
    dims = np.array([f.n_lead, f.n_ego, f.n_acc], dtype=np.int64)
    origin = np.array([f.L0, f.e0, f.a0, f.step, f.a_step], dtype=np.float64)
    m = np.ascontiguousarray(np.asarray(f.m, dtype=np.float64))
    kernel = _lag_decide_flat

    def decide(mg: float, mr: float, me: float, a_hi: float, v_fs: float, known: bool) -> int:
        return kernel(mg, mr, me, a_hi, v_fs, known, p, dims, origin, m)

    decide(math.nan, 0.0, 0.0, 0.0, math.nan, False)    # compile or load now, not in the first cycle
    return decide


@njit(cache=True)
def _lookup4_arrays(gap: float, rel: float, ego: float, acc: float, geo: np.ndarray, ints: np.ndarray, gp: np.ndarray,
                    rp: np.ndarray, ep: np.ndarray, ap: np.ndarray, flat: np.ndarray) -> float:  # pragma: no cover - compiled
    return lookup4_uniform(gap, rel, ego, acc, geo, ints, gp, rp, ep, ap, flat)


def lookup4(spec: tuple) -> Callable[..., float]:
    """``lookup4_uniform`` with a table's spec (:func:`fs_ecu.model.uniform_lookup.lookup4_spec`, arrays)
    bound, compiled; loaded (or compiled) here."""
    geo, ints, gp, rp, ep, ap, flat = spec
    kernel = _lookup4_arrays
    nan = math.nan

    def lookup(gap: float, rel: float, ego: float, acc: float = nan) -> float:
        return kernel(gap, rel, ego, acc, geo, ints, gp, rp, ep, ap, flat)

    lookup(math.nan, 0.0, 0.0, 0.0)                      # compile or load now, not in the first cycle
    return lookup
