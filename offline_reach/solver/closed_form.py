"""Closed-form value of the both-brake game (the solver's accuracy reference).

The ego picks u in [u_min, u_max] to maximise V, the lead picks d in
[d_min, d_max] to minimise it. Braking hardest minimises a vehicle's position
*and* speed at every instant, so both braking at their limits is optimal
pointwise in time for either criterion, and

    V(z) = min_{t in [0, T]} [ gap - (s_ego(t) - s_lead(t)) - h * v_ego(t) ]

(h = 0 for the distance criterion), with s(t) the distance travelled while
braking to a stop and then standing. In the corrected model a lead with
v_lead = ego + rel <= 0 stands still (s_lead = 0); in the literal model it keeps
its (negative) speed for ever and a stopped ego stays stopped.

The function of t is continuous and piecewise quadratic, so its minimum is at
0, T, a stopping time, or a stationary point of a piece; all candidates are
evaluated exactly.
"""

from __future__ import annotations

import numpy as np

from fs_ecu.model.config import EcuConfig

__all__ = ["both_brake_value"]


def _braking(v0: np.ndarray, b: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance and speed at time t of a vehicle braking at b > 0 from v0 >= 0, stopping at 0."""
    ts = v0 / b
    tt = np.minimum(t, ts)
    return v0 * tt - 0.5 * b * tt * tt, v0 - b * tt


def both_brake_value(cfg: EcuConfig, gap: np.ndarray, rel: np.ndarray, ego: np.ndarray, horizon_s: float) -> np.ndarray:
    """V(z) of the both-brake game at horizon T for arrays (broadcast) of states."""
    gap, rel, ego = np.broadcast_arrays(np.asarray(gap, float), np.asarray(rel, float), np.asarray(ego, float))
    b_e = -cfg.vehicle.u_min
    b_l = -cfg.disturbance.d_min
    h = cfg.criterion.h
    literal = cfg.vehicle.model == "literal"
    v_e = np.maximum(ego, 0.0)
    v_l = ego + rel
    lead_moving = v_l > 0.0
    v_l_pos = np.maximum(v_l, 0.0)
    T = float(horizon_s)

    def deficit(t: np.ndarray) -> np.ndarray:
        t = np.clip(t, 0.0, T)
        s_e, ve_t = _braking(v_e, b_e, t)
        s_l, _ = _braking(v_l_pos, b_l, t)
        if literal:
            s_l = np.where(lead_moving, s_l, v_l * t)
        return gap - (s_e - s_l) - h * ve_t

    t_e = v_e / b_e
    t_l = v_l_pos / b_l
    cands = [np.zeros_like(gap), np.full_like(gap, T), t_e, t_l]
    if b_e != b_l:  # both moving: d/dt = (v_e - v_l) - (b_e - b_l) t - h b_e
        cands.append((v_e - v_l_pos - h * b_e) / (b_e - b_l))
    cands.append((v_e - h * b_e) / b_e)  # ego moving, lead stopped
    if literal:  # ego moving, lead reversing at constant speed
        cands.append((v_e - v_l - h * b_e) / b_e)
    with np.errstate(invalid="ignore"):
        vals = [deficit(np.nan_to_num(c, nan=0.0, posinf=T, neginf=0.0)) for c in cands]
    return np.minimum.reduce(vals)
