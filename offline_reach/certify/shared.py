"""The certificate's shared definitions, compiled: fs_ecu.model's F bound and certified decision.

The ECU runs :mod:`fs_ecu.model.fallback_bound` and :mod:`fs_ecu.model.certified_rule` as plain Python
(or compiled, :mod:`fs_ecu.compiled`); the same functions are registered with numba once, by
:mod:`fs_ecu.compiled.register` (``register_jitable``: each stays the plain function object, and a call
to it from compiled code compiles it), so the certificate's kernels and the ECU's cycle run one
definition.

numba's on-disk cache of a kernel is keyed by the kernel's own source file only, so a changed shared
definition would leave the certify kernels compiled from the old one: importing this module compares
a digest of the shared sources with the one the caches were made from and drops the certify room's
caches when they differ (:func:`fs_ecu.compiled.register.drop_stale_caches`).
"""

from __future__ import annotations

from pathlib import Path

from numba import njit

from fs_ecu.compiled.register import drop_stale_caches
from fs_ecu.model import certified_rule, fallback_bound, lag_certified_rule, lag_fallback_bound
from fs_ecu.model.certified_rule import (
    DecisionData,
    box_count,
    candidate_box,
    cell_range,
    decide,
    motion_box,
)
from fs_ecu.model.lag_certified_rule import LagDecisionData, lag_candidate, lag_decide, lookahead_box
from fs_ecu.model.lag_fallback_bound import (
    LagFallbackModel,
    LagLattice,
    accel_upper,
    lag_lookup,
    lag_point_bound,
    lag_terms,
    m_from_terms,
    max_steps_for,
    speed_upper,
    travel_upper,
)
from fs_ecu.model.fallback_bound import (
    FallbackModel,
    Lattice,
    ego_delta,
    ego_delta_integral,
    envelope,
    fallback_model,
    lead_gain,
    lookup,
    m_from_envelope,
    max_periods_for,
    point_bound,
)

__all__ = ["DecisionData", "FallbackModel", "Lattice", "box_count", "candidate_box", "cell_range", "decide",
           "ego_delta", "ego_delta_integral", "envelope", "fallback_model", "lead_gain", "lookup", "m_from_envelope",
           "max_periods_for", "point_bound", "decide_jit", "point_bound_jit", "lookup_jit", "motion_box",
           "LagDecisionData", "LagFallbackModel", "LagLattice", "accel_upper", "speed_upper", "travel_upper",
           "lag_candidate", "lag_decide", "lookahead_box", "lag_lookup", "lag_point_bound", "lag_terms",
           "m_from_terms", "max_steps_for", "lag_decide_jit", "lag_point_bound_jit"]



# this room's kernels are keyed by their own files too: their caches go when the shared sources change
drop_stale_caches((Path(__file__).parent / "__pycache__",))

#: The same functions as compiled entry points for Python callers (arrays in, bit-for-bit the ECU's).
decide_jit = njit(cache=True)(certified_rule.decide)
point_bound_jit = njit(cache=True)(fallback_bound.point_bound)
lookup_jit = njit(cache=True)(fallback_bound.lookup)
lag_decide_jit = njit(cache=True)(lag_certified_rule.lag_decide)
lag_point_bound_jit = njit(cache=True)(lag_fallback_bound.lag_point_bound)
