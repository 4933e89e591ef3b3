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
      gap_grading: 1.0          # optional, (0, 1]: finer gap cells near gap lo (1 = uniform)
    horizon_s: 10.0
    scheme: weno5_rk3           # weno5_rk3 | upwind1_euler
    dissipation: local          # global | local Lax-Friedrichs
    cfl: 0.75                   # <= 0.8
    conv_tol: null              # stop early once max |dV/dt| < conv_tol (m/s); null: run to horizon_s
    backend: numba              # numba (fused, parallel kernel) | numpy (reference implementation)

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
from offline_reach.solver.dynamics import BothBrakeDynamics, ClosedLoopDynamics, Dynamics
from offline_reach.solver.grid import AXIS_NAMES, GridSpec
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
         "dissipation", "cfl", "conv_tol", "backend")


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
        object.__setattr__(self, "horizon_s", float(self.horizon_s))
        object.__setattr__(self, "cfl", float(self.cfl))
        if self.conv_tol is not None:
            object.__setattr__(self, "conv_tol", float(self.conv_tol))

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
        return ClosedLoopDynamics(self.ecu, self.closed_loop_controller)

    @property
    def compiled(self) -> bool:
        """`backend: numba` runs the fused kernels, `numpy` the reference path."""
        return self.backend == "numba"

    def replace(self, **changes: Any) -> "ReachConfig":
        """A copy with some fields changed (e.g. a finer grid or another horizon)."""
        return replace(self, **changes)

    def to_meta(self) -> dict[str, Any]:
        return {
            "name": self.name, "profile": self.ecu.name, "controller": self.controller, "system": self.system,
            "grid": self.grid.to_meta(), "horizon_s": self.horizon_s, "scheme": self.scheme,
            "dissipation": self.dissipation, "cfl": self.cfl, "conv_tol": self.conv_tol,
        }


def _finite(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def _configs_dir() -> Path:
    return Path(str(resources.files("offline_reach.tables") / "configs"))


def list_reach_configs() -> list[str]:
    """Names of the reach configs shipped in offline_reach/tables/configs."""
    return sorted(p.stem for p in _configs_dir().glob("*.yaml"))


def _grid_from_mapping(source: str, block: Any) -> GridSpec:
    if not isinstance(block, Mapping):
        raise ConfigError(source, "grid", f"must be a mapping with keys {list(AXIS_NAMES)}, got {type(block).__name__}")
    extra = set(block) - set(AXIS_NAMES) - {"gap_grading"}
    if extra:
        raise ConfigError(source, f"grid.{sorted(extra)[0]}", f"unknown axis; known: {list(AXIS_NAMES)} (+ gap_grading)")
    beta = block.get("gap_grading", 1.0)
    if not _finite(beta) or not (0.0 < beta <= 1.0):
        raise ConfigError(source, "grid.gap_grading", f"must be a number in (0, 1] (1 = uniform), got {beta!r}")
    lo, hi, n = [], [], []
    for name in AXIS_NAMES:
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
    return GridSpec(tuple(lo), tuple(hi), tuple(n), gap_grading=float(beta))  # type: ignore[arg-type]  # 3 axes were appended; mypy sees tuple[X, ...]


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
    return ReachConfig(ecu=ecu, grid=grid, name=name, source=source, **kwargs)


def load_reach_config(path_or_name: str | Path) -> ReachConfig:
    """Load a shipped reach config by name ('paper', 'both_brake', ...) or a YAML file by path."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        path = _configs_dir() / f"{path_or_name}.yaml"
        if not path.exists():
            raise ConfigError(str(path_or_name), "<config>",
                              f"no such reach config; shipped: {list_reach_configs()}")
    return reach_config_from_mapping(read_yaml(path), str(path), base_dir=path.parent)
