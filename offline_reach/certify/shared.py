"""The certificate's shared definitions, compiled: fs_ecu.model's F bound and certified decision.

The ECU runs :mod:`fs_ecu.model.fallback_bound` and :mod:`fs_ecu.model.certified_rule` as plain Python;
here the same functions are registered with numba (``register_jitable``: each stays the plain function
object, and a call to it from compiled code compiles it), so the certificate's kernels and the
ECU's cycle run one definition. Importing this module is the only place that does it (twice would
register two overloads).

numba's on-disk cache of a kernel is keyed by the kernel's own source file only, so a changed shared
definition would leave the certify kernels compiled from the old one: importing this module compares
a digest of the shared sources with the one the caches were made from and drops the certify room's
caches when they differ (:func:`_drop_stale_caches`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit
from numba.extending import register_jitable

from fs_ecu.model import certified_rule, fallback_bound, lag_certified_rule, lag_fallback_bound
from fs_ecu.model.certified_rule import (
    DecisionData,
    box_count,
    candidate_box,
    cell_range,
    decide,
    motion_box,
)
from fs_ecu.model.lag_certified_rule import LagDecisionData, fs_request_bound, lag_candidate, lag_decide, lookahead_box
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



def _drop_stale_caches() -> None:
    """Remove the certify kernels' numba caches made from other shared sources than these."""
    sources = tuple(Path(str(m.__file__)) for m in (certified_rule, fallback_bound, lag_certified_rule, lag_fallback_bound))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    dirs = (Path(__file__).parent / "__pycache__", Path(fallback_bound.__file__).parent / "__pycache__")
    stamp = dirs[0] / "shared_sources.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for d in dirs:
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                f.unlink(missing_ok=True)
        dirs[0].mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass                        # a read-only install: numba keeps no cache there either


_drop_stale_caches()
for _f in (fallback_model, ego_delta, ego_delta_integral, lead_gain, max_periods_for, envelope, m_from_envelope, point_bound,
           lookup, candidate_box, cell_range, box_count, decide, motion_box, accel_upper, speed_upper, travel_upper,
           lag_terms, m_from_terms, max_steps_for, lag_point_bound, lag_lookup, lag_candidate,
           fs_request_bound, lookahead_box, lag_decide):
    register_jitable(_f)

#: The same functions as compiled entry points for Python callers (arrays in, bit-for-bit the ECU's).
decide_jit = njit(cache=True)(certified_rule.decide)
point_bound_jit = njit(cache=True)(fallback_bound.point_bound)
lookup_jit = njit(cache=True)(fallback_bound.lookup)
lag_decide_jit = njit(cache=True)(lag_certified_rule.lag_decide)
lag_point_bound_jit = njit(cache=True)(lag_fallback_bound.lag_point_bound)
