"""The certified decision from a measurement, compiled: the ECU's own rule, one definition.

The rule (which cells may hold the true state, what they allow, when F decides) is
:func:`fs_ecu.model.certified_rule.decide`; the ECU runs it as plain Python and this module
compiles the same function (:mod:`offline_reach.certify.shared`) for the certificate's
closed-loop checks. What is here only packs the certificate's arrays into its
:class:`~fs_ecu.model.certified_rule.DecisionData`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fs_ecu.model.certified_rule import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE
from offline_reach.certify.fallback import lattice_of
from offline_reach.certify.flow import (
    P_DMAX,
    P_DMIN,
    P_LAT_E,
    P_LAT_R,
    P_N_E,
    P_N_G,
    P_N_R,
    P_T,
    P_UMAX,
    P_UMIN,
)
from offline_reach.certify.shared import DecisionData, decide_jit
from offline_reach.certify.shared import decide as _decide

__all__ = ["decision_data_of", "decide", "decide_jit", "DECIDE_FS", "DECIDE_FB", "DECIDE_OUTSIDE"]


@njit(cache=True)
def decision_data_of(ga: np.ndarray, ra: np.ndarray, ea: np.ndarray, S_not_fs: np.ndarray, S_not_w: np.ndarray,
                     p: np.ndarray, m: np.ndarray, mL0: float, me0: float, mstep: float) -> DecisionData:
    """The decision's data from the certificate's arrays (prefix sums as certify_game.prefix_sum makes them)."""
    s1 = ea.size
    return DecisionData(p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX], p[P_LAT_R], p[P_LAT_E], p[P_N_G], p[P_N_R],
                        p[P_N_E], p[P_T], ga, ra, ea,
                        (ga.size - 1) / (ga[ga.size - 1] - ga[0]), (ra.size - 1) / (ra[ra.size - 1] - ra[0]),
                        (ea.size - 1) / (ea[ea.size - 1] - ea[0]),
                        S_not_fs.reshape(S_not_fs.size), S_not_w.reshape(S_not_w.size), ra.size * s1, s1,
                        lattice_of(m, mL0, me0, mstep))


@njit(cache=True)
def decide(mg: float, mr: float, me: float, known_in_I: bool, ga: np.ndarray, ra: np.ndarray,
           ea: np.ndarray, S_not_fs: np.ndarray, S_not_w: np.ndarray, p: np.ndarray, m: np.ndarray,
           mL0: float, me0: float, mstep: float) -> int:
    """DECIDE_FS / DECIDE_FB / DECIDE_OUTSIDE for one measurement (fs_ecu.model.certified_rule.decide)."""
    return _decide(mg, mr, me, known_in_I,
                   decision_data_of(ga, ra, ea, S_not_fs, S_not_w, p, m, mL0, me0, mstep))
