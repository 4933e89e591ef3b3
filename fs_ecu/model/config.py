"""YAML configuration: profiles shipped with the package, strict validation.

A config has the blocks that define the closed loop (``controller``,
``vehicle``, ``disturbance``, ``criterion``; these four are hashed into a
table's ``params_sha256``) plus the run-time blocks ``ecu`` and ``guard``.
Unknown keys, wrong types and out-of-range values are refused with a
:class:`ConfigError` naming the file, the key and the reason.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from fs_ecu.model.errors import FsEcuError
from fs_ecu.model.controller import ControllerParams, FallbackParams, ParameterError, controller_from_mapping
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams

__all__ = [
    "ConfigError",
    "Criterion",
    "EcuSettings",
    "GuardSettings",
    "EcuConfig",
    "load_config",
    "list_profiles",
    "params_sha256",
    "DEFAULT_PROFILE",
]

DEFAULT_PROFILE = "paper"


class ConfigError(FsEcuError, ValueError):
    """An invalid config: names the file, the key and the reason."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        super().__init__(reason, source=source, key=key)


@dataclass(frozen=True)
class Criterion:
    """Safety target l(z): 'distance' -> gap, 'headway' -> gap - h * ego_speed."""

    kind: str = "headway"
    h: float = 0.4

    def __post_init__(self) -> None:
        if self.kind not in ("distance", "headway"):
            raise ParameterError(f"criterion.kind must be 'distance' or 'headway', got {self.kind!r}", key="criterion.kind")
        if isinstance(self.h, bool) or not isinstance(self.h, (int, float)) or not math.isfinite(self.h) or not 0 <= self.h <= 10:
            raise ParameterError(f"criterion.h must be a number >= 0 and <= 10 s, got {self.h!r}", key="criterion.h")
        h = float(self.h) if self.kind == "headway" else 0.0
        object.__setattr__(self, "h", h)

    def to_meta(self) -> dict[str, Any]:
        return {"kind": self.kind, "h": self.h}

    def target(self, gap: Any, ego_speed: Any) -> Any:
        """l(z): positive is safe."""
        return gap - self.h * ego_speed


def _check_number(block: str, key: str, value: Any, lo: float | None = None, hi: float | None = None,
                  integer: bool = False, strict_lo: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{block}.{key} must be a finite number, got {value!r}", key=f"{block}.{key}")
    if integer and int(value) != value:
        raise ParameterError(f"{block}.{key} must be an integer, got {value!r}", key=f"{block}.{key}")
    if lo is not None and (value <= lo if strict_lo else value < lo):
        raise ParameterError(f"{block}.{key} must be {'>' if strict_lo else '>='} {lo}, got {value!r}", key=f"{block}.{key}")
    if hi is not None and value > hi:
        raise ParameterError(f"{block}.{key} must be <= {hi}, got {value!r}", key=f"{block}.{key}")
    return int(value) if integer else float(value)


@dataclass(frozen=True)
class EcuSettings:
    """Real-time loop settings (see README, 'Real-time loop')."""

    cmd_rate_hz: float = 20.0          # CRUISE_CMD rate, up to 100 Hz
    status_rate_hz: float = 10.0       # ECU_STATUS rate
    radar_period_s: float = 0.05       # RADAR_LEAD nominal period (DBC GenMsgCycleTime)
    ego_period_s: float = 0.02         # EGO_SPEED nominal period
    stale_periods: float = 3.0         # an input is fresh if a valid frame arrived within this many periods
    reengage_cycles: int = 10          # consecutive command cycles of valid inputs before (re-)engaging
    max_accel: float = 2.0             # bound on the rise of SPEED_CMD (m/s^2)
    max_jerk: float = 5.0              # bound on the change of that rise (m/s^3)
    failsafe_decel: float = 2.0        # ramp-down of SPEED_CMD when disengaged (m/s^2)
    # largest accepted alive-counter jump (AUTOSAR E2E MaxDeltaCounter): 2 accepts one lost frame
    # as "OK, data lost"; 1 is the strict +1 rule. A repeat (0) is always an error.
    max_delta_counter: int = 2
    # One step of the inputs' encoding on the bus (the fs_ecu DBC: LEAD_GAP, LEAD_REL_SPEED and
    # EGO_SPEED all 0.01). The certificate's measurement error bounds (offline_reach.certify.params)
    # are these steps: a vehicle whose layouts are coarser (the RAV4's radar: 0.04 m, 0.025 m/s)
    # must say so here, or the certified guard would assume less error than its bus carries.
    gap_resolution_m: float = 0.01
    rel_speed_resolution_mps: float = 0.01
    ego_speed_resolution_mps: float = 0.01

    _limits = {
        "cmd_rate_hz": (1.0, 100.0),
        "status_rate_hz": (0.5, 100.0),
        "radar_period_s": (0.001, 10.0),
        "ego_period_s": (0.001, 10.0),
        "stale_periods": (1.0, 100.0),
        "reengage_cycles": (1, 10000),
        "max_accel": (0.01, 20.0),
        "max_jerk": (0.01, 1000.0),
        "failsafe_decel": (0.01, 20.0),
        "max_delta_counter": (1, 14),   # a 4-bit counter: a jump of 15 is a step back by one
        "gap_resolution_m": (1e-6, 10.0),
        "rel_speed_resolution_mps": (1e-6, 10.0),
        "ego_speed_resolution_mps": (1e-6, 10.0),
    }

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = self._limits[f.name]
            val = _check_number("ecu", f.name, getattr(self, f.name), lo, hi,
                                integer=f.name in ("reengage_cycles", "max_delta_counter"))
            object.__setattr__(self, f.name, val)


@dataclass(frozen=True)
class GuardSettings:
    """Runtime safety guard settings."""

    table: str | None = "default"      # 'default' (shipped table for this profile), a path, or null
    margin: float = 0.0                # NOMINAL needs V > margin (m)
    hysteresis: float = 0.5            # leave OVERRIDE, and (re-)engage, only once V > margin + hysteresis (m)
    # The fallback's own table (its worst case, compared with the FollowerStopper's outside the safe
    # set): 'default' finds the shipped table of this closed loop by its hash, a path, or null.
    fallback_table: str | None = "default"
    fallback_hold_s: float = 0.05      # longest command period the fallback is designed to brake through (s)

    def __post_init__(self) -> None:
        for key in ("table", "fallback_table"):
            val = getattr(self, key)
            if val is not None and not isinstance(val, str):
                raise ParameterError(f"guard.{key} must be a path, 'default' or null, got {val!r}", key=f"guard.{key}")
        object.__setattr__(self, "margin", _check_number("guard", "margin", self.margin, -10.0, 100.0))
        object.__setattr__(self, "hysteresis", _check_number("guard", "hysteresis", self.hysteresis, 0.0, 100.0))
        object.__setattr__(self, "fallback_hold_s",
                           _check_number("guard", "fallback_hold_s", self.fallback_hold_s, 0.0, 1.0))


# Keys that were removed, with what replaced them (an old config gets this, not "unknown key").
_REMOVED_KEYS = {
    ("guard", "fallback_decel"): "removed: the fallback now brakes at the vehicle's full braking, -vehicle.u_min "
                                 "(a comfort value made the guard brake more weakly than the FollowerStopper)",
}


@dataclass(frozen=True)
class EcuConfig:
    controller: ControllerParams = field(default_factory=lambda: controller_from_mapping({}))
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    criterion: Criterion = field(default_factory=Criterion)
    ecu: EcuSettings = field(default_factory=EcuSettings)
    guard: GuardSettings = field(default_factory=GuardSettings)
    name: str = DEFAULT_PROFILE
    source: str = "<defaults>"

    def meta_blocks(self) -> dict[str, dict[str, Any]]:
        """The four blocks that define the analysed closed loop."""
        return {
            "controller": self.controller.to_meta(),
            "vehicle": self.vehicle.to_meta(),
            "disturbance": self.disturbance.to_meta(),
            "criterion": self.criterion.to_meta(),
        }

    def params_sha256(self) -> str:
        return params_sha256(**self.meta_blocks())

    def fallback(self) -> FallbackParams:
        """The guard's fallback for this vehicle: full braking (-u_min), period-aware up to fallback_hold_s."""
        r = getattr(self.controller, "r", 30.0)
        return FallbackParams(decel=-self.vehicle.u_min, tau=self.vehicle.tau, r=r, hold_s=self.guard.fallback_hold_s)

    def check_command_period(self) -> None:
        """Refuse a command period the fallback was not designed to hold (it would brake more weakly)."""
        period = 1.0 / self.ecu.cmd_rate_hz
        if period > self.guard.fallback_hold_s + 1e-9:
            raise ConfigError(self.source, "ecu.cmd_rate_hz",
                              f"a command period of {period:g} s is longer than guard.fallback_hold_s = "
                              f"{self.guard.fallback_hold_s:g} s, the longest the fallback brakes through as "
                              "analysed; raise the rate or the hold (and rebuild the fallback table)")

    def with_controller(self, controller: ControllerParams) -> "EcuConfig":
        return replace(self, controller=controller)


def _canonical(obj: Any) -> Any:
    """Numbers as floats (so 30 and 30.0 hash alike), recursively."""
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, float)):
        return float(obj)
    return obj


def params_sha256(controller: Mapping[str, Any], vehicle: Mapping[str, Any],
                  disturbance: Mapping[str, Any], criterion: Mapping[str, Any]) -> str:
    """sha256 of the four closed-loop blocks in canonical JSON (sorted keys, no spaces)."""
    blob = json.dumps(
        _canonical({"controller": controller, "vehicle": vehicle, "disturbance": disturbance, "criterion": criterion}),
        sort_keys=True, separators=(",", ":"), allow_nan=False,
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


_BLOCKS = ("controller", "vehicle", "disturbance", "criterion", "ecu", "guard", "name", "description")


def _profile_path(name: str) -> Path:
    return Path(str(resources.files("fs_ecu") / "profiles" / f"{name}.yaml"))


def list_profiles() -> list[str]:
    folder = Path(str(resources.files("fs_ecu") / "profiles"))
    return sorted(p.stem for p in folder.glob("*.yaml"))


# The closed-loop blocks define what a safety table certifies (they are hashed into its
# params_sha256), so a config file must spell out every key of them: a key deleted by
# mistake must not silently become a default. The run-time blocks (ecu, guard) may be
# partial; their defaults are documented above and in the paper profile.
_REQUIRED = {
    "controller": ("name", "omega", "alpha", "h", "r"),
    "fallback_brake": ("name", "decel", "tau", "r", "hold_s"),
    "vehicle": ("model", "tau", "u_min", "u_max"),
    "disturbance": ("d_min", "d_max"),
    "criterion": ("kind", "h"),
}


def _build_block(source: str, key: str, builder: Any, block: Any, required: bool = False) -> Any:
    if block is None:
        if required:
            raise ConfigError(source, key, "missing block (closed-loop blocks must be given in full)")
        block = {}
    if not isinstance(block, Mapping):
        raise ConfigError(source, key, f"must be a mapping, got {type(block).__name__}")
    if required:
        kind = "fallback_brake" if key == "controller" and block.get("name") == "fallback_brake" else key
        missing = [k for k in _REQUIRED[kind] if k not in block]
        if missing:
            raise ConfigError(source, f"{key}.{missing[0]}",
                              f"missing key(s) {missing} (closed-loop blocks must be given in full: "
                              "they define what a safety table certifies)")
    try:
        return builder(block)
    except ParameterError as exc:
        # the error carries its key, relative to the block where the block's builder did not know it
        where = exc.key or key
        if where != key and not where.startswith(key + "."):
            where = f"{key}.{where}"
        raise ConfigError(source, where, exc.reason) from None
    except TypeError as exc:
        raise ConfigError(source, key, f"unknown or invalid key: {exc}") from None


def _dataclass_builder(cls: Any, block_name: str) -> Any:
    def build(block: Mapping[str, Any]) -> Any:
        names = {f.name for f in fields(cls)}
        extra = set(block) - names
        if extra:
            raise ParameterError(f"{block_name}: unknown key(s) {sorted(extra)}; known: {sorted(names)}", key=f"{block_name}")
        return cls(**dict(block))
    return build


def config_from_mapping(data: Any, source: str = "<mapping>") -> EcuConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(source, "<root>", f"a config must be a YAML mapping, got {type(data).__name__}")
    extra = set(data) - set(_BLOCKS)
    if extra:
        raise ConfigError(source, sorted(extra)[0], f"unknown top-level key; known: {list(_BLOCKS)}")
    for (block, key), why in _REMOVED_KEYS.items():
        if isinstance(data.get(block), Mapping) and key in data[block]:
            raise ConfigError(source, f"{block}.{key}", why)
    controller = _build_block(source, "controller", controller_from_mapping, data.get("controller"), required=True)
    vehicle = _build_block(source, "vehicle", VehicleParams.from_mapping, data.get("vehicle"), required=True)
    disturbance = _build_block(source, "disturbance", DisturbanceParams.from_mapping, data.get("disturbance"), required=True)
    criterion = _build_block(source, "criterion", _dataclass_builder(Criterion, "criterion"), data.get("criterion"),
                             required=True)
    ecu = _build_block(source, "ecu", _dataclass_builder(EcuSettings, "ecu"), data.get("ecu"))
    guard = _build_block(source, "guard", _dataclass_builder(GuardSettings, "guard"), data.get("guard"))
    name = data.get("name", Path(source).stem if source.endswith((".yaml", ".yml")) else DEFAULT_PROFILE)
    if not isinstance(name, str):
        raise ConfigError(source, "name", f"must be a string, got {name!r}")
    config = EcuConfig(controller, vehicle, disturbance, criterion, ecu, guard, name=name, source=source)
    config.check_command_period()
    return config


def load_config(spec: str | Path | None = None) -> EcuConfig:
    """Load a profile by name ('paper', ...) or a YAML file by path. None -> the default profile."""
    spec = DEFAULT_PROFILE if spec is None else spec
    path = Path(spec)
    if not path.suffix and not path.exists():
        path = _profile_path(str(spec))
        if not path.exists():
            raise ConfigError(str(spec), "<profile>", f"no such profile; shipped profiles: {list_profiles()}")
    return config_from_mapping(read_yaml(path), str(path))


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; unreadable files and bad YAML become a ConfigError naming the file."""
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(source, "<file>", f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(source, "<file>", f"not UTF-8 text: byte {exc.start}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(source, "<yaml>", f"not valid YAML: {exc}") from None
