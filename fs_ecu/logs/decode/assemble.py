"""Time-series assembly: decoded message samples -> rows on a regular time grid.

Each row at time t holds, per source, the newest *accepted* sample with
timestamp <= t (sample-and-hold, causal: what an ECU would have seen at t) and
its age. A source older than its stale limit makes the row's flag false and
its values NaN, so nothing stale is used silently. Rows come out as the log
streams in (a row is emitted once a later frame proves no earlier frame can
still arrive), so memory does not grow with the log.

Columns: t, gap, rel_speed, ego_speed, lead_valid, ego_valid, lead_source
(RADAR_LEAD = 0 for fs_ecu; the track slot 0..15 for a radar of tracks; -1
none), lead_age, ego_age, n_rejected (frames of the profile's IDs rejected in
(previous row, this row]) and per profile extras (Toyota: wheel_speed,
lead_lat).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fs_ecu.model.config import EcuSettings
from fs_ecu.logs.decode.lead import LeadSelector, LeadSelectorParams
from fs_ecu.logs.decode.profiles import Decoded, FsEcuProfile, OpendbcProfile, Profile

__all__ = ["SeriesAssembler", "BASE_COLUMNS", "KMH"]

KMH = 1.0 / 3.6
BASE_COLUMNS = ("t", "gap", "rel_speed", "ego_speed", "lead_valid", "ego_valid", "lead_source",
                "lead_age", "ego_age", "n_rejected")
INT_COLUMNS = ("lead_valid", "ego_valid", "lead_source", "n_rejected")


class _Stream:
    """Pending samples of one message + the newest sample before them (the carry)."""

    def __init__(self, fields: tuple[str, ...]) -> None:
        self.fields = fields
        self.pending: list[dict[str, np.ndarray]] = []
        self.carry: dict[str, np.ndarray] | None = None
        self.late = 0     # samples older than rows already emitted (out-of-order logs)

    def add(self, samples: dict[str, np.ndarray] | None) -> None:
        if samples is not None and samples["t"].size:
            self.pending.append({f: samples[f] for f in ("t", *self.fields)})

    def at(self, grid: np.ndarray, emitted_until: float) -> tuple[dict[str, np.ndarray], np.ndarray]:
        parts = ([self.carry] if self.carry is not None else []) + self.pending
        if not parts:
            nan = np.full(grid.shape, np.nan)
            return {f: nan for f in self.fields}, np.full(grid.shape, np.inf)
        cols = {f: np.concatenate([p[f] for p in parts]) for f in ("t", *self.fields)}
        t = cols["t"]
        if t.size > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            cols = {f: v[order] for f, v in cols.items()}
            t = cols["t"]
        if self.pending:
            self.late += int(sum(int((p["t"] < emitted_until).sum()) for p in self.pending))
        idx = np.searchsorted(t, grid, side="right") - 1
        have = idx >= 0
        j = np.maximum(idx, 0)
        vals = {f: np.where(have, cols[f][j], np.nan) for f in self.fields}
        age = np.where(have, grid - t[j], np.inf)
        if grid.size:
            # keep only samples later rows can still need: the newest one at or before the last row, and later ones
            keep_from = max(int(idx[-1]), 0)
            rest = {f: v[keep_from:] for f, v in cols.items()}
            self.carry = {f: v[:1] for f, v in rest.items()}
            self.pending = [{f: v[1:] for f, v in rest.items()}] if rest["t"].size > 1 else []
        return vals, age


@dataclass(frozen=True)
class AssemblyParams:
    rate_hz: float = 20.0
    ego_stale_s: float = 0.0      # 0: stale_periods * the nominal period of the profile's ego message
    lead_stale_s: float = 0.0

    def __post_init__(self) -> None:
        if not (0.1 <= self.rate_hz <= 1000.0):
            raise ValueError(f"rate_hz must be in [0.1, 1000], got {self.rate_hz}")
        if self.ego_stale_s < 0 or self.lead_stale_s < 0:
            raise ValueError("stale limits must be >= 0")


class SeriesAssembler:
    def __init__(self, profile: Profile, params: AssemblyParams | None = None,
                 lead_params: LeadSelectorParams | None = None) -> None:
        self.profile = profile
        self.params = params or AssemblyParams()
        ecu = EcuSettings()
        self.wheels = ""
        if isinstance(profile, OpendbcProfile):
            spec = profile.spec
            ego_period, radar_period = spec.periods
            self.extra_columns: tuple[str, ...] = ("wheel_speed", "lead_lat")
            self.ego_msg, self.ego_signal, self.ego_factor = spec.ego
            self.tracks = spec.tracks
            self.selector: LeadSelector | None = LeadSelector(lead_params)
            self.lead_source_names = list(spec.tracks)
            self.streams = {name: _Stream(("LONG_DIST", "LAT_DIST", "REL_SPEED", "VALID")) for name in self.tracks}
            self.wheels = spec.wheels
            self.streams[spec.wheels] = _Stream(("WHEEL_SPEED_FR", "WHEEL_SPEED_FL", "WHEEL_SPEED_RR", "WHEEL_SPEED_RL"))
        elif isinstance(profile, FsEcuProfile):
            ego_period, radar_period = ecu.ego_period_s, ecu.radar_period_s
            self.extra_columns = ()
            self.ego_msg, self.ego_signal, self.ego_factor = "EGO_SPEED", "SPEED", 1.0
            self.tracks = ()
            self.selector = None
            self.lead_source_names = ["RADAR_LEAD"]
            self.streams = {"RADAR_LEAD": _Stream(("LEAD_GAP", "LEAD_REL_SPEED", "LEAD_VALID"))}
        else:
            raise ValueError(f"no time-series mapping for profile {profile.name!r}")
        self.streams[self.ego_msg] = _Stream((self.ego_signal,))
        self.ego_stale = self.params.ego_stale_s or ecu.stale_periods * ego_period
        self.lead_stale = self.params.lead_stale_s or ecu.stale_periods * radar_period
        self.columns = BASE_COLUMNS + self.extra_columns
        self.t0: float | None = None
        self.k_next = 0
        self.t_last = -np.inf
        self.emitted_until = -np.inf
        self._rejected: list[np.ndarray] = []
        self.rows = 0

    def meta(self) -> dict:
        return {
            "rate_hz": self.params.rate_hz, "ego_stale_s": self.ego_stale, "lead_stale_s": self.lead_stale,
            "lead_source_names": self.lead_source_names,
            "lead_selection": self.selector.p.as_dict() if self.selector else None,
            "lead_switches": self.selector.switches if self.selector else None,
            "late_samples": int(sum(s.late for s in self.streams.values())),
            "t0": self.t0, "rows": self.rows, "columns": list(self.columns),
        }

    # ------------------------------------------------------------ feeding
    def feed(self, decoded: Decoded, t_first: float, t_last: float) -> dict[str, np.ndarray] | None:
        """Add one chunk's samples; return the rows now final (t < the chunk's last frame time)."""
        if self.t0 is None:
            self.t0 = float(t_first)
        for name, stream in self.streams.items():
            stream.add(decoded.messages.get(name))
        self._rejected.extend(decoded.rejected_times)
        self.t_last = max(self.t_last, float(t_last))
        return self._emit(strict=True)

    def finish(self) -> dict[str, np.ndarray] | None:
        return self._emit(strict=False) if self.t0 is not None else None

    def _emit(self, strict: bool) -> dict[str, np.ndarray] | None:
        assert self.t0 is not None, "rows are emitted only after the first chunk set t0"
        dt = 1.0 / self.params.rate_hz
        span = (self.t_last - self.t0) / dt
        k_end = int(np.ceil(span)) if strict else int(np.floor(span + 1e-9)) + 1
        if k_end <= self.k_next:
            return None
        k = np.arange(self.k_next, k_end)
        grid = self.t0 + k * dt
        if strict:
            grid = grid[grid < self.t_last]
            if not grid.size:
                return None
        self.k_next += grid.size
        out = self._rows(grid)
        self.emitted_until = float(grid[-1])
        self.rows += grid.size
        return out

    def _rows(self, grid: np.ndarray) -> dict[str, np.ndarray]:
        n = grid.size
        ego_vals, ego_age = self.streams[self.ego_msg].at(grid, self.emitted_until)
        ego_ok = ego_age <= self.ego_stale
        ego = np.where(ego_ok, ego_vals[self.ego_signal] * self.ego_factor, np.nan)
        cols: dict[str, np.ndarray] = {"t": grid, "ego_speed": ego, "ego_valid": ego_ok.astype(np.int8),
                                       "ego_age": ego_age}
        if self.selector is not None:
            dist, lat, rel, age = (np.empty((n, 16)) for _ in range(4))
            usable = np.empty((n, 16), bool)
            for i, name in enumerate(self.tracks):
                v, a = self.streams[name].at(grid, self.emitted_until)
                dist[:, i] = np.nan_to_num(v["LONG_DIST"], nan=np.inf)
                lat[:, i], rel[:, i], age[:, i] = v["LAT_DIST"], v["REL_SPEED"], a
                usable[:, i] = (v["VALID"] == 1) & (a <= self.lead_stale)
            src = self.selector.step(dist, lat, usable)
            has = src >= 0
            j = np.maximum(src, 0).astype(np.intp)
            r = np.arange(n)
            cols["gap"] = np.where(has, dist[r, j], np.nan)
            cols["rel_speed"] = np.where(has, rel[r, j], np.nan)
            cols["lead_lat"] = np.where(has, lat[r, j], np.nan)
            cols["lead_age"] = np.where(has, age[r, j], np.inf)
            cols["lead_valid"] = has.astype(np.int8)
            cols["lead_source"] = src.astype(np.int16)
            wv, wa = self.streams[self.wheels].at(grid, self.emitted_until)
            wheel = np.mean([wv[f] for f in self.streams[self.wheels].fields], axis=0) * self.ego_factor
            cols["wheel_speed"] = np.where(wa <= self.ego_stale * 2, wheel, np.nan)
        else:
            v, a = self.streams["RADAR_LEAD"].at(grid, self.emitted_until)
            ok = (v["LEAD_VALID"] == 1) & (a <= self.lead_stale)
            cols["gap"] = np.where(ok, v["LEAD_GAP"], np.nan)
            cols["rel_speed"] = np.where(ok, v["LEAD_REL_SPEED"], np.nan)
            cols["lead_age"] = a
            cols["lead_valid"] = ok.astype(np.int8)
            cols["lead_source"] = np.where(ok, 0, -1).astype(np.int16)
        rej = np.sort(np.concatenate(self._rejected)) if self._rejected else np.zeros(0)
        upto = np.searchsorted(rej, grid, side="right")
        counts = np.diff(np.concatenate([[0], upto]))
        cols["n_rejected"] = counts.astype(np.int32)
        self._rejected = [rej[upto[-1]:]] if rej.size > upto[-1] else []
        return {c: cols[c] for c in self.columns}
