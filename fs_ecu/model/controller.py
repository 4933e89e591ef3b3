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

:func:`fs_law` is the law's one definition: plain floats in and out, its numbers in one
tuple (:data:`FS_LAW_FIELDS`, :attr:`FollowerStopperParams.law`), so that the ECU calls it as it stands every cycle and
offline_reach compiles this very function with numba (``offline_reach.law``) for its
simulation kernels and the certificate's flow. :func:`fallback_law` is the same for the
guard's fallback. The array path of :func:`follower_stopper` and :func:`fallback_brake`
applies the scalar functions element by element (``np.frompyfunc``): it is used once per solve
on the grid and in tests, where its speed does not matter, and it cannot drift from the scalar
one. Nothing here imports numba: the ECU installs without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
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
    "FsLaw",
    "FS_LAW_FIELDS",
    "fs_law",
    "fallback_law",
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


#: The FollowerStopper's numbers as :func:`fs_law` reads them, in this order: a plain tuple of floats
#: (numba types it as one; CPython unpacks an exact tuple fastest). inv2a_j = 1 / (2 alpha_j): the law
#: multiplies by it, as a division costs several products in the compiled simulation's inner loop.
FS_LAW_FIELDS = ("omega1", "omega2", "omega3", "inv2a1", "inv2a2", "inv2a3", "h1", "h2", "h3", "r")
FsLaw = tuple[float, float, float, float, float, float, float, float, float, float]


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

    @cached_property
    def law(self) -> FsLaw:
        """The checked parameters in the form the law reads (computed once per instance)."""
        return (*self.omega, *(1.0 / (2.0 * a) for a in self.alpha), *self.h, self.r)  # type: ignore[return-value]  # 3 + 3 + 3 + 1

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

    @cached_property
    def offset(self) -> float:
        """v_ego - v_cmd (m/s) away from standstill (computed once: the guard's override reads it every cycle)."""
        return self.decel * (self.tau + self.hold_s)

    def to_meta(self) -> dict[str, Any]:
        return {"name": self.name, "decel": self.decel, "tau": self.tau, "r": self.r, "hold_s": self.hold_s}


ControllerParams = FollowerStopperParams | FallbackParams


def fs_law(gap: float, rel_speed: float, ego_speed: float, law: FsLaw) -> tuple[float, int]:
    """The FollowerStopper: (v_cmd in m/s, region 0..3) for one state (the module docstring's formulas).

    The one definition of the law. Plain floats and one tuple (:data:`FS_LAW_FIELDS`), no numpy and
    no calls, so that numba compiles it unchanged; a switching gap is formed only once its region
    is reached (the ECU runs this every cycle).
    """
    omega1, omega2, omega3, inv2a1, inv2a2, inv2a3, h1, h2, h3, r = law
    vr = rel_speed if rel_speed < 0.0 else 0.0
    vr2 = vr * vr
    x1 = omega1 + vr2 * inv2a1 + h1 * ego_speed
    if gap <= x1:
        return 0.0, 0
    v_lead = ego_speed + rel_speed
    v = v_lead if v_lead > 0.0 else 0.0
    if v > r:
        v = r
    x2 = omega2 + vr2 * inv2a2 + h2 * ego_speed
    if gap <= x2:
        return v * (gap - x1) / (x2 - x1), 1
    x3 = omega3 + vr2 * inv2a3 + h3 * ego_speed
    if gap <= x3:
        return v + (r - v) * (gap - x2) / (x3 - x2), 2
    return r, 3


def fallback_law(ego_speed: float, offset: float) -> float:
    """The guard's fallback command max(v_ego - offset, 0) (offset: :attr:`FallbackParams.offset`); NaN -> 0."""
    v = ego_speed - offset
    return v if v > 0.0 else 0.0


def _elementwise(fn: Any, gap: Any, rel_speed: Any, ego_speed: Any) -> tuple[np.ndarray, np.ndarray]:
    """(v_cmd, region) of a scalar law ``fn(gap, rel, ego) -> (v, region)`` over broadcast arrays."""
    args = np.broadcast_arrays(np.asarray(gap, dtype=float), np.asarray(rel_speed, dtype=float),
                               np.asarray(ego_speed, dtype=float))
    v, region = np.frompyfunc(fn, 3, 2)(*args)
    return np.asarray(v, dtype=float).reshape(args[0].shape), np.asarray(region, dtype=np.int8).reshape(args[0].shape)


def follower_stopper(gap: Any, rel_speed: Any, ego_speed: Any, p: FollowerStopperParams) -> tuple[Any, Any]:
    """Commanded speed (m/s) and region (0..3) of the (modified) FollowerStopper.

    gap: m, rel_speed: lead minus ego (m/s), ego_speed: m/s. Floats in, floats
    out (the real-time loop: :func:`fs_law` itself); anything else is treated as
    arrays, broadcast, and evaluated element by element with :func:`fs_law`.
    """
    if type(gap) is float and type(rel_speed) is float and type(ego_speed) is float:
        return fs_law(gap, rel_speed, ego_speed, p.law)
    law = p.law
    return _elementwise(lambda g, r, e: fs_law(g, r, e, law), gap, rel_speed, ego_speed)


def fallback_brake(gap: Any, rel_speed: Any, ego_speed: Any, p: FallbackParams) -> tuple[Any, Any]:
    """The guard's fallback braking speed command (:func:`fallback_law`); region is always 0."""
    offset = p.offset
    if type(ego_speed) is float:
        return fallback_law(ego_speed, offset), 0
    return _elementwise(lambda g, r, e: (fallback_law(e, offset), 0), gap, rel_speed, ego_speed)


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
