"""Lead selection among the Toyota radar's 16 track slots (TRACK_A_0..15): one rule for the log
decoder (fs_ecu.logs.decode) and the RAV4 vehicle interface (fs_ecu.vehicles.toyota_rav4_tss2.carstate).

Rule (documented in docs/log_decoding.md):

1. A track is *usable* when its newest frame is fresh (age <= stale_s),
   VALID = 1 and LONG_DIST < 255 m (255 m and more is "no target").
2. With no current lead, the lead is the nearest usable track with
   |LAT_DIST| <= entry_lat_m (the ego lane).
3. The current lead is kept while it stays usable within the wider
   exit_lat_m window (lateral hysteresis: a lead drifting near the lane edge
   does not toggle in and out) and its distance does not jump by more than
   jump_m between two rows (a jump means the radar re-used the slot for
   another object).
4. Another in-lane track replaces a kept lead only when it is nearer by more
   than switch_margin_m for switch_rows consecutive rows (longitudinal
   hysteresis: a cut-in wins within 150 ms at 20 Hz; the radar's duplicate
   tracks of one car, a few cm apart, never make the lead flicker).

The selector is stateful so it continues across chunks of a long log.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["LeadSelectorParams", "LeadSelector", "NO_TARGET_M"]

NO_TARGET_M = 255.0


@dataclass(frozen=True)
class LeadSelectorParams:
    entry_lat_m: float = 1.5
    exit_lat_m: float = 2.0
    switch_margin_m: float = 3.0
    switch_rows: int = 3
    jump_m: float = 5.0

    def __post_init__(self) -> None:
        if not (0 < self.entry_lat_m <= self.exit_lat_m):
            raise ValueError(f"need 0 < entry_lat_m <= exit_lat_m, got {self.entry_lat_m}, {self.exit_lat_m}")
        if self.switch_margin_m < 0 or self.switch_rows < 1 or self.jump_m <= 0:
            raise ValueError("switch_margin_m >= 0, switch_rows >= 1 and jump_m > 0 are required")

    def as_dict(self) -> dict:
        return asdict(self)


class LeadSelector:
    def __init__(self, params: LeadSelectorParams | None = None) -> None:
        self.p = params or LeadSelectorParams()
        self.current = -1
        self._last_dist = float("nan")
        self._challenger = -1
        self._challenge_rows = 0
        self.switches = 0

    def step(self, dist: np.ndarray, lat: np.ndarray, usable: np.ndarray, skip: bool = True) -> np.ndarray:
        """Lead track index per row (-1: none) for (rows, 16) held track states.

        The rules run row by row; with `skip`, runs of rows where provably nothing happens (the lead
        stays usable, does not jump and has no challenger; or there is no lead and no candidate) are
        filled in whole with numpy, so the Python loop only visits the rows where the state may change.
        """
        p = self.p
        usable = usable & (dist < NO_TARGET_M)
        absl = np.abs(lat)
        in_entry = usable & (absl <= p.entry_lat_m)
        in_exit = usable & (absl <= p.exit_lat_m)
        masked = np.where(in_entry, dist, np.inf)
        rows = masked.shape[0]
        nearest = np.argmin(masked, axis=1) if masked.size else np.zeros(0, np.intp)
        nearest_d = masked[np.arange(rows), nearest] if masked.size else np.zeros(0)
        nearest = np.where(np.isfinite(nearest_d), nearest, -1)
        out = np.empty(rows, np.int16)
        k = 0
        while k < rows:
            if skip:
                k = self._skip_quiet_rows(k, dist, in_exit, nearest, nearest_d, out)
                if k >= rows:
                    break
            out[k] = self._row(dist[k], in_exit[k], int(nearest[k]), float(nearest_d[k]))
            k += 1
        return out

    def step_one(self, dist: list[float], lat: list[float], usable: list[bool]) -> int:
        """One row of :meth:`step` on plain lists: the ECU's once-per-scan call, where building
        numpy arrays for 16 values costs more than the rule itself."""
        p = self.p
        entry, exit_m = p.entry_lat_m, p.exit_lat_m
        nearest, nearest_d = -1, float("inf")
        exit_row = []
        for i, (d, la, u) in enumerate(zip(dist, lat, usable)):
            ok = u and d < NO_TARGET_M
            a = abs(la)
            exit_row.append(ok and a <= exit_m)
            if ok and a <= entry and d < nearest_d:
                nearest, nearest_d = i, d
        return self._row(dist, exit_row, nearest, nearest_d)

    _WINDOW = 256

    def _skip_quiet_rows(self, k: int, dist: np.ndarray, in_exit: np.ndarray, nearest: np.ndarray,
                         nearest_d: np.ndarray, out: np.ndarray) -> int:
        """Fill rows from k on where the rules change nothing; return the first row that needs _row."""
        p, rows = self.p, dist.shape[0]
        while k < rows:
            end = min(k + self._WINDOW, rows)
            cur = self.current
            near = nearest[k:end]
            if cur < 0:
                event = near >= 0                                      # a lead to acquire
            else:
                d = dist[k:end, cur]
                prev = np.concatenate(([self._last_dist], d[:-1]))
                with np.errstate(invalid="ignore"):
                    jump = (prev == prev) & (np.abs(d - prev) > p.jump_m)
                    challenge = (near >= 0) & (near != cur) & (nearest_d[k:end] < d - p.switch_margin_m)
                event = ~in_exit[k:end, cur] | jump | challenge
            hit = int(np.argmax(event)) if event.any() else end - k
            if hit:
                out[k:k + hit] = cur
                self._challenger, self._challenge_rows = -1, 0
                self._last_dist = float(dist[k + hit - 1, cur]) if cur >= 0 else float("nan")
            k += hit
            if k < end:
                return k
        return k

    def _row(self, dist_row: np.ndarray | Sequence[float], exit_row: np.ndarray | Sequence[bool],
             near: int, near_d: float) -> int:
        """The rules for one row (updates the state); the lead's track index or -1."""
        p = self.p
        cur, last_d = self.current, self._last_dist
        chal, nchal = self._challenger, self._challenge_rows
        if cur >= 0:
            d = float(dist_row[cur])
            if not exit_row[cur] or (last_d == last_d and abs(d - last_d) > p.jump_m):
                cur = -1
        if cur < 0:
            if near >= 0:
                cur = near
                self.switches += 1
            chal, nchal = -1, 0
        else:
            if near >= 0 and near != cur and near_d < float(dist_row[cur]) - p.switch_margin_m:
                nchal = nchal + 1 if near == chal else 1
                chal = near
                if nchal >= p.switch_rows:
                    cur, chal, nchal = near, -1, 0
                    self.switches += 1
            else:
                chal, nchal = -1, 0
        self.current = cur
        self._last_dist = float(dist_row[cur]) if cur >= 0 else float("nan")
        self._challenger, self._challenge_rows = chal, nchal
        return cur
