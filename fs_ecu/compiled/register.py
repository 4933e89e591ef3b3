"""fs_ecu.model's shared definitions registered with numba, once per process.

``register_jitable`` leaves each function the plain Python object the ECU calls and lets compiled
code call it (a call from a kernel compiles it). Registering a function twice would give numba two
overloads of it, so this module is the only place that does it: the ECU's compiled decision
(:mod:`fs_ecu.compiled.guard`) and the offline certificate (:mod:`offline_reach.certify.shared`)
both import it.

numba's on-disk cache of a kernel is keyed by the kernel's own source file only, so a changed shared
definition would leave kernels compiled from the old one: :func:`drop_stale_caches` compares a
digest of the shared sources with the one a cache folder was made from and empties it when they
differ (here for this package's and fs_ecu.model's caches; the certificate's kernels call it for theirs).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Sequence

from numba.extending import register_jitable

from fs_ecu.model import certified_rule, fallback_bound, lag_certified_rule, lag_fallback_bound, table, uniform_lookup

__all__ = ["drop_stale_caches", "SHARED_MODULES"]

#: The modules whose functions compiled code calls: their sources key the caches.
SHARED_MODULES = (certified_rule, fallback_bound, lag_certified_rule, lag_fallback_bound, table, uniform_lookup)


def drop_stale_caches(dirs: Sequence[Path]) -> None:
    """Remove numba's cache files in `dirs` when they were made from other shared sources than these
    (the stamp lives in dirs[0])."""
    sources = tuple(Path(str(m.__file__)) for m in SHARED_MODULES)
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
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


drop_stale_caches((Path(__file__).parent / "__pycache__", Path(fallback_bound.__file__).parent / "__pycache__"))
for _f in (fallback_bound.fallback_model, fallback_bound.ego_delta, fallback_bound.ego_delta_integral,
           fallback_bound.lead_gain, fallback_bound.max_periods_for, fallback_bound.envelope,
           fallback_bound.m_from_envelope, fallback_bound.point_bound, fallback_bound.lookup,
           certified_rule.candidate_box, certified_rule.cell_range, certified_rule.box_count, certified_rule.decide,
           certified_rule.motion_box, lag_fallback_bound.accel_upper, lag_fallback_bound.speed_upper,
           lag_fallback_bound.travel_upper, lag_fallback_bound.lag_terms, lag_fallback_bound.m_from_terms,
           lag_fallback_bound.max_steps_for, lag_fallback_bound.lag_point_bound, lag_fallback_bound.lag_lookup,
           lag_certified_rule.lag_candidate, lag_certified_rule.fs_request_bound, lag_certified_rule.lookahead_box,
           lag_certified_rule.lag_decide, table._blend3, table.blend_corners4, uniform_lookup.uniform_cell,
           uniform_lookup.lookup4_uniform):
    register_jitable(_f)
