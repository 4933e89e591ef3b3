"""`fs-reach sweep` specs: a base reach config, a grid and horizon, parameter axes -> design points.

YAML::

    name: headway
    base: paper                    # a shipped reach config name, or a YAML path (relative to the spec)
    grid: {gap: [0, 160, 41], rel_speed: [-20, 15, 29], ego_speed: [0, 35, 29]}   # optional
    horizon_s: 10.0                # optional (default: the base config's)
    build: {verify_samples: 20000, samples_per_round: 10000, certify: true}     # optional
    hil: {max_drive_s: null}       # optional: replay only the first max_drive_s of each drive
    axes:                          # BLOCK.KEY[.INDEX]: a list, or {start, stop, num}
      controller.h.0: [0.2, 0.4, 0.6, 0.8, 1.0]
      controller.h.1: {offset_from: controller.h.0, values: [0.4, 0.8, 1.2]}   # h2 = h1 + value
      disturbance.d_min: {start: -4.5, stop: -2.5, num: 3}

BLOCK is one of controller, vehicle, disturbance, criterion (the closed-loop
blocks hashed into a table's params_sha256). `offset_from: KEY` makes an
axis relative to an earlier one (so h3 - h2 can be swept while keeping h
non-decreasing). The points are the Cartesian product of the axes; a point is
named by the params hash of its closed loop, the name tables already carry.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fs_ecu.model.config import ConfigError, Criterion, EcuConfig, params_sha256, read_yaml
from fs_ecu.model.controller import ParameterError, controller_from_mapping
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams

from offline_reach.tables.config import GridSpec, ReachConfig, load_reach_config

__all__ = ["Axis", "SweepSpec", "Point", "load_sweep_spec", "sweep_spec_from_mapping", "point_config", "BLOCKS"]

BLOCKS = ("controller", "vehicle", "disturbance", "criterion")
_KEYS = ("name", "description", "base", "grid", "horizon_s", "build", "hil", "axes")
_BUILD_KEYS = {"verify_samples": 100_000, "samples_per_round": 30_000, "rounds": 1, "certify": True}
_HIL_KEYS = {"max_drive_s": None}


@dataclass(frozen=True)
class Axis:
    key: str                        # BLOCK.KEY or BLOCK.KEY.INDEX
    values: tuple[float | str, ...]
    offset_from: str | None = None  # the value is added to this (earlier) axis' value

    @property
    def label(self) -> str:
        return f"{self.key}-{self.offset_from}" if self.offset_from else self.key


@dataclass(frozen=True)
class Point:
    """One design: the closed-loop blocks (as meta mappings) and the axis values that made them."""

    blocks: dict[str, dict[str, Any]]
    values: dict[str, Any]          # axis label -> swept value
    params: dict[str, Any]          # axis key -> resulting absolute value

    @property
    def key(self) -> str:
        """The params hash (sha256 of the four blocks, as in table meta), shortened to 16 hex digits."""
        b = self.blocks
        return params_sha256(b["controller"], b["vehicle"], b["disturbance"], b["criterion"])[:16]


@dataclass(frozen=True)
class SweepSpec:
    name: str
    source: str
    base: ReachConfig
    axes: tuple[Axis, ...]
    build: dict[str, Any] = field(default_factory=lambda: dict(_BUILD_KEYS))
    hil: dict[str, Any] = field(default_factory=lambda: dict(_HIL_KEYS))

    def settings_meta(self) -> dict[str, Any]:
        """What a finished point must have been computed with to be reused (grid, horizon, sample counts,
        the certificate's method). A record without the method (made before points were certified, or
        by another certify) does not match, so the point is computed again: its replay ran without the
        certified guard, and its figures would be missing from the summary."""
        from offline_reach.certify.core import METHOD
        return {"grid": self.base.grid.to_meta(), "horizon_s": self.base.horizon_s,
                "base": self.base.name, "build": dict(self.build), "hil": dict(self.hil),
                "certify": METHOD if self.build.get("certify", True) else None}

    def points(self) -> list[Point]:
        base = _blocks(self.base.ecu)
        out = []
        for combo in itertools.product(*(a.values for a in self.axes)):
            blocks = {k: _deep_copy(v) for k, v in base.items()}
            params: dict[str, Any] = {}
            for axis, val in zip(self.axes, combo):
                # offsets are rounded to 1e-12: 0.4 + 0.8 must be the paper's 1.2 (and hash like it)
                absolute = val if axis.offset_from is None else round(params[axis.offset_from] + val, 12)
                params[axis.key] = absolute
                _set(blocks, axis.key, absolute)
            out.append(Point(blocks, {a.label: v for a, v in zip(self.axes, combo)}, params))
        return out


def _deep_copy(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _deep_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_deep_copy(x) for x in v]
    return v


def _blocks(ecu: EcuConfig) -> dict[str, dict[str, Any]]:
    return {"controller": ecu.controller.to_meta(), "vehicle": ecu.vehicle.to_meta(),
            "disturbance": ecu.disturbance.to_meta(), "criterion": ecu.criterion.to_meta()}


def _set(blocks: dict[str, dict[str, Any]], key: str, value: Any) -> None:
    block, name, *index = key.split(".")
    if index:
        seq = list(blocks[block][name])
        seq[int(index[0])] = value
        blocks[block][name] = seq
    else:
        blocks[block][name] = value


def point_config(spec: SweepSpec, point: Point) -> ReachConfig:
    """The reach config of a design point (raises ParameterError for an invalid design, e.g. h decreasing)."""
    b = point.blocks
    crit = b["criterion"]
    ecu = replace(spec.base.ecu, controller=controller_from_mapping(b["controller"], "controller"),
                  vehicle=VehicleParams.from_mapping(b["vehicle"]),
                  disturbance=DisturbanceParams.from_mapping(b["disturbance"]),
                  criterion=Criterion(kind=crit["kind"], h=crit["h"]))
    return spec.base.replace(ecu=ecu, name=f"{spec.name}-{point.key}")


def _axis(source: str, key: Any, raw: Any, base: dict[str, dict[str, Any]], earlier: list[str]) -> Axis:
    where = f"axes.{key}"
    if not isinstance(key, str) or key.split(".")[0] not in BLOCKS or len(key.split(".")) not in (2, 3):
        raise ConfigError(source, where, f"must be BLOCK.KEY[.INDEX] with BLOCK in {BLOCKS}")
    block, name, *index = key.split(".")
    if name not in base[block]:
        raise ConfigError(source, where, f"{block} has no key {name!r} (keys: {sorted(base[block])})")
    if index and not (index[0].isdigit() and isinstance(base[block][name], list)
                      and int(index[0]) < len(base[block][name])):
        raise ConfigError(source, where, f"index {index[0]} does not fit {block}.{name} = {base[block][name]!r}")
    offset = None
    if isinstance(raw, Mapping):
        extra = set(raw) - {"start", "stop", "num", "values", "offset_from"}
        if extra:
            raise ConfigError(source, where, f"unknown key(s) {sorted(extra)}")
        offset = raw.get("offset_from")
        if offset is not None and offset not in earlier:
            raise ConfigError(source, f"{where}.offset_from", f"must name an earlier axis, got {offset!r}")
        if "values" in raw:
            raw = raw["values"]
        else:
            try:
                start, stop, num = float(raw["start"]), float(raw["stop"]), int(raw["num"])
            except (KeyError, TypeError, ValueError):
                raise ConfigError(source, where, "a range needs numbers start, stop and an integer num") from None
            if num < 1 or not (math.isfinite(start) and math.isfinite(stop)):
                raise ConfigError(source, where, f"need finite start/stop and num >= 1, got {raw!r}")
            raw = [round(float(x), 12) for x in np.linspace(start, stop, num)]
    if not isinstance(raw, list) or not raw:
        raise ConfigError(source, where, "must be a non-empty list or a {start, stop, num} range")
    if len(set(map(repr, raw))) != len(raw):
        raise ConfigError(source, where, f"repeated values in {raw!r}")
    return Axis(key, tuple(raw), offset)


def sweep_spec_from_mapping(data: Any, source: str = "<mapping>", base_dir: Path | None = None) -> SweepSpec:
    if not isinstance(data, Mapping):
        raise ConfigError(source, "", "a sweep spec must be a mapping")
    extra = set(data) - set(_KEYS)
    if extra:
        raise ConfigError(source, "", f"unknown key(s) {sorted(extra)}")
    base_name = data.get("base", "paper")
    path = Path(str(base_name))
    if base_dir is not None and path.suffix in (".yaml", ".yml") and not path.is_absolute():
        base_name = str(base_dir / path)
    try:
        base = load_reach_config(base_name)
    except (ConfigError, ParameterError) as exc:
        raise ConfigError(source, "base", f"cannot load reach config {base_name!r}: {exc}") from None
    if base.system != "closed_loop":
        raise ConfigError(source, "base", f"must be a closed_loop reach config, got {base.system!r}")
    changes: dict[str, Any] = {}
    if "grid" in data:
        g = data["grid"]
        try:
            spec_axes = [g[a] for a in ("gap", "rel_speed", "ego_speed")]
            (g_lo, g_hi, g_n), (r_lo, r_hi, r_n), (e_lo, e_hi, e_n) = (a[:3] for a in spec_axes)
            changes["grid"] = GridSpec((float(g_lo), float(r_lo), float(e_lo)), (float(g_hi), float(r_hi), float(e_hi)),
                                       (int(g_n), int(r_n), int(e_n)))
        except (KeyError, TypeError, ValueError, IndexError):
            raise ConfigError(source, "grid", "needs gap, rel_speed, ego_speed as [lo, hi, n]") from None
    if "horizon_s" in data:
        h = data["horizon_s"]
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h > 0):
            raise ConfigError(source, "horizon_s", f"must be a number > 0, got {h!r}")
        changes["horizon_s"] = float(h)
    if changes:
        base = base.replace(**changes)
    build = _options(source, "build", data.get("build"), _BUILD_KEYS)
    if not isinstance(build["certify"], bool):
        raise ConfigError(source, "build.certify", f"must be true or false, got {build['certify']!r}")
    hil = _options(source, "hil", data.get("hil"), _HIL_KEYS)
    raw_axes = data.get("axes")
    if not isinstance(raw_axes, Mapping) or not raw_axes:
        raise ConfigError(source, "axes", "must map at least one BLOCK.KEY to its values")
    blocks = _blocks(base.ecu)
    axes: list[Axis] = []
    for key, raw in raw_axes.items():
        axes.append(_axis(source, key, raw, blocks, [a.key for a in axes]))
    name = data.get("name", Path(source).stem)
    return SweepSpec(str(name), source, base, tuple(axes), build, hil)


def _options(source: str, where: str, block: Any, defaults: dict[str, Any]) -> dict[str, Any]:
    if block is None:
        return dict(defaults)
    if not isinstance(block, Mapping) or set(block) - set(defaults):
        raise ConfigError(source, where, f"must be a mapping with keys among {sorted(defaults)}")
    out = dict(defaults)
    out.update(block)
    return out


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """A sweep spec by path, or a shipped one by name (offline_reach/sweep/specs/NAME.yaml)."""
    p = Path(path)
    if not p.is_file() and p.suffix == "":
        from importlib import resources
        p = Path(str(resources.files("offline_reach.sweep") / "specs" / f"{path}.yaml"))
    data = read_yaml(p)
    return sweep_spec_from_mapping(data, str(p), p.parent)
