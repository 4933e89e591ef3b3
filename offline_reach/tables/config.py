"""Reach-solve configuration: which closed loop, which grid, which scheme.

A reach config names an fs_ecu profile (the closed loop: controller, vehicle,
disturbance, criterion) and adds what only the offline solver needs. YAML::

    profile: paper              # a shipped fs_ecu profile name or a path to a profile YAML
    controller: fs              # fs (the profile's FollowerStopper) | fallback (the guard's braking command)
    system: closed_loop         # closed_loop | both_brake (free ego control u in [u_min, u_max], maximising)
    grid:                       # per axis [lo, hi, n]; uniform spacing
      gap: [0.0, 160.0, 101]
      rel_speed: [-20.0, 15.0, 71]
      ego_speed: [0.0, 35.0, 71]
      ego_accel: [-5.3, 3.5, 21]  # optional: the ego's actual acceleration (m/s^2), the 4-D model
      gap_grading: 1.0          # optional, (0, 1]: finer gap cells near gap lo (1 = uniform)
    actuator:                   # with ego_accel only (else the profile's vehicle.actuator):
      tau_lo: 0.2               #   lag interval (s), the adversary picks the worst tau_a in it
      tau_hi: 0.6
      dead_time_max: 0.1        #   dead time bound (s), covered as a disturbance on the request
    horizon_s: 10.0
    scheme: weno5_rk3           # weno5_rk3 | upwind1_euler
    dissipation: local          # global | local Lax-Friedrichs
    cfl: 0.75                   # <= 0.8
    conv_tol: null              # stop early once max |dV/dt| < conv_tol (m/s); null: run to horizon_s
    backend: numba              # numba (fused, parallel kernel) | numpy (reference implementation)

With ``ego_accel`` the solve is the 4-D actuator model (offline_reach.solver.dynamics.ActuatorDynamics):
the accel axis must hold every acceleration the car can have, [u_min, u_max] of the profile's
vehicle, and the actuator interval comes from the ``actuator`` block or, without one, from the
profile's ``vehicle.actuator``. A 3-D grid with an actuator that lags is refused: its table
would claim a model without the lag.

Errors are :class:`fs_ecu.model.config.ConfigError` naming the file, the key and the reason.

This is the config layer: the only place where the YAML's names become the
solver's values (:attr:`ReachConfig.settings`, :attr:`ReachConfig.dynamics`,
:attr:`ReachConfig.compiled`). The solver itself takes values only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping

from fs_ecu.model.config import ConfigError, EcuConfig, load_config, read_yaml
from fs_ecu.model.controller import ControllerParams

from offline_reach.solver.dissipation import LaxFriedrichs, global_lax_friedrichs, local_lax_friedrichs
from offline_reach.solver.dynamics import (ActuatorDynamics, ActuatorInterval, BothBrakeDynamics, ClosedLoopDynamics,
                                           Dynamics)
from offline_reach.solver.grid import AXIS_NAMES, CORE_AXES, GridSpec
from offline_reach.solver.settings import MAX_CFL, SolverSettings

__all__ = [
    "GridSpec", "ReachConfig", "load_reach_config", "reach_config_from_mapping", "list_reach_configs",
    "SCHEMES", "DISSIPATIONS", "SYSTEMS", "BACKENDS", "AXIS_NAMES", "MAX_CFL",
]

#: the YAML's `scheme:` names and the presets they stand for
SCHEMES: dict[str, Callable[..., SolverSettings]] = {
    "weno5_rk3": SolverSettings.weno5_rk3,
    "upwind1_euler": SolverSettings.upwind_euler,
}
#: the YAML's `dissipation:` names and their values
DISSIPATIONS: dict[str, LaxFriedrichs] = {"global": global_lax_friedrichs, "local": local_lax_friedrichs}
SYSTEMS = ("closed_loop", "both_brake")
BACKENDS = ("numba", "numpy")
CONTROLLERS = ("fs", "fallback")
_KEYS = ("name", "description", "profile", "controller", "system", "grid", "horizon_s", "scheme",
         "dissipation", "cfl", "conv_tol", "backend", "actuator")


@dataclass(frozen=True)
class ReachConfig:
    """Everything one reach solve needs; build it with :func:`load_reach_config` or directly."""

    ecu: EcuConfig
    system: str = "closed_loop"
    grid: GridSpec = GridSpec((0.0, -20.0, 0.0), (160.0, 15.0, 35.0), (101, 71, 71))  # the shipped grid
    horizon_s: float = 10.0
    scheme: str = "weno5_rk3"
    dissipation: str = "local"
    cfl: float = 0.75
    conv_tol: float | None = None
    controller: str = "fs"
    backend: str = "numba"
    name: str = "reach"
    source: str = "<defaults>"
    actuator: ActuatorInterval | None = None   # the 4-D model's interval; None: the profile's (or none)

    def __post_init__(self) -> None:
        checks = (
            ("system", self.system in SYSTEMS, f"must be one of {SYSTEMS}"),
            ("scheme", self.scheme in SCHEMES, f"must be one of {tuple(SCHEMES)}"),
            ("dissipation", self.dissipation in DISSIPATIONS, f"must be one of {tuple(DISSIPATIONS)}"),
            ("controller", self.controller in CONTROLLERS, f"must be one of {CONTROLLERS}"),
            ("backend", self.backend in BACKENDS, f"must be one of {BACKENDS}"),
        )
        for key, ok, reason in checks:
            if not ok:
                raise ConfigError(self.source, key, f"{reason}, got {getattr(self, key)!r}")
        if not _finite(self.horizon_s) or self.horizon_s <= 0:
            raise ConfigError(self.source, "horizon_s", f"must be a number > 0, got {self.horizon_s!r}")
        if not _finite(self.cfl) or not (0 < self.cfl <= MAX_CFL):
            raise ConfigError(self.source, "cfl", f"must be in (0, {MAX_CFL}], got {self.cfl!r}")
        if self.conv_tol is not None and (not _finite(self.conv_tol) or self.conv_tol <= 0):
            raise ConfigError(self.source, "conv_tol", f"must be null or a number > 0, got {self.conv_tol!r}")
        if not isinstance(self.grid, GridSpec):
            raise ConfigError(self.source, "grid", f"must be a GridSpec, got {type(self.grid).__name__}")
        self._check_actuator()
        object.__setattr__(self, "horizon_s", float(self.horizon_s))
        object.__setattr__(self, "cfl", float(self.cfl))
        if self.conv_tol is not None:
            object.__setattr__(self, "conv_tol", float(self.conv_tol))

    def _check_actuator(self) -> None:
        """The grid's dimension, the system and the actuator interval must agree (see the module doc)."""
        act = self.actuator_interval
        if self.grid.ndim == CORE_AXES:
            if self.actuator is not None or (act is not None and (act.tau_hi > 0 or act.dead_time_max > 0)):
                raise ConfigError(self.source, "grid.ego_accel",
                                  f"missing: the actuator ({_describe(act)}) is a state; give ego_accel: [lo, hi, n]")
            return
        if self.system != "closed_loop":
            raise ConfigError(self.source, "grid.ego_accel", f"the 4-D actuator model is a closed loop, "
                                                             f"system is {self.system!r}")
        if act is None:
            raise ConfigError(self.source, "actuator", "missing: a 4-D grid (ego_accel) needs the actuator interval "
                                                       "(tau_lo, tau_hi, dead_time_max) here or in the profile's vehicle")
        if act.tau_lo <= 0:
            raise ConfigError(self.source, "actuator.tau_lo", f"must be > 0 s for the 4-D model, got {act.tau_lo:g} "
                                                              "(an instant actuator is the 3-D model)")
        veh, lo, hi = self.ecu.vehicle, self.grid.lo[3], self.grid.hi[3]
        if lo > veh.u_min or hi < veh.u_max:
            raise ConfigError(self.source, "grid.ego_accel",
                              f"[{lo:g}, {hi:g}] m/s^2 does not hold the vehicle's accelerations "
                              f"[u_min, u_max] = [{veh.u_min:g}, {veh.u_max:g}]")

    @property
    def actuator_interval(self) -> ActuatorInterval | None:
        """The actuator the solve covers: the `actuator` block, else the profile's vehicle.actuator, else None."""
        if self.actuator is not None:
            return self.actuator
        profile_act = getattr(self.ecu.vehicle, "actuator", None)
        return None if profile_act is None else ActuatorInterval.of(profile_act)

    @property
    def closed_loop_controller(self) -> ControllerParams:
        """The controller analysed: the profile's FollowerStopper or the guard's fallback brake."""
        return self.ecu.fallback() if self.controller == "fallback" else self.ecu.controller

    @property
    def settings(self) -> SolverSettings:
        """The solver settings the `scheme`, `dissipation` and `cfl` keys stand for."""
        return SCHEMES[self.scheme](dissipation=DISSIPATIONS[self.dissipation], cfl=self.cfl)

    @property
    def dynamics(self) -> Dynamics:
        """The model the `system` (and `controller`) keys stand for."""
        if self.system == "both_brake":
            return BothBrakeDynamics(self.ecu)
        if self.grid.ndim > CORE_AXES:
            return ActuatorDynamics(self.ecu, self.closed_loop_controller, self.actuator_interval)  # type: ignore[arg-type]  # a 4-D grid has an interval (_check_actuator)
        return ClosedLoopDynamics(self.ecu, self.closed_loop_controller)

    @property
    def compiled(self) -> bool:
        """`backend: numba` runs the fused kernels, `numpy` the reference path."""
        return self.backend == "numba"

    def replace(self, **changes: Any) -> "ReachConfig":
        """A copy with some fields changed (e.g. a finer grid or another horizon)."""
        return replace(self, **changes)

    def to_meta(self) -> dict[str, Any]:
        meta = {
            "name": self.name, "profile": self.ecu.name, "controller": self.controller, "system": self.system,
            "grid": self.grid.to_meta(), "horizon_s": self.horizon_s, "scheme": self.scheme,
            "dissipation": self.dissipation, "cfl": self.cfl, "conv_tol": self.conv_tol,
        }
        if self.grid.ndim > CORE_AXES:
            meta["actuator"] = self.actuator_interval.to_meta()  # type: ignore[union-attr]  # a 4-D grid has an interval (_check_actuator)
        return meta


def _describe(act: ActuatorInterval | None) -> str:
    if act is None:
        return "none"
    return f"tau_a in [{act.tau_lo:g}, {act.tau_hi:g}] s, dead time <= {act.dead_time_max:g} s"


def _finite(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def _configs_dir() -> Path:
    return Path(str(resources.files("offline_reach.tables") / "configs"))


def list_reach_configs() -> list[str]:
    """Names of the reach configs shipped in offline_reach/tables/configs."""
    return sorted(p.stem for p in _configs_dir().glob("*.yaml"))


def _grid_from_mapping(source: str, block: Any) -> GridSpec:
    if not isinstance(block, Mapping):
        raise ConfigError(source, "grid", f"must be a mapping with keys {list(AXIS_NAMES[:CORE_AXES])} "
                                          f"(+ ego_accel), got {type(block).__name__}")
    extra = set(block) - set(AXIS_NAMES) - {"gap_grading"}
    if extra:
        raise ConfigError(source, f"grid.{sorted(extra)[0]}", f"unknown axis; known: {list(AXIS_NAMES)} (+ gap_grading)")
    beta = block.get("gap_grading", 1.0)
    if not _finite(beta) or not (0.0 < beta <= 1.0):
        raise ConfigError(source, "grid.gap_grading", f"must be a number in (0, 1] (1 = uniform), got {beta!r}")
    lo, hi, n = [], [], []
    names = AXIS_NAMES if AXIS_NAMES[CORE_AXES] in block else AXIS_NAMES[:CORE_AXES]
    for name in names:
        key = f"grid.{name}"
        if name not in block:
            raise ConfigError(source, key, "missing; give [lo, hi, n]")
        val = block[name]
        if not isinstance(val, (list, tuple)) or len(val) != 3:
            raise ConfigError(source, key, f"must be [lo, hi, n], got {val!r}")
        a, b, m = val
        if not (_finite(a) and _finite(b)):
            raise ConfigError(source, key, f"lo and hi must be finite numbers, got {val!r}")
        if isinstance(m, bool) or not isinstance(m, int) or m < 7:
            raise ConfigError(source, key, f"n must be an integer >= 7 (the WENO5 stencil), got {m!r}")
        if not a < b:
            raise ConfigError(source, key, f"need lo < hi, got [{a}, {b}]")
        lo.append(float(a))
        hi.append(float(b))
        n.append(m)
    return GridSpec(tuple(lo), tuple(hi), tuple(n), gap_grading=float(beta))


def reach_config_from_mapping(data: Any, source: str = "<mapping>", base_dir: Path | None = None) -> ReachConfig:
    """Validate a parsed reach-config mapping (see the module docstring for the keys)."""
    if not isinstance(data, Mapping):
        raise ConfigError(source, "<root>", f"a reach config must be a YAML mapping, got {type(data).__name__}")
    extra = set(data) - set(_KEYS)
    if extra:
        raise ConfigError(source, sorted(extra)[0], f"unknown key; known: {list(_KEYS)}")
    profile = data.get("profile", "paper")
    if not isinstance(profile, str):
        raise ConfigError(source, "profile", f"must be a profile name or a path, got {profile!r}")
    spec: str | Path = profile
    if base_dir is not None and Path(profile).suffix in (".yaml", ".yml") and not Path(profile).is_absolute():
        candidate = base_dir / profile
        if candidate.exists():
            spec = candidate
    try:
        ecu = load_config(spec)
    except ConfigError as exc:
        raise ConfigError(source, "profile", f"cannot load profile {profile!r}: {exc}") from None
    if "grid" not in data:
        raise ConfigError(source, "grid", "missing; give {gap: [lo, hi, n], rel_speed: [...], ego_speed: [...]}")
    grid = _grid_from_mapping(source, data["grid"])
    actuator = None
    if "actuator" in data:
        try:
            actuator = ActuatorInterval.of(data["actuator"]) if isinstance(data["actuator"], Mapping) else None
        except ValueError as exc:
            raise ConfigError(source, "actuator", str(exc).removeprefix("actuator: ")) from None
        if actuator is None:
            raise ConfigError(source, "actuator", f"must be a mapping of tau_lo, tau_hi, dead_time_max (s), "
                                                  f"got {data['actuator']!r}")
    name = data.get("name", Path(source).stem if source.endswith((".yaml", ".yml")) else "reach")
    if not isinstance(name, str):
        raise ConfigError(source, "name", f"must be a string, got {name!r}")
    kwargs: dict[str, Any] = {}
    for key in ("system", "scheme", "dissipation", "controller", "backend"):
        if key in data:
            if not isinstance(data[key], str):
                raise ConfigError(source, key, f"must be a string, got {data[key]!r}")
            kwargs[key] = data[key]
    for key in ("horizon_s", "cfl", "conv_tol"):
        if key in data:
            kwargs[key] = data[key]
    if "horizon_s" not in data:
        raise ConfigError(source, "horizon_s", "missing; give the horizon in seconds")
    return ReachConfig(ecu=ecu, grid=grid, name=name, source=source, actuator=actuator, **kwargs)


def load_reach_config(path_or_name: str | Path) -> ReachConfig:
    """Load a shipped reach config by name ('paper', 'both_brake', ...) or a YAML file by path."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        path = _configs_dir() / f"{path_or_name}.yaml"
        if not path.exists():
            raise ConfigError(str(path_or_name), "<config>",
                              f"no such reach config; shipped: {list_reach_configs()}")
    return reach_config_from_mapping(read_yaml(path), str(path), base_dir=path.parent)
