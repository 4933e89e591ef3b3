"""The (modified) FollowerStopper: the one controller function of the project.

The real-time loop, the offline HJ solver and the HIL harness all call
:func:`follower_stopper`. It follows the paper (Chou et al., "Reachability
Analysis for FollowerStopper"), eqs. (1)-(2) and the time-headway modification
of eq. (10):

    v_rel* = min(v_rel, 0)
    x_j    = omega_j + v_rel*^2 / (2 alpha_j) + h_j * v_ego          j = 1, 2, 3
    v      = min(max(v_lead, 0), r),   v_lead = v_ego + v_rel
    v_cmd  = 0                                   gap <= x_1          (region 0)
             v (gap - x_1) / (x_2 - x_1)         x_1 < gap <= x_2    (region 1)
             v + (r - v)(gap - x_2)/(x_3 - x_2)  x_2 < gap <= x_3    (region 2)
             r                                   otherwise           (region 3)

With h = (0, 0, 0) it is the original FollowerStopper.

The function accepts numpy arrays (broadcast) or plain floats. The scalar path
exists because the ECU calls it every cycle and numpy's per-call overhead on
0-d inputs is tens of microseconds; both paths evaluate the same formulas and
tests check they agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from fs_ecu.model.errors import FsEcuError

__all__ = [
    "ControllerParams",
    "FollowerStopperParams",
    "FallbackParams",
    "ParameterError",
    "follower_stopper",
    "fallback_brake",
    "controller_command",
    "switching_gaps",
    "ORIGINAL_H",
    "MODIFIED_H",
]

ORIGINAL_H = (0.0, 0.0, 0.0)
MODIFIED_H = (0.4, 1.2, 1.8)


class ParameterError(FsEcuError, ValueError):
    """A controller, vehicle or config parameter is invalid: `key` names it (relative to its block
    where the block is not known here), `reason` is the whole message."""

    def __init__(self, reason: str, key: str = "") -> None:
        super().__init__(reason, key=key, message=reason)


def _triple(name: str, value: Any) -> tuple[float, float, float]:
    try:
        vals = tuple(float(v) for v in value)
    except TypeError as exc:
        raise ParameterError(f"{name} must be a list of 3 numbers, got {value!r}", key=f"{name}") from exc
    except ValueError as exc:
        raise ParameterError(f"{name} must contain numbers, got {value!r}", key=f"{name}") from exc
    if len(vals) != 3:
        raise ParameterError(f"{name} must have exactly 3 values, got {len(vals)}", key=f"{name}")
    if not all(math.isfinite(v) for v in vals):
        raise ParameterError(f"{name} must be finite, got {vals}", key=f"{name}")
    return vals


@dataclass(frozen=True)
class FollowerStopperParams:
    """Design parameters of the FollowerStopper (defaults: the study's modified one)."""

    omega: tuple[float, float, float] = (4.5, 5.25, 6.0)
    alpha: tuple[float, float, float] = (1.5, 1.0, 0.5)
    h: tuple[float, float, float] = MODIFIED_H
    r: float = 30.0
    name: str = field(default="modified_followerstopper")

    def __post_init__(self) -> None:
        omega = _triple("omega", self.omega)
        alpha = _triple("alpha", self.alpha)
        h = _triple("h", self.h)
        if isinstance(self.r, (bool, str)):  # float() would take True or "30" silently
            raise ParameterError(f"r must be a number, got {self.r!r}", key="r")
        try:
            r = float(self.r)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"r must be a number, got {self.r!r}", key="r") from exc
        if not (omega[0] < omega[1] < omega[2]):
            raise ParameterError(f"omega must be strictly increasing, got {omega}", key="omega")
        if omega[0] < 0:
            raise ParameterError(f"omega must be non-negative, got {omega}", key="omega")
        if not all(a > 0 for a in alpha):
            raise ParameterError(f"alpha must be > 0, got {alpha}", key="alpha")
        if not (h[0] <= h[1] <= h[2]):
            raise ParameterError(f"h must be non-decreasing, got {h}", key="h")
        if h[0] < 0:
            raise ParameterError(f"h must be non-negative, got {h}", key="h")
        if not (math.isfinite(r) and r > 0):
            raise ParameterError(f"r must be > 0, got {self.r!r}", key="r")
        # alpha must be non-increasing too, or x_1 < x_2 < x_3 fails at large |v_rel|
        # and the piecewise formula divides by zero or a negative width.
        if not (alpha[0] >= alpha[1] >= alpha[2]):
            raise ParameterError(f"alpha must be non-increasing so that x_1 < x_2 < x_3, got {alpha}", key="alpha")
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "r", r)

    @classmethod
    def original(cls) -> "FollowerStopperParams":
        return cls(h=ORIGINAL_H, name="original_followerstopper")

    @classmethod
    def modified(cls) -> "FollowerStopperParams":
        return cls(h=MODIFIED_H, name="modified_followerstopper")

    def to_meta(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "omega": list(self.omega),
            "alpha": list(self.alpha),
            "h": list(self.h),
            "r": self.r,
        }


@dataclass(frozen=True)
class FallbackParams:
    """The guard's fallback: a speed command that brakes at `decel` even when held.

    The ECU computes its command once per period and holds it (zero-order
    hold). Under the lag model a = clip((v_cmd - v_ego)/tau, u_min, u_max) a
    command v_ego - decel*tau brakes at `decel` only at the instant it is
    computed: as the ego slows during the period, the lag eases the braking
    (2.46 instead of 3 m/s^2 on average over 50 ms at tau = 0.1 s). The
    command is therefore

        v_cmd = max(v_ego - decel * (tau + hold_s), 0)

    which, held for any period T <= hold_s, brakes at least at `decel` on
    average over the period (for decel <= -u_min; proof in docs/fs_ecu.md,
    "The fallback under the hold"). At decel = -u_min, the ECU's choice, the
    ego is in saturation for the whole period: a = u_min exactly, held or
    re-evaluated every instant, so the continuous-time table of this loop is
    also the table of the sampled loop. Near standstill it commands 0: the
    lag's tail is then the hardest braking any command can give.
    """

    decel: float = 5.3
    tau: float = 0.1
    r: float = 30.0
    hold_s: float = 0.05
    name: str = "fallback_brake"

    def __post_init__(self) -> None:
        for key in ("decel", "tau", "r", "hold_s"):
            val = getattr(self, key)
            if isinstance(val, (bool, str)):
                raise ParameterError(f"fallback.{key} must be a number, got {val!r}", key=key)
            try:
                fval = float(val)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"fallback.{key} must be a number, got {val!r}", key=key) from exc
            ok = math.isfinite(fval) and (0.0 <= fval <= 1.0 if key == "hold_s" else fval > 0)
            if not ok:
                raise ParameterError(f"fallback.{key} must be {'in [0, 1] s' if key == 'hold_s' else '> 0'}, "
                                     f"got {val!r}", key=key)
            object.__setattr__(self, key, fval)

    @property
    def offset(self) -> float:
        """v_ego - v_cmd (m/s) away from standstill."""
        return self.decel * (self.tau + self.hold_s)

    def to_meta(self) -> dict[str, Any]:
        return {"name": self.name, "decel": self.decel, "tau": self.tau, "r": self.r, "hold_s": self.hold_s}


ControllerParams = FollowerStopperParams | FallbackParams


def switching_gaps(rel_speed: Any, ego_speed: Any, p: FollowerStopperParams) -> tuple[Any, Any, Any]:
    """Switching gaps x_1, x_2, x_3 (m) for arrays or floats."""
    if isinstance(rel_speed, float) and isinstance(ego_speed, float):
        vr = rel_speed if rel_speed < 0.0 else 0.0
        vr2 = vr * vr
        return tuple(  # type: ignore[return-value]  # a 3-long generator; mypy sees tuple[float, ...]
            p.omega[j] + vr2 / (2.0 * p.alpha[j]) + p.h[j] * ego_speed for j in range(3)
        )
    vr = np.minimum(np.asarray(rel_speed, dtype=float), 0.0)
    vr2 = vr * vr
    ego = np.asarray(ego_speed, dtype=float)
    return tuple(p.omega[j] + vr2 / (2.0 * p.alpha[j]) + p.h[j] * ego for j in range(3))


def _fs_scalar(gap: float, rel_speed: float, ego_speed: float, p: FollowerStopperParams) -> tuple[float, int]:
    vr = rel_speed if rel_speed < 0.0 else 0.0
    vr2 = vr * vr
    om, al, hh, r = p.omega, p.alpha, p.h, p.r
    x1 = om[0] + vr2 / (2.0 * al[0]) + hh[0] * ego_speed
    if gap <= x1:
        return 0.0, 0
    v_lead = ego_speed + rel_speed
    v = v_lead if v_lead > 0.0 else 0.0
    if v > r:
        v = r
    x2 = om[1] + vr2 / (2.0 * al[1]) + hh[1] * ego_speed
    if gap <= x2:
        return v * (gap - x1) / (x2 - x1), 1
    x3 = om[2] + vr2 / (2.0 * al[2]) + hh[2] * ego_speed
    if gap <= x3:
        return v + (r - v) * (gap - x2) / (x3 - x2), 2
    return r, 3


def _fs_array(gap: Any, rel_speed: Any, ego_speed: Any, p: FollowerStopperParams) -> tuple[np.ndarray, np.ndarray]:
    gap, rel_speed, ego_speed = np.broadcast_arrays(
        np.asarray(gap, dtype=float), np.asarray(rel_speed, dtype=float), np.asarray(ego_speed, dtype=float)
    )
    x1, x2, x3 = switching_gaps(rel_speed, ego_speed, p)
    v = np.minimum(np.maximum(ego_speed + rel_speed, 0.0), p.r)
    # Each branch is evaluated only where it applies (x_j widths are > 0 by the
    # parameter checks, so no division by zero anywhere).
    region = np.where(gap <= x1, 0, np.where(gap <= x2, 1, np.where(gap <= x3, 2, 3))).astype(np.int8)
    v_cmd = np.full(gap.shape, p.r, dtype=float)
    v_cmd[region == 0] = 0.0
    m1 = region == 1
    v_cmd[m1] = v[m1] * (gap[m1] - x1[m1]) / (x2[m1] - x1[m1])
    m2 = region == 2
    v_cmd[m2] = v[m2] + (p.r - v[m2]) * (gap[m2] - x2[m2]) / (x3[m2] - x2[m2])
    return v_cmd, region


def follower_stopper(gap: Any, rel_speed: Any, ego_speed: Any, p: FollowerStopperParams) -> tuple[Any, Any]:
    """Commanded speed (m/s) and region (0..3) of the (modified) FollowerStopper.

    gap: m, rel_speed: lead minus ego (m/s), ego_speed: m/s. Floats in, floats
    out (fast path for the real-time loop); anything else is treated as arrays
    and broadcast.
    """
    if type(gap) is float and type(rel_speed) is float and type(ego_speed) is float:
        return _fs_scalar(gap, rel_speed, ego_speed, p)
    return _fs_array(gap, rel_speed, ego_speed, p)


def fallback_brake(gap: Any, rel_speed: Any, ego_speed: Any, p: FallbackParams) -> tuple[Any, Any]:
    """The guard's fallback braking speed command; region is always 0."""
    if type(ego_speed) is float:
        v = ego_speed - p.offset
        return (v if v > 0.0 else 0.0), 0
    gap, rel_speed, ego_speed = np.broadcast_arrays(
        np.asarray(gap, dtype=float), np.asarray(rel_speed, dtype=float), np.asarray(ego_speed, dtype=float)
    )
    return np.maximum(ego_speed - p.offset, 0.0), np.zeros(gap.shape, dtype=np.int8)


def controller_command(gap: Any, rel_speed: Any, ego_speed: Any, p: ControllerParams) -> tuple[Any, Any]:
    """Dispatch on the parameter type: the closed loop analysed by the solver."""
    if isinstance(p, FallbackParams):
        return fallback_brake(gap, rel_speed, ego_speed, p)
    return follower_stopper(gap, rel_speed, ego_speed, p)


def controller_from_mapping(block: Mapping[str, Any], where: str = "controller") -> ControllerParams:
    """Build controller parameters from a config/meta block; errors name the key."""
    if not isinstance(block, Mapping):
        raise ParameterError(f"{where} must be a mapping, got {type(block).__name__}", key=f"{where}")
    name = block.get("name", "modified_followerstopper")
    if not isinstance(name, str):
        raise ParameterError(f"{where}.name must be a string, got {name!r}", key=f"{where}.name")
    known_fs = {"name", "omega", "alpha", "h", "r"}
    known_fb = {"name", "decel", "tau", "r", "hold_s"}
    if name == "fallback_brake":
        extra = set(block) - known_fb
        if extra:
            raise ParameterError(f"{where}: unknown key(s) {sorted(extra)} for fallback_brake", key=f"{where}")
        kwargs = {k: block[k] for k in known_fb - {"name"} if k in block}
        try:
            return FallbackParams(**kwargs)
        except ParameterError as exc:
            raise ParameterError(f"{where}.{exc}", key=f"{where}.{exc.key}" if exc.key else where) from None
    extra = set(block) - known_fs
    if extra:
        raise ParameterError(f"{where}: unknown key(s) {sorted(extra)}", key=f"{where}")
    defaults = FollowerStopperParams()
    kwargs = {k: block.get(k, getattr(defaults, k)) for k in ("omega", "alpha", "h", "r")}
    try:
        return FollowerStopperParams(name=str(name), **kwargs)
    except ParameterError as exc:
        raise ParameterError(f"{where}.{exc}", key=f"{where}.{exc.key}" if exc.key else where) from None
