"""Drive-quality metrics: a limit-cycle detector and jerk per speed band.

Why a spectral detector: the FollowerStopper's low-speed chatter is a 2 Hz sawtooth (sharp
drops, slower rises). RMS jerk sees it only on a trace sampled well above 2 Hz, and the real
drives are recorded at 1 Hz, where a 2 Hz oscillation aliases away. The detector therefore
reads the replay's own trace (the plant's 100 Hz) and reports the share of the ego
acceleration's power (mean removed) between 1 and 5 Hz: a limit cycle puts most of the power
there, car following almost none (the lead's motion is slower than 0.5 Hz).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["SPEED_BANDS", "band_power_share", "jerk_by_speed_band", "limit_cycle_metrics"]

#: speed bands of the per-band jerk (m/s): stop-and-go, urban, highway
SPEED_BANDS = ((0.0, 5.0), (5.0, 15.0), (15.0, float("inf")))


def _band_key(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g}" if np.isfinite(hi) else f"{lo:g}+"


def band_power_share(t: np.ndarray, v: np.ndarray, lo_hz: float = 1.0, hi_hz: float = 5.0) -> float | None:
    """Share of the acceleration's power (mean removed) in [lo_hz, hi_hz]; None if too short/flat.

    `t` must be uniformly sampled (the replay trace is) and fast enough to see hi_hz.
    """
    if t.size < 16:
        return None
    dt = float(np.median(np.diff(t)))
    if not (dt > 0) or 0.5 / dt < hi_hz:
        raise ValueError(f"a trace sampled every {dt:g} s cannot show {hi_hz:g} Hz")
    a = np.diff(v) / dt
    a = a - a.mean()
    power = np.abs(np.fft.rfft(a)) ** 2
    f = np.fft.rfftfreq(a.size, d=dt)
    total = float(power[f > 0].sum())
    if total <= 1e-12:
        return None
    return float(power[(f >= lo_hz) & (f <= hi_hz)].sum() / total)


def jerk_by_speed_band(t: np.ndarray, v: np.ndarray) -> dict[str, float | None]:
    """RMS jerk (m/s^3) of a speed trace on its own grid, per band of the speed at each sample."""
    if t.size < 3:
        return {_band_key(lo, hi): None for lo, hi in SPEED_BANDS}
    dt = np.diff(t)
    a = np.diff(v) / dt
    jerk = np.diff(a) / (0.5 * (dt[1:] + dt[:-1]))
    vm = v[1:-1]
    out: dict[str, float | None] = {}
    for lo, hi in SPEED_BANDS:
        m = (vm >= lo) & (vm < hi)
        out[_band_key(lo, hi)] = round(float(np.sqrt(np.mean(jerk[m] ** 2))), 3) if m.any() else None
    return out


def limit_cycle_metrics(trace_t: np.ndarray, trace_v: np.ndarray, grid_t: np.ndarray) -> dict[str, Any]:
    """The quality figures of a run: 1-5 Hz share (on `trace_t`, if it can show 5 Hz), jerk per band (on `grid_t`).

    The replay passes its full trace and the recording's grid (the grid the other motion
    metrics, and the human column, use); the human passes its recording twice.
    """
    try:
        share = band_power_share(trace_t, trace_v)
    except ValueError:   # a 1 Hz recording cannot show a 2 Hz oscillation: not a figure, not a zero
        share = None
    out: dict[str, Any] = {"limit_cycle_share_1_5hz": None if share is None else round(share, 4)}
    bands = jerk_by_speed_band(grid_t, np.interp(grid_t, trace_t, trace_v))
    out.update({f"rms_jerk_{band}_mps3": value for band, value in bands.items()})
    return out
