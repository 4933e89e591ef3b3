"""Lead selection among the Toyota radar's 16 track slots (TRACK_A_0..15): one rule for the log
decoder (fs_ecu.logs.decode) and the RAV4 vehicle interface (fs_ecu.ecu.vehicles.toyota_rx).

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

    def step(self, dist: np.ndarray, lat: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """Lead track index per row (-1: none) for (rows, 16) held track states."""
        p = self.p
        usable = usable & (dist < NO_TARGET_M)
        absl = np.abs(lat)
        in_entry = usable & (absl <= p.entry_lat_m)
        in_exit = usable & (absl <= p.exit_lat_m)
        masked = np.where(in_entry, dist, np.inf)
        nearest = np.argmin(masked, axis=1) if masked.size else np.zeros(0, int)
        nearest_d = masked[np.arange(masked.shape[0]), nearest] if masked.size else np.zeros(0)
        nearest = np.where(np.isfinite(nearest_d), nearest, -1).tolist()
        nearest_d = nearest_d.tolist()
        exit_l = in_exit.tolist()
        dist_l = dist.tolist()
        out = np.empty(len(nearest), np.int16)
        cur, last_d = self.current, self._last_dist
        chal, nchal = self._challenger, self._challenge_rows
        for k in range(len(nearest)):
            if cur >= 0:
                d = dist_l[k][cur]
                if not exit_l[k][cur] or (last_d == last_d and abs(d - last_d) > p.jump_m):
                    cur = -1
            if cur < 0:
                if nearest[k] >= 0:
                    cur = nearest[k]
                    self.switches += 1
                chal, nchal = -1, 0
            else:
                n = nearest[k]
                if n >= 0 and n != cur and nearest_d[k] < dist_l[k][cur] - p.switch_margin_m:
                    nchal = nchal + 1 if n == chal else 1
                    chal = n
                    if nchal >= p.switch_rows:
                        cur, chal, nchal = n, -1, 0
                        self.switches += 1
                else:
                    chal, nchal = -1, 0
            last_d = dist_l[k][cur] if cur >= 0 else float("nan")
            out[k] = cur
        self.current, self._last_dist = cur, last_d
        self._challenger, self._challenge_rows = chal, nchal
        return out
