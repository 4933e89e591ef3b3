"""One command period of the sampled loop, bounded over a box: the abstraction's transition.

State z = (gap g, rel_speed r = L - e, ego speed e), lead speed L = e + r. The
command v is computed at the period start from a measurement and held for T.
Everything here is a closed-form or monotone bound; docs/certify.md has the proof.

Ego.  e' = clip((v - e)/tau, u_min, u_max) depends only on w = v - e, so
e(s) = e0 + G(s; w0) with G the lag's closed form (:func:`ego_delta`),
non-decreasing in w0 and monotone in s. v >= 0 keeps e >= 0 by itself (at e = 0,
e' = clip(v/tau) >= 0), so the ego's stop at 0 never binds in continuous time.
E(s; e0, v) = e0 + G(s; v - e0) is non-decreasing in e0 and in v.

Lead.  L' = d in [d_min, d_max] while L > 0, max(d, 0) at L <= 0: so
L(s) in [L_lo <= 0 ? L_lo : max(L_lo + d_min s, 0), L_hi + d_max s], exactly.

Gap.  g' = max(L, 0) - e = max(r, -e); bounded on sub-intervals of the period,
each monotone ingredient taken at its worse end.

Command.  Measured (gap, rel, ego) are the true ones up to `latency` old plus
noise; the box of possible measurements is the cell moved backwards by every
motion possible in the latency (:func:`measured_box`). The FollowerStopper is
non-decreasing in gap and in lead speed L and non-increasing in ego speed
(coordinates (g, L, e); checked on the code, region switches and v_rel* included,
docs/certify.md), so its range over the measured box is given by two corners.
The ECU's limiter only lowers a command (its rise is bounded, its fall is not),
so an action's command is any v in [0, v_hi]: action FS covers the
FollowerStopper, the fallback and anything the limiter makes of either; action
FB covers the fallback and its limited values.
"""

from __future__ import annotations


import numpy as np
from numba import njit, prange

from offline_reach.law import LAW_SIZE, fs_law, law_from_array, law_jit
# the velocity loop's closed form under a held command: one definition, shared with F and the ECU
from offline_reach.certify.shared import ego_delta, ego_delta_integral

__all__ = ["ego_delta", "ego_delta_integral", "fs_command", "measured_box", "period_box",
           "period_boxes", "ACTION_FS", "ACTION_FB"]

ACTION_FS = 0
ACTION_FB = 1


# Indices into the packed float64 parameter vector (numba reads module-level ints, not class attributes);
# offline_reach.certify.params.pack fills it. The FollowerStopper's numbers are one block, the model's
# FsLaw in its field order (law_from_array reads it back).
P_TAU = 0
P_UMIN = 1
P_UMAX = 2
P_DMIN = 3
P_DMAX = 4
P_T = 5
P_LAT_R = 6
P_LAT_E = 7
P_N_G = 8
P_N_R = 9
P_N_E = 10
P_FB_OFFSET = 11
P_CRIT_H = 12
P_EPS = 13
P_LAW = 14
P_SUBSTEPS = P_LAW + LAW_SIZE
P_SIZE = P_SUBSTEPS + 1


@law_jit()
def fs_command(gap: float, rel: float, ego: float, p: np.ndarray) -> float:
    """The FollowerStopper's speed command: the model's own fs_law on the packed law (p[P_LAW:])."""
    return fs_law(gap, rel, ego, law_from_array(p, P_LAW))[0]


@njit(cache=True)
def measured_box(g_lo: float, g_hi: float, r_lo: float, r_hi: float, e_lo: float, e_hi: float,
                 p: np.ndarray) -> tuple:
    """Bounds of what the ECU may read when the true state is in the box.

    Radar (gap, rel) up to LAT_R old, ego speed up to LAT_E old, plus noise.
    Backwards over an age a: r' in [d_min - u_max, d_max - u_min], e' in [u_min, u_max],
    g' = max(r, -e). Returns (g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, L_lo, L_hi) of the
    measured gap, rel, ego and lead speed (= measured rel + measured ego).
    """
    umin, umax, dmin, dmax = p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX]
    ar, ae = p[P_LAT_R], p[P_LAT_E]
    ng, nr, ne = p[P_N_G], p[P_N_R], p[P_N_E]
    k_dn = dmax - umin      # fastest rise of r (so r was lower in the past by up to k_dn * a)
    k_up = umax - dmin      # fastest fall of r
    # gap back in time: g(t-a) = g(t) - int_0^a max(r, -e); the integrand is >= max(r_lo - k_dn s, -(e_hi - umin s))
    # and <= max(r_hi + k_up s, 0); the extremes over a in [0, ar] are at a = 0 or a = ar (convex in a).
    up1 = -r_lo * ar + 0.5 * k_dn * ar * ar
    if up1 < 0.0:
        up1 = 0.0
    up2 = e_hi * ar - 0.5 * umin * ar * ar
    mg_hi = g_hi + (up1 if up1 < up2 else up2) + ng
    top = r_hi + k_up * ar
    mg_lo = g_lo - ar * (top if top > 0.0 else 0.0) - ng
    mr_lo = r_lo - k_dn * ar - nr
    mr_hi = r_hi + k_up * ar + nr
    me_lo = e_lo - umax * ae - ne
    if me_lo < 0.0:
        me_lo = 0.0      # the DBC speed is >= 0
    me_hi = e_hi - umin * ae + ne
    # lead speed as the ECU forms it (rel + ego): the correlated bound, intersected with the sum
    lo_shift = umin * ar if umin * ar < -umax * ae else -umax * ae
    hi_shift = umax * ar if umax * ar > -umin * ae else -umin * ae
    ml_lo = r_lo + e_lo - dmax * ar + lo_shift - nr - ne
    ml_hi = r_hi + e_hi - dmin * ar + hi_shift + nr + ne
    if mr_lo + me_lo > ml_lo:
        ml_lo = mr_lo + me_lo
    if mr_hi + me_hi < ml_hi:
        ml_hi = mr_hi + me_hi
    return mg_lo, mg_hi, mr_lo, mr_hi, me_lo, me_hi, ml_lo, ml_hi


@law_jit()
def _command_hi(g_lo: float, g_hi: float, r_lo: float, r_hi: float, e_lo: float, e_hi: float,
                action: int, p: np.ndarray) -> tuple:
    """(v_hi over the box, w_hi = max over the box of v - e)."""
    m = measured_box(g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, p)
    off = p[P_FB_OFFSET]
    # fallback v = max(e_meas - off, 0); v - e <= max(e_meas - e - off, -e), e_meas - e <= -u_min*lat_e + n_e
    fb_w = -p[P_UMIN] * p[P_LAT_E] + p[P_N_E] - off
    w_hi = fb_w if fb_w > -e_lo else -e_lo
    v_hi = m[5] - off
    if v_hi < 0.0:
        v_hi = 0.0
    if action == ACTION_FS:
        # best corner: largest gap and lead speed, smallest ego speed. FS(..., e_meas) - e decreases in e
        # (FS is non-increasing in e_meas), so its largest v - e is at e_lo with e_meas at its lowest.
        me_lo = e_lo - p[P_UMAX] * p[P_LAT_E] - p[P_N_E]
        if me_lo < 0.0:
            me_lo = 0.0
        ml_hi = m[7]
        v_fs = fs_command(m[1], ml_hi - me_lo, me_lo, p)
        if v_fs > v_hi:
            v_hi = v_fs
        if v_fs - e_lo > w_hi:
            w_hi = v_fs - e_lo
    return v_hi, w_hi


@law_jit()
def period_box(g_lo: float, g_hi: float, r_lo: float, r_hi: float, e_lo: float, e_hi: float,
               action: int, p: np.ndarray, out: np.ndarray) -> float:
    """Box after one period T into `out` (g_lo, g_hi, r_lo, r_hi, e_lo, e_hi); returns a lower bound of
    l(z(s)) = gap - h*ego over s in [0, T] (between samples included)."""
    tau, umin, umax, dmin, dmax, T = p[P_TAU], p[P_UMIN], p[P_UMAX], p[P_DMIN], p[P_DMAX], p[P_T]
    h = p[P_CRIT_H]
    eps = p[P_EPS]
    n = int(p[P_SUBSTEPS])
    v_hi, w_hi = _command_hi(g_lo, g_hi, r_lo, r_hi, e_lo, e_hi, action, p)
    w_lo = -e_hi                     # command 0 at the fastest ego
    L_lo = r_lo + e_lo
    L_hi = r_hi + e_hi
    lh = L_hi if L_hi > 0.0 else 0.0
    dt = T / n
    g_low = g_lo
    g_up = g_hi
    lmin = g_lo - h * e_hi
    # values at the left end of the sub-interval
    Gh0 = 0.0                       # G(s; w_hi)
    Gl0 = 0.0                       # G(s; w_lo)
    Eh0 = e_hi                      # E(s; e_hi, v_hi)
    El0 = e_lo                      # E(s; e_lo, 0)
    for i in range(n):
        s1 = (i + 1) * dt
        Gh1 = ego_delta(s1, w_hi, tau, umin, umax)
        Gl1 = ego_delta(s1, w_lo, tau, umin, umax)
        Eh1 = e_hi + ego_delta(s1, v_hi - e_hi, tau, umin, umax)
        El1 = e_lo + ego_delta(s1, -e_lo, tau, umin, umax)
        Dlo1 = dmin * s1
        if Dlo1 < -lh:
            Dlo1 = -lh
        if L_lo <= 0.0:
            Lm1 = L_lo
        else:
            Lm1 = L_lo + dmin * s1
            if Lm1 < 0.0:
                Lm1 = 0.0
        Lp1 = L_hi + dmax * s1
        Gh_max = Gh1 if Gh1 > Gh0 else Gh0
        Gl_min = Gl1 if Gl1 < Gl0 else Gl0
        Eh_max = Eh1 if Eh1 > Eh0 else Eh0
        El_min = El1 if El1 < El0 else El0
        # integrand lower bound: max(r, -e) >= max(r_lo + D_lo - G(w_hi), max(L^-, 0) - E_hi)
        a1 = r_lo + Dlo1 - Gh_max
        a2 = (Lm1 if Lm1 > 0.0 else 0.0) - Eh_max
        psi_lo = a1 if a1 > a2 else a2
        # upper bound: min(max(r_hi + d_max s - G(w_lo), -E_lo), max(L^+, 0) - E_lo)
        b1 = r_hi + dmax * s1 - Gl_min
        if b1 < -El_min:
            b1 = -El_min
        b2 = (Lp1 if Lp1 > 0.0 else 0.0) - El_min
        psi_hi = b1 if b1 < b2 else b2
        # criterion on this sub-interval: gap >= g_low + min(0, psi_lo) dt, ego <= Eh_max
        gmin = g_low + (psi_lo * dt if psi_lo < 0.0 else 0.0)
        lc = gmin - h * Eh_max
        if lc < lmin:
            lmin = lc
        g_low += psi_lo * dt
        g_up += psi_hi * dt
        Gh0, Gl0, Eh0, El0 = Gh1, Gl1, Eh1, El1
    # end box
    Dlo = dmin * T
    if Dlo < -lh:
        Dlo = -lh
    r_end_lo = r_lo + Dlo - Gh0
    r_end_hi = r_hi + dmax * T - Gl0
    if L_lo <= 0.0:
        Lm = L_lo
    else:
        Lm = L_lo + dmin * T
        if Lm < 0.0:
            Lm = 0.0
    if Lm - Eh0 > r_end_lo:
        r_end_lo = Lm - Eh0
    if L_hi + dmax * T - El0 < r_end_hi:
        r_end_hi = L_hi + dmax * T - El0
    out[0] = g_low - eps
    out[1] = g_up + eps
    out[2] = r_end_lo - eps
    out[3] = r_end_hi + eps
    out[4] = El0 - eps
    out[5] = Eh0 + eps
    return lmin - eps


@law_jit(parallel=True)
def period_boxes(boxes: np.ndarray, action: int, p: np.ndarray) -> tuple:
    """period_box over an (n, 6) array of boxes: (n, 6) successor boxes and (n,) criterion bounds."""
    n = boxes.shape[0]
    out = np.empty((n, 6))
    lmin = np.empty(n)
    for i in prange(n):
        b = boxes[i]
        lmin[i] = period_box(b[0], b[1], b[2], b[3], b[4], b[5], action, p, out[i])
    return out, lmin
