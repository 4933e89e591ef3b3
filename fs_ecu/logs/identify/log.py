"""From a bus log to the fit's segments: the vehicle's request and response, cut by maneuver.

Which vehicle: each vehicle folder's ``maneuvers.py`` names the messages it reads and turns them into
the request on a uniform grid and the measured speed (``MESSAGES``, ``database``, ``response``,
``request_on_grid``); the log's vehicle is the one whose messages it carries (or ``vehicle=``).

Segments: a maneuver starts where the request jumps (by ``min_step`` within ``step_window``) after
``quiet_s`` of a steady request while engaged; it is named by the nearest maneuver of the set with
that initial speed and the sign of the first step whose actions, clipped to the log's request range
(the vehicle's rules), fit the request best (a jump no maneuver fits within ``max_mismatch`` on average,
relative to the step's size where that is above 1 m/s^2, e.g. the velocity law reaching standstill, is not a maneuver), and spans ``pre_s`` before the jump to ``post_s`` after the maneuver's
actions. A segment ends early where the car is stopped under a non-positive request (the fit's
model is linear; a standing car is not), and before the jump at standstill the request is 0 (the
car is held, whatever the brake request).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fs_ecu.ecu.maneuvers import MANEUVERS, Maneuver
from fs_ecu.logs.decode.readers import FrameReader
from fs_ecu.logs.identify.fit import IdentifyError, Segment
from fs_ecu.model.vehicle import VehicleParams
from fs_ecu.vehicles import vehicle_names

__all__ = ["Cut", "LogSeries", "cut_segments", "read_series"]


@dataclass
class LogSeries:
    vehicle: str
    t: np.ndarray            # s, uniform grid
    a_req: np.ndarray        # m/s^2
    v: np.ndarray            # m/s, measured, interpolated onto the grid
    engaged: np.ndarray      # bool


@dataclass
class Cut:
    maneuver: Maneuver
    onset: float             # s, the jump
    segment: Segment


def _vehicle_module(name: str) -> Any:
    return importlib.import_module(f"fs_ecu.vehicles.{name}.maneuvers")


def _decode(path: str | Path, mod: Any) -> dict[str, dict[str, np.ndarray]]:
    db = mod.database()
    by_id = {db.get_message_by_name(n).frame_id: db.get_message_by_name(n) for n in mod.MESSAGES}
    rows: dict[str, list[tuple[float, dict[str, float]]]] = {m.name: [] for m in by_id.values()}
    for chunk in FrameReader(path, keep_ids=np.array(list(by_id), np.uint32)):
        for t, fid, dlc, data in zip(chunk.t.tolist(), chunk.frame_id.tolist(), chunk.dlc.tolist(), chunk.data):
            msg = by_id[fid]
            try:
                sig = msg.decode(bytes(data[:dlc]), decode_choices=False, scaling=True)
            except Exception:   # a damaged frame is not a measurement; the others still are
                continue
            rows[msg.name].append((t, sig))
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, got in rows.items():
        if got:
            got.sort(key=lambda r: r[0])
            cols = {"t": np.array([r[0] for r in got])}
            for key in got[0][1]:
                cols[key] = np.array([float(r[1][key]) for r in got])
            out[name] = cols
    return out


def read_series(path: str | Path, vehicle_params: VehicleParams, vehicle: str | None = None,
                dt: float = 0.01) -> LogSeries:
    """The request and the response of the log's vehicle on a grid of `dt` (IdentifyError: one is missing)."""
    names = [vehicle] if vehicle else list(vehicle_names())
    best: tuple[int, str, dict[str, Any]] | None = None
    for name in names:
        mod = _vehicle_module(name)
        msgs = _decode(path, mod)
        score = sum(m["t"].size for m in msgs.values())
        if best is None or score > best[0]:
            best = (score, name, msgs)
    assert best is not None
    _, name, msgs = best
    mod = _vehicle_module(name)
    resp = mod.response(msgs)
    if resp is None:
        raise IdentifyError(f"{path}: no response: the log has no speed ({name}: {', '.join(mod.MESSAGES)})")
    tv, v = resp
    t = np.arange(tv[0], tv[-1], dt)
    vg = np.interp(t, tv, v)
    req = mod.request_on_grid(msgs, t, vg, vehicle_params)
    if req is None:
        raise IdentifyError(f"{path}: no request: the log has no command of the ECU ({name}: {', '.join(mod.MESSAGES)})")
    a, engaged = req
    return LogSeries(name, t, np.asarray(a, float), vg, np.asarray(engaged, bool))


def _pattern(m: Maneuver, n: int, dt: float) -> np.ndarray:
    edges = np.cumsum([0.0] + [a.duration for a in m.actions])
    i = np.minimum(np.searchsorted(edges, np.arange(n) * dt, side="right") - 1, len(m.actions) - 1)
    return np.array([a.accel for a in m.actions])[i]


def _classify(a: np.ndarray, v: np.ndarray, k: int, v0: float, dt: float, maneuvers: tuple[Maneuver, ...],
              lo: float, hi: float) -> tuple[Maneuver | None, float]:
    """The maneuver whose actions, clipped to the log's request range [lo, hi], fit the request from k best."""
    best, score = None, np.inf
    step = a[min(k + int(0.5 / dt), a.size - 1)] - (0.0 if v0 < 0.1 else a[k - 1])
    skip = int(round(1.0 / dt))     # the rise of a rate-limited request
    for m in maneuvers:
        if np.sign(m.actions[0].accel) != np.sign(step) or abs(m.initial_speed - v0) > 1.5:
            continue
        n = int(round(m.duration / dt))
        got = a[k:k + n]
        # up to where the car stands under a non-positive request (the law then asks for nothing more)
        stop = np.nonzero((v[k + skip:k + n] < 0.1) & (got[skip:] <= 0.0))[0]
        if stop.size:
            got = got[:skip + stop[0]]
        if got.size < 2 * skip:
            continue
        want = np.clip(_pattern(m, got.size, dt), lo, hi)
        # relative to the step the car could be asked for (a rate-limited +4 step reaches what it reaches)
        s = float(np.mean(np.abs(got[skip:] - want[skip:]))) / max(1.0, abs(float(want[-1])))
        if s < score:
            best, score = m, s
    return best, score


def cut_segments(series: LogSeries, maneuvers: tuple[Maneuver, ...] = MANEUVERS, *, quiet_s: float = 1.0,
                 quiet_ptp: float = 0.2, min_step: float = 0.3, step_window: float = 0.3, pre_s: float = 1.0,
                 post_s: float = 1.0, max_mismatch: float = 0.35) -> list[Cut]:
    """The maneuver runs in the log (see the module doc)."""
    t, a, v, eng = series.t, series.a_req, series.v, series.engaged
    dt = float(t[1] - t[0])
    nq, nw, npre = int(round(quiet_s / dt)), max(1, int(round(step_window / dt))), int(round(pre_s / dt))
    cuts: list[Cut] = []
    lo, hi = float(a[eng].min()) if eng.any() else 0.0, float(a[eng].max()) if eng.any() else 0.0
    k = max(nq, npre)
    n = t.size
    while k < n - nw:
        before = a[k - nq:k]
        jump = a[k + nw - 1] - a[k - 1]
        if (abs(a[k] - a[k - 1]) > 1e-6 and abs(jump) >= min_step and float(np.ptp(before)) <= quiet_ptp
                and eng[k - nq:k + nw].all()):
            m, score = _classify(a, v, k, float(v[k]), dt, maneuvers, lo, hi)
            if m is not None and score <= max_mismatch:
                end = min(n, k + int(round((m.duration + post_s) / dt)))
                first = k - npre
                seg_a, seg_v = a[first:end].copy(), v[first:end].copy()
                if v[k] < 0.1:
                    seg_a[:npre] = 0.0       # held at standstill before the jump
                stop = np.nonzero((seg_v[npre + 5:] < 0.1) & (seg_a[npre + 5:] <= 0.0))[0]
                if stop.size:
                    seg_a, seg_v = seg_a[:npre + 5 + stop[0]], seg_v[:npre + 5 + stop[0]]
                if eng[first:first + seg_a.size].all() and seg_a.size > npre + 10:
                    idx = sum(c.maneuver.name == m.name for c in cuts)
                    cuts.append(Cut(m, float(t[k]), Segment(f"{m.name}#{idx + 1}", dt, seg_a, seg_v)))
                    k = end
                    continue
        k += 1
    return cuts
