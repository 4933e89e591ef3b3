"""Lead-vehicle trajectory reconstruction from a recorded drive.

The recording gives, at each sample i, the recording vehicle's speed and the
radar's gap and relative speed. The lead's position is the recorded ego
position (the integral of the recorded ego speed) plus the gap, and its speed
is ego speed + relative speed. Empty gaps mean no target; a jump in the gap
that the relative speed cannot explain is a cut-in or cut-out: a new target,
so a new segment.

Between samples (1 Hz in the real drives, gap quantised to whole metres) each
segment is smoothed with a Rauch-Tung-Striebel smoother on a
constant-acceleration model that weighs both measurements: position
(quantisation + radar noise) and speed. The trajectory between samples is the
cubic Hermite curve through the smoothed positions and speeds, so position
and speed agree with each other (the speed is the derivative of the
position), unlike interpolating the two columns separately. The lead never
drives backwards (speed clamped at 0, position non-decreasing).

Each sample stands for its sample interval: a segment covers its first to its
last sample, extended by half a sample period either side (a cut-in switches
targets half-way between the two samples).

Radar losses: when the target comes back after a no-target interval of at
most ``bridge_max_s`` where it would have had to be, the same vehicle, it is
*bridged*: the vehicle was there all along (Hermite curve across the
interval), only the radar did not report it. The replay keeps it hidden from
the emulated radar (as recorded) but physically present, so driving into an
unseen lead is a collision, not a new target. "Where it would have had to be":
the mean speed implied by the two end positions lies within 1 m/s (plus the
gap quantisation over the interval) of the range of the two end speeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fs_ecu.logs.drive import Drive

__all__ = ["LeadTrajectory", "Segment", "segment_drive", "ego_position"]


def ego_position(drive: Drive) -> np.ndarray:
    """Recorded ego position (m) at the samples: trapezoidal integral of the speed."""
    dt = np.diff(drive.t)
    return np.concatenate([[0.0], np.cumsum(0.5 * (drive.ego_speed[1:] + drive.ego_speed[:-1]) * dt)])


@dataclass(frozen=True)
class Segment:
    """One tracked target: samples i0..i1 (inclusive), valid on [t_start, t_end)."""

    i0: int
    i1: int
    t_start: float
    t_end: float
    t: np.ndarray        # sample times
    pos: np.ndarray      # smoothed lead position (m, recorded-ego frame)
    speed: np.ndarray    # smoothed lead speed (m/s), >= 0

    def evaluate(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hermite position and speed at times tq (clamped extrapolation at constant speed)."""
        t, p, v = self.t, self.pos, self.speed
        if t.size == 1:
            return p[0] + v[0] * (tq - t[0]), np.full(tq.shape, v[0])
        before, after = tq < t[0], tq > t[-1]
        tc = np.clip(tq, t[0], t[-1])
        k = np.clip(np.searchsorted(t, tc, side="right") - 1, 0, t.size - 2)
        h = t[k + 1] - t[k]
        s = (tc - t[k]) / h
        s2, s3 = s * s, s * s * s
        p0, p1, m0, m1 = p[k], p[k + 1], v[k] * h, v[k + 1] * h
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        spd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h
        pos = np.where(before, p[0] + v[0] * (tq - t[0]), np.where(after, p[-1] + v[-1] * (tq - t[-1]), pos))
        spd = np.where(before, v[0], np.where(after, v[-1], spd))
        return pos, spd


def segment_drive(drive: Drive, jump_m: float = 4.5) -> list[tuple[int, int]]:
    """Index ranges (i0, i1) of continuous targets: split at empty gaps and at jumps.

    A jump: the gap changes by more than `jump_m` beyond what the mean
    relative speed over the interval explains (the 2020-07-08 drive: 95 % of
    intervals are within 1.2 m, cut-ins are 10-90 m).
    """
    has = drive.has_lead
    ranges: list[tuple[int, int]] = []
    start = None
    for i in range(drive.t.size):
        if not has[i]:
            if start is not None:
                ranges.append((start, i - 1))
                start = None
            continue
        if start is None:
            start = i
            continue
        dt = drive.t[i] - drive.t[i - 1]
        predicted = drive.gap[i - 1] + 0.5 * (drive.rel_speed[i - 1] + drive.rel_speed[i]) * dt
        if abs(drive.gap[i] - predicted) > jump_m:
            ranges.append((start, i - 1))
            start = i
    if start is not None:
        ranges.append((start, drive.t.size - 1))
    return ranges


def _rts_smooth(t: np.ndarray, pos: np.ndarray, spd: np.ndarray, sigma_p: float, sigma_v: float,
                q_jerk: float) -> tuple[np.ndarray, np.ndarray]:
    """RTS smoother, state (p, v, a), white-jerk process noise, measurements (p, v)."""
    n = t.size
    if n == 1:
        return pos.copy(), spd.copy()
    H = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    R = np.diag([sigma_p ** 2, sigma_v ** 2])
    xs = np.zeros((n, 3))
    Ps = np.zeros((n, 3, 3))
    xp_all = np.zeros((n, 3))
    Pp_all = np.zeros((n, 3, 3))
    Fs = np.zeros((n, 3, 3))
    x = np.array([pos[0], spd[0], 0.0])
    P = np.diag([sigma_p ** 2, sigma_v ** 2, 4.0])
    for i in range(n):
        if i > 0:
            h = t[i] - t[i - 1]
            F = np.array([[1, h, 0.5 * h * h], [0, 1, h], [0, 0, 1]])
            Q = q_jerk * np.array([[h ** 5 / 20, h ** 4 / 8, h ** 3 / 6],
                                   [h ** 4 / 8, h ** 3 / 3, h ** 2 / 2],
                                   [h ** 3 / 6, h ** 2 / 2, h]])
            x = F @ x
            P = F @ P @ F.T + Q
            Fs[i] = F
        xp_all[i], Pp_all[i] = x, P
        y = np.array([pos[i], spd[i]]) - H @ x
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ y
        P = (np.eye(3) - K @ H) @ P
        xs[i], Ps[i] = x, P
    for i in range(n - 2, -1, -1):
        C = Ps[i] @ Fs[i + 1].T @ np.linalg.inv(Pp_all[i + 1])
        xs[i] = xs[i] + C @ (xs[i + 1] - xp_all[i + 1])
        Ps[i] = Ps[i] + C @ (Ps[i + 1] - Pp_all[i + 1]) @ C.T
    return xs[:, 0], xs[:, 1]


class LeadTrajectory:
    """The lead's reconstructed trajectory: target presence, position, speed at any time."""

    def __init__(self, drive: Drive, *, jump_m: float = 4.5, sigma_v: float = 0.3, q_jerk: float = 2.0,
                 bridge_max_s: float = 30.0) -> None:
        self.drive = drive
        x_ego = ego_position(drive)
        # gap quantisation (uniform, variance step^2/12) on top of ~0.1 m radar noise
        sigma_p = math.sqrt(drive.gap_resolution ** 2 / 12.0 + 0.1 ** 2)
        t = drive.t
        half = np.diff(t) / 2.0
        segs: list[Segment] = []
        for i0, i1 in segment_drive(drive, jump_m):
            ts = t[i0:i1 + 1]
            p_meas = x_ego[i0:i1 + 1] + drive.gap[i0:i1 + 1]
            v_meas = np.maximum(drive.ego_speed[i0:i1 + 1] + drive.rel_speed[i0:i1 + 1], 0.0)
            p_s, v_s = _rts_smooth(ts, p_meas, v_meas, sigma_p, sigma_v, q_jerk)
            t_start = ts[0] - (half[i0 - 1] if i0 > 0 else 0.0)
            t_end = ts[-1] + (half[i1] if i1 < t.size - 1 else 0.0)
            segs.append(Segment(i0, i1, float(t_start), float(t_end), ts, p_s, np.maximum(v_s, 0.0)))
        self.segments = segs
        # vehicle identity: bridged segments are one vehicle
        self.vehicle = list(range(len(segs)))
        self.bridges: list[Segment] = []
        self._bridge_vehicle: list[int] = []
        for j in range(1, len(segs)):
            a, b = segs[j - 1], segs[j]
            hidden = b.t[0] - a.t[-1]
            if b.i0 == a.i1 + 1 or hidden > bridge_max_s:
                continue  # a jump (cut-in/out) or too long to be the same car
            v_mean = (b.pos[0] - a.pos[-1]) / hidden
            tol = 1.0 + drive.gap_resolution / hidden
            lo, hi = min(a.speed[-1], b.speed[0]) - tol, max(a.speed[-1], b.speed[0]) + tol
            if lo <= v_mean <= hi:
                self.vehicle[j] = self.vehicle[j - 1]
                self.bridges.append(Segment(a.i1, b.i0, a.t_end, b.t_start, np.array([a.t[-1], b.t[0]]),
                                            np.array([a.pos[-1], b.pos[0]]), np.array([a.speed[-1], b.speed[0]])))
                self._bridge_vehicle.append(self.vehicle[j])

    def sample(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At times tq: (present, visible, position, speed, vehicle id or -1).

        present: a vehicle is physically ahead (recorded or bridged);
        visible: the recording's radar reported it.
        """
        tq = np.asarray(tq, dtype=float)
        present = np.zeros(tq.shape, bool)
        visible = np.zeros(tq.shape, bool)
        pos = np.full(tq.shape, np.nan)
        spd = np.full(tq.shape, np.nan)
        veh = np.full(tq.shape, -1, dtype=np.int64)
        last = len(self.segments) - 1
        items = [(seg, self.vehicle[j], True, j == last) for j, seg in enumerate(self.segments)]
        items += [(br, vid, False, False) for br, vid in zip(self.bridges, self._bridge_vehicle)]
        for seg, vid, seen, is_last in items:
            m = (tq >= seg.t_start) & ((tq <= seg.t_end) if is_last else (tq < seg.t_end))
            if not m.any():
                continue
            p, v = seg.evaluate(tq[m])
            v = np.maximum(v, 0.0)
            # never backwards: a stopped lead's Hermite curve may dip by centimetres
            p = np.maximum.accumulate(p)
            present[m], visible[m], pos[m], spd[m], veh[m] = True, seen, p, v, vid
        return present, visible, pos, spd, veh
