"""Fit the actuator model, a first-order lag tau_a behind a dead time theta, to recorded responses.

The model is the vehicle model's actuator:

    a'(t) = (a_req(t - theta) - a(t)) / tau_a,      v'(t) = a(t)

Why fit the speed and not the acceleration: the car's acceleration signal (on a Toyota the
accelerometer's ACCEL_X) carries the road grade and a bias, and differentiating a speed quantised
to 0.01 km/h amplifies its noise; the speed integrates the response, so white noise on it averages
out and a bias shows as a slope the fit absorbs in the segment's free offsets. Each segment (one
repeat of one maneuver) gets its own initial speed v0 and initial acceleration a0, which enter the
model linearly; so for a given (tau_a, theta) the best (v0, a0) is a 2-parameter least squares, and
the search runs only over (tau_a, theta): a coarse grid, then a fine one around its minimum.

The request is held between samples (the ECU sends a command and the car holds it until the next),
so the lag is discretised exactly for a zero-order-held input: a[k+1] = p a[k] + (1 - p) u[k],
p = exp(-dt/tau_a). A dead time that is not a whole number of samples shifts the held request by
linear interpolation between the two neighbouring whole-sample shifts.

The interval: the fit of every repeat on its own gives the spread the car really shows from run to
run (and the noise's effect on one run); the interval is the span of the per-repeat estimates and
the all-repeat estimate, widened on each side by the largest of twice their standard deviation, the
fit's resolution (the fine grid's step) and one sample period (the time resolution of the log). A log whose request never moves the car (too little
excitation) is refused rather than fitted to noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Sequence

import numpy as np

from fs_ecu.model.errors import FsEcuError

__all__ = ["Segment", "SegmentFit", "FitResult", "IdentifyError", "fit_actuator", "simulate_speed", "FitSettings"]


class IdentifyError(FsEcuError, ValueError):
    """The data cannot identify the actuator (no request, no response, too little excitation)."""


@dataclass(frozen=True)
class Segment:
    """One repeat of one maneuver on a uniform time grid: the held request and the measured speed."""

    name: str
    dt: float                 # s, the sample period of both series
    a_req: np.ndarray         # m/s^2, the request as the car holds it, one value per sample
    v: np.ndarray             # m/s, the measured speed at the same instants

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise IdentifyError(f"{self.name}: the sample period must be > 0, got {self.dt}")
        if self.a_req.shape != self.v.shape or self.a_req.ndim != 1:
            raise IdentifyError(f"{self.name}: request and speed must be 1-D series of one length")
        if not (np.all(np.isfinite(self.a_req)) and np.all(np.isfinite(self.v))):
            raise IdentifyError(f"{self.name}: the request or the speed has non-finite samples")


@dataclass(frozen=True)
class FitSettings:
    """The search: the ranges (s) the actuator is looked for in and the grid steps."""

    tau_range: tuple[float, float] = (0.02, 2.0)
    theta_range: tuple[float, float] = (0.0, 0.5)
    coarse_step: float = 0.04
    fine_step: float = 0.005
    # below this request range (m/s^2) a segment does not excite the actuator: no information on tau
    min_excitation: float = 0.3


@dataclass(frozen=True)
class SegmentFit:
    """One repeat fitted on its own: its spread across repeats is the car's run-to-run variation."""

    segment: str
    tau: float
    theta: float
    rms_residual: float           # m/s


@dataclass
class FitResult:
    tau: float                        # s, the all-repeat estimate
    theta: float                      # s
    tau_interval: tuple[float, float]
    theta_interval: tuple[float, float]
    rms_residual: float               # m/s, speed residual of the all-repeat fit
    per_segment: list[SegmentFit] = field(default_factory=list)

    def to_dict(self) -> dict[str, object]:
        return {"tau_s": self.tau, "theta_s": self.theta, "tau_interval_s": list(self.tau_interval),
                "theta_interval_s": list(self.theta_interval), "rms_residual_mps": self.rms_residual,
                "per_segment": [{"segment": f.segment, "tau_s": f.tau, "theta_s": f.theta,
                                 "rms_residual_mps": f.rms_residual} for f in self.per_segment]}


class _Stack:
    """All segments as rows of one padded matrix, so a candidate (tau_a, theta) is evaluated for every
    segment in one FFT: the lag is a causal convolution, and the padding after a segment's end cannot
    reach back into its samples."""

    def __init__(self, segments: Sequence[Segment]):
        self.dt = segments[0].dt
        if any(abs(seg.dt - self.dt) > 1e-12 for seg in segments):
            raise IdentifyError("all segments must share one sample period")
        self.n = max(seg.v.size for seg in segments)
        rows = len(segments)
        self.u = np.empty((rows, self.n))
        self.v = np.zeros((rows, self.n))
        self.mask = np.zeros((rows, self.n))
        for i, seg in enumerate(segments):
            m = seg.v.size
            self.u[i, :m], self.u[i, m:] = seg.a_req, seg.a_req[-1]
            self.v[i, :m], self.mask[i, :m] = seg.v, 1.0
        self.size = 1 << (2 * self.n - 1).bit_length()
        self._u_hat: dict[float, np.ndarray] = {}
        self._k_hat: dict[float, tuple[np.ndarray, float]] = {}
        self._free: dict[float, np.ndarray] = {}

    def _delayed_hat(self, theta: float) -> np.ndarray:
        """FFT of u(t - theta), the first value held before the start; fractional shifts interpolate."""
        if theta not in self._u_hat:
            shift = theta / self.dt
            k = int(math.floor(shift + 1e-9))
            frac = shift - k

            def whole(m: int) -> np.ndarray:
                if m <= 0:
                    return self.u
                m = min(m, self.n)
                return np.concatenate([np.repeat(self.u[:, :1], m, axis=1), self.u[:, : self.n - m]], axis=1)

            u = whole(k) if frac < 1e-9 else (1.0 - frac) * whole(k) + frac * whole(k + 1)
            self._u_hat[theta] = np.fft.rfft(u, self.size, axis=1)
        return self._u_hat[theta]

    def _kernel_hat(self, tau: float) -> tuple[np.ndarray, float]:
        if tau not in self._k_hat:
            p = math.exp(-self.dt / tau)
            powers = p ** np.arange(self.n)
            self._k_hat[tau] = (np.fft.rfft(powers, self.size), p)
            self._free[tau] = self._integrate(powers[None, :])[0]
        return self._k_hat[tau]

    def _integrate(self, a: np.ndarray) -> np.ndarray:
        """v[k] - v0 = dt * sum_{j<k} a[j]: the speed the plant integrates from the acceleration."""
        out = np.zeros_like(a)
        np.cumsum(a[:, :-1] * self.dt, axis=1, out=out[:, 1:])
        return out

    def sse(self, tau: float, theta: float) -> np.ndarray:
        """Per segment: the speed SSE of the best (v0, a0) for this (tau_a, theta)."""
        k_hat, p = self._kernel_hat(tau)
        conv = np.fft.irfft(self._delayed_hat(theta) * k_hat[None, :], self.size, axis=1)[:, : self.n]
        forced = np.zeros_like(conv)
        forced[:, 1:] = (1.0 - p) * conv[:, :-1]
        vf = self._integrate(forced)
        va0 = self._free[tau][None, :]
        # least squares of y = v - vf on (1, va0) per row, over the row's own samples (2x2 normal equations)
        w, y = self.mask, self.v - vf
        s1, sa, saa = w.sum(1), (w * va0).sum(1), (w * va0 * va0).sum(1)
        sy, say, syy = (w * y).sum(1), (w * va0 * y).sum(1), (w * y * y).sum(1)
        det = s1 * saa - sa * sa
        v0 = np.where(det > 0, (saa * sy - sa * say) / np.where(det > 0, det, 1.0), sy / s1)
        a0 = np.where(det > 0, (s1 * say - sa * sy) / np.where(det > 0, det, 1.0), 0.0)
        return np.maximum(syy - v0 * sy - a0 * say, 0.0)


def simulate_speed(a_req: np.ndarray, dt: float, tau: float, theta: float, v0: float, a0: float = 0.0) -> np.ndarray:
    """The fit's forward model: the speed for a held request from (v0, a0) (the report draws it)."""
    stack = _Stack([Segment("sim", dt, np.asarray(a_req, float), np.zeros(len(a_req)))])
    k_hat, p = stack._kernel_hat(tau)
    conv = np.fft.irfft(stack._delayed_hat(theta) * k_hat[None, :], stack.size, axis=1)[:, : stack.n]
    forced = np.zeros_like(conv)
    forced[:, 1:] = (1.0 - p) * conv[:, :-1]
    return v0 + stack._integrate(forced)[0] + a0 * stack._free[tau]


def _grid(stack: _Stack, taus: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """SSE per (tau, theta, segment)."""
    return np.array([[stack.sse(float(tau), float(th)) for th in thetas] for tau in taus])


def _axis(lo: float, hi: float, step: float, limits: tuple[float, float]) -> np.ndarray:
    lo, hi = max(lo, limits[0]), min(hi, limits[1])
    return np.round(np.arange(lo, hi + step / 2, step), 6)


def fit_actuator(segments: Sequence[Segment], settings: FitSettings | None = None) -> FitResult:
    """Fit (tau_a, theta) to all segments together and to each on its own; the interval from both."""
    s = settings or FitSettings()
    if not segments:
        raise IdentifyError("no maneuver segment to fit (the log has no request with a response)")
    excited = [seg for seg in segments if float(np.ptp(seg.a_req)) >= s.min_excitation]
    if not excited:
        span = max(float(np.ptp(seg.a_req)) for seg in segments)
        raise IdentifyError(f"too little excitation: the request spans at most {span:.3f} m/s^2 "
                            f"(at least {s.min_excitation} m/s^2 needed in one maneuver)")
    stack = _Stack(excited)
    taus = _axis(*s.tau_range, s.coarse_step, s.tau_range)
    thetas = _axis(*s.theta_range, s.coarse_step, s.theta_range)
    coarse = _grid(stack, taus, thetas).sum(axis=2)
    i, j = np.unravel_index(int(np.argmin(coarse)), coarse.shape)
    # the fine grid around the coarse minimum, wide enough for every repeat's own minimum
    w = 1.25 * s.coarse_step
    taus = _axis(taus[i] - w, taus[i] + w, s.fine_step, s.tau_range)
    thetas = _axis(thetas[j] - w, thetas[j] + w, s.fine_step, s.theta_range)
    fine = _grid(stack, taus, thetas)
    total = fine.sum(axis=2)
    i, j = np.unravel_index(int(np.argmin(total)), total.shape)
    tau, theta = float(taus[i]), float(thetas[j])
    n = int(stack.mask.sum())
    per = []
    for k, seg in enumerate(excited):
        ik, jk = np.unravel_index(int(np.argmin(fine[:, :, k])), total.shape)
        per.append(SegmentFit(seg.name, float(taus[ik]), float(thetas[jk]),
                              math.sqrt(float(fine[ik, jk, k]) / seg.v.size)))

    def interval(best: float, values: list[float], lo_limit: float) -> tuple[float, float]:
        vals = np.array([*values, best])
        # one sample period at least: the log's timestamps and the held request resolve time no finer
        widen = max(2.0 * float(np.std(vals)), s.fine_step, stack.dt)
        return max(float(vals.min()) - widen, lo_limit), float(vals.max()) + widen

    return FitResult(tau=tau, theta=theta,
                     tau_interval=interval(tau, [f.tau for f in per], s.tau_range[0]),
                     theta_interval=interval(theta, [f.theta for f in per], 0.0),
                     rms_residual=math.sqrt(float(total[i, j]) / n), per_segment=per)
