"""Safety lookup tables: the `.npz` format shared by the solver and the guard.

A table file holds

* ``gap``, ``rel_speed``, ``ego_speed``: 1-D strictly increasing float axes;
* ``ego_accel`` (4-D tables only): the ego's actual acceleration, the state of
  a lagging actuator; such a table's meta records that actuator (``actuator``:
  ``tau_lo``, ``tau_hi``, ``dead_time_max``), and a table without the axis is
  for the model without an actuator;
* ``value``: float32, shape (len(gap), len(rel_speed), len(ego_speed)[, len(ego_accel)]),
  V > 0 safe, V <= 0 unsafe, in metres of margin;
* ``meta``: a JSON string with ``controller``, ``vehicle``, ``disturbance``,
  ``criterion`` (the closed loop), ``horizon_s``, ``scheme``,
  ``solver_version``, ``created`` and ``params_sha256`` (the hash of the four
  closed-loop blocks, see :func:`fs_ecu.model.config.params_sha256`), and
  optionally ``actuator`` (``tau_lo``, ``tau_hi``, ``dead_time_max``): the
  actuator interval the table holds for. Without it the table is for the model
  without an actuator (tau_a = theta = 0); a table is refused for a profile
  whose ``vehicle.actuator`` interval it does not cover.

Loading validates all of it and refuses, with :class:`TableError`, a file that
is missing, truncated, corrupt, inconsistent or whose hash does not match its
own blocks. Writes are atomic (temp file + rename): an interrupted write
leaves the old table or none, never half of one.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from fs_ecu.model.errors import FsEcuError

from fs_ecu.model.actuator import INSTANT, ActuatorParams
from fs_ecu.model.atomic import atomic_output
from fs_ecu.model.certificate import Certificate, CertificateError
from fs_ecu.model.lag_certificate import LagCertificate, is_lag_record
from fs_ecu.model.config import EcuConfig, params_sha256

__all__ = ["TableError", "SafetyTable", "REQUIRED_META", "default_table_path", "find_shipped_table", "resolve_table",
           "AXES", "ACCEL_AXIS", "EDGE_AXES", "trilinear", "multilinear", "blend_corners", "blend_corners4"]

AXES = ("gap", "rel_speed", "ego_speed")
#: the fourth axis of a table built with the actuator lag as a state (m/s^2)
ACCEL_AXIS = "ego_accel"
ACTUATOR_KEYS = ("tau_lo", "tau_hi", "dead_time_max")
#: The far edges beyond which a table may be clamped (meta['edges'][axis]['clamp']): a farther lead
#: and a lead pulling away faster. The near edges are never clamped: V falls towards them.
EDGE_AXES = ("gap", "rel_speed")
REQUIRED_META = (
    "controller", "vehicle", "disturbance", "criterion",
    "horizon_s", "scheme", "solver_version", "created", "params_sha256",
)


class TableError(FsEcuError, ValueError):
    """A table that cannot be used: the message names the file and the reason."""

    def __init__(self, source: str, reason: str) -> None:
        super().__init__(reason, source=source)


def multilinear(axes: Sequence[np.ndarray], values: np.ndarray, *points: Any) -> np.ndarray:
    """Multilinear interpolation of a grid array (one point coordinate per axis); NaN off the grid.

    The one interpolation rule of the project (trilinear on 3-D tables, quadrilinear on 4-D):
    the guard, the verifier and the C export agree with it.
    """
    if len(points) != len(axes) or values.ndim != len(axes):
        raise ValueError(f"{values.ndim}-D values on {len(axes)} axes need {len(axes)} coordinates, got {len(points)}")
    pts = np.broadcast_arrays(*(np.asarray(x, float) for x in points))
    shape = pts[0].shape
    idx, frac, inside = [], [], np.ones(shape, bool)
    for axis, x in zip(axes, pts):
        inside &= (x >= axis[0]) & (x <= axis[-1])
        i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
        t = (x - axis[i]) / (axis[i + 1] - axis[i])
        idx.append(i)
        frac.append(np.clip(t, 0.0, 1.0))
    out = np.zeros(shape, float)
    # corners in the order of the nested loops di, dj, dk(, dl): the sum is the trilinear one's on 3-D
    for corner in np.ndindex(*(2,) * len(axes)):
        w = np.ones(shape, float)
        for t, bit in zip(frac, corner):
            w = w * (t if bit else 1.0 - t)
        out += w * values[tuple(i + bit for i, bit in zip(idx, corner))]
    out[~inside] = np.nan
    return out


def trilinear(axes: Sequence[np.ndarray], values: np.ndarray, gap: Any, rel_speed: Any, ego_speed: Any) -> np.ndarray:
    """Trilinear interpolation of a (gap, rel_speed, ego_speed) grid array; NaN off the grid (see multilinear)."""
    return multilinear(axes, values, gap, rel_speed, ego_speed)


def blend_corners(flat: Sequence[float], base: int, s0: int, s1: int, tx: float, ty: float, tz: float) -> float:
    """Scalar trilinear blend of the 8 corners of the cell at flat index `base` (C order, strides s0, s1)."""
    c000 = flat[base]; c001 = flat[base + 1]  # noqa: E702
    c010 = flat[base + s1]; c011 = flat[base + s1 + 1]  # noqa: E702
    c100 = flat[base + s0]; c101 = flat[base + s0 + 1]  # noqa: E702
    c110 = flat[base + s0 + s1]; c111 = flat[base + s0 + s1 + 1]  # noqa: E702
    c00 = c000 + (c001 - c000) * tz
    c01 = c010 + (c011 - c010) * tz
    c10 = c100 + (c101 - c100) * tz
    c11 = c110 + (c111 - c110) * tz
    c0 = c00 + (c01 - c00) * ty
    c1 = c10 + (c11 - c10) * ty
    return c0 + (c1 - c0) * tx


def blend_corners4(flat: Sequence[float] | np.ndarray, base: int, s0: int, s1: int, s2: int,
                   tx: float, ty: float, tz: float, tw: float) -> float:
    """Scalar quadrilinear blend of the 16 corners of a 4-D cell (C order, strides s0, s1, s2, 1)."""
    c0 = _blend3(flat, base, s0, s1, s2, tx, ty, tz)
    c1 = _blend3(flat, base + 1, s0, s1, s2, tx, ty, tz)
    return c0 + (c1 - c0) * tw


def _blend3(flat: Sequence[float] | np.ndarray, base: int, s0: int, s1: int, s2: int, tx: float, ty: float, tz: float) -> float:
    c00 = flat[base] + (flat[base + s2] - flat[base]) * tz
    c01 = flat[base + s1] + (flat[base + s1 + s2] - flat[base + s1]) * tz
    c10 = flat[base + s0] + (flat[base + s0 + s2] - flat[base + s0]) * tz
    c11 = flat[base + s0 + s1] + (flat[base + s0 + s1 + s2] - flat[base + s0 + s1]) * tz
    c0 = c00 + (c01 - c00) * ty
    c1 = c10 + (c11 - c10) * ty
    return c0 + (c1 - c0) * tx


def default_table_path(name: str) -> Path:
    """Path of a table shipped with the package (may not exist)."""
    return Path(str(resources.files("fs_ecu") / "tables" / f"{name}.npz"))


_SHIPPED_BY_HASH: dict[str, list[tuple[Path, ActuatorParams]]] | None = None


def table_actuator(meta: Mapping[str, Any], source: str = "<meta>") -> ActuatorParams:
    """The actuator interval a table's meta records (:data:`INSTANT` without the record)."""
    block = meta.get("actuator")
    if block is None:
        return INSTANT
    try:
        return ActuatorParams.from_mapping(block, where="meta.actuator")
    except ValueError as exc:
        raise TableError(source, str(exc)) from None


def find_shipped_table(params_sha256: str, actuator: ActuatorParams = INSTANT) -> Path | None:
    """The shipped table that certifies the closed loop with this hash for `actuator`, if any:
    the first (by file name) whose recorded actuator interval covers it.

    Only each file's small ``meta`` member is read (npz members load lazily),
    once per process; a file that cannot be read is skipped here and refused
    with its reason when it is loaded by name.
    """
    global _SHIPPED_BY_HASH
    if _SHIPPED_BY_HASH is None:
        found: dict[str, list[tuple[Path, ActuatorParams]]] = {}
        for path in sorted(default_table_path("x").parent.glob("*.npz")):
            try:
                with np.load(path, allow_pickle=False) as npz:
                    meta = json.loads(str(npz["meta"].item()))
                sha, act = str(meta["params_sha256"]), table_actuator(meta, str(path))
            except Exception:
                continue
            found.setdefault(sha, []).append((path, act))
        _SHIPPED_BY_HASH = found
    for path, act in _SHIPPED_BY_HASH.get(params_sha256, ()):
        if act.covers(actuator):
            return path
    return None


def resolve_table(spec: str | Path) -> Path:
    """A table path, or the name of a shipped table ('paper', 'original_distance', ...)."""
    path = Path(spec)
    if not path.exists() and not path.suffix:
        shipped = default_table_path(str(spec))
        if shipped.exists():
            return shipped
    return path


@dataclass
class SafetyTable:
    gap: np.ndarray
    rel_speed: np.ndarray
    ego_speed: np.ndarray
    value: np.ndarray
    meta: dict[str, Any]
    source: str = "<memory>"
    ego_accel: np.ndarray | None = None   # the fourth axis (m/s^2) of a table for a lagging actuator
    _fast: tuple = field(default=(), init=False, repr=False)
    _cert: tuple = field(default=(), init=False, repr=False, compare=False)   # (stored blob, decoded)

    def __post_init__(self) -> None:
        self._validate()
        self._validate_dimension()
        # Plain-Python copies for the scalar lookup in the real-time loop.
        axes = self.axes
        self._fast = (
            tuple((float(a[0]), float(a[-1]), len(a), tuple(float(x) for x in a)) for a in axes),
            self.value.astype(np.float64).ravel().tolist(),
            *(int(np.prod(self.value.shape[d + 1:])) for d in range(len(axes) - 1)),
        )

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        """(gap, rel_speed, ego_speed) or, on a 4-D table, (gap, rel_speed, ego_speed, ego_accel)."""
        base = (self.gap, self.rel_speed, self.ego_speed)
        return base if self.ego_accel is None else (*base, self.ego_accel)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return AXES if self.ego_accel is None else (*AXES, ACCEL_AXIS)

    @property
    def ndim(self) -> int:
        """3, or 4 with the actuator's ego_accel axis."""
        return 3 if self.ego_accel is None else 4

    # ----------------------------------------------------------- validation
    def _validate(self) -> None:
        src = self.source
        for name in self.axis_names:
            axis = np.asarray(getattr(self, name))
            if axis.ndim != 1 or axis.size < 2:
                raise TableError(src, f"axis {name!r} must be 1-D with >= 2 points, got shape {axis.shape}")
            # real numbers only: numpy orders complex values (so they pass the test below), and the
            # float64 conversion would then drop their imaginary parts into an axis that is not increasing
            if axis.dtype.kind not in "iuf":
                raise TableError(src, f"axis {name!r} must hold real numbers, got dtype {axis.dtype}")
            if not np.all(np.isfinite(axis)):
                raise TableError(src, f"axis {name!r} has non-finite values")
            if not np.all(np.diff(axis) > 0):
                raise TableError(src, f"axis {name!r} is not strictly increasing")
            setattr(self, name, axis.astype(np.float64))
        shape = tuple(getattr(self, name).size for name in self.axis_names)
        value = np.asarray(self.value)
        if value.dtype != np.float32:
            raise TableError(src, f"value must be float32, got {value.dtype}")
        if value.shape != shape:
            raise TableError(src, f"value shape {value.shape} does not match the axes {shape}")
        if not np.all(np.isfinite(value)):
            raise TableError(src, "value has non-finite entries")
        self.value = value
        if not isinstance(self.meta, Mapping):
            raise TableError(src, "meta must be a JSON object")
        missing = [k for k in REQUIRED_META if k not in self.meta]
        if missing:
            raise TableError(src, f"meta lacks {missing}")
        for block in ("controller", "vehicle", "disturbance", "criterion"):
            if not isinstance(self.meta[block], Mapping):
                raise TableError(src, f"meta.{block} must be an object")
        expected = params_sha256(self.meta["controller"], self.meta["vehicle"],
                                 self.meta["disturbance"], self.meta["criterion"])
        if self.meta["params_sha256"] != expected:
            raise TableError(src, "meta.params_sha256 does not match its own controller/vehicle/"
                                  "disturbance/criterion blocks (edited or corrupt meta)")
        table_actuator(self.meta, src)

    @property
    def actuator(self) -> ActuatorParams:
        """The actuator interval this table holds for (:data:`INSTANT`: a table without the record)."""
        return table_actuator(self.meta, self.source)

    def _validate_dimension(self) -> None:
        """A 4-D table records the actuator its accel axis models; a 3-D one records none that lags."""
        block = self.meta.get("actuator")
        if self.ego_accel is None:
            if isinstance(block, Mapping) and any(float(block.get(k, 0.0)) > 0.0 for k in ("tau_hi", "dead_time_max")):
                raise TableError(self.source, f"meta.actuator records a lagging actuator ({dict(block)}) "
                                              f"but the table has no {ACCEL_AXIS} axis")
            return
        if not isinstance(block, Mapping) or any(k not in block for k in ACTUATOR_KEYS):
            raise TableError(self.source, f"a table with the {ACCEL_AXIS} axis needs meta.actuator "
                                          f"with {list(ACTUATOR_KEYS)}, got {block!r}")

    @property
    def edge_clamps(self) -> tuple[bool, bool]:
        """(gap, rel_speed): whether V beyond that axis's far edge may be read at the edge.

        Set by the build (offline_reach.tables.edges) only after V was checked non-decreasing towards
        the edge on the whole safe part of the edge face and states beyond it were simulated.
        """
        edges = self.meta.get("edges")
        if not isinstance(edges, Mapping):
            return (False, False)
        return tuple(bool(isinstance(edges.get(a), Mapping) and edges[a].get("clamp") is True)  # type: ignore[return-value]  # tuple() over the 2 EDGE_AXES; mypy sees tuple[bool, ...]
                     for a in EDGE_AXES)

    def clamp_query(self, gap: Any, rel_speed: Any) -> tuple[Any, Any]:
        """Move states beyond a clamped far edge onto it (arrays or floats); others unchanged."""
        cg, cr = self.edge_clamps
        if cg:
            gap = np.minimum(gap, self.gap[-1]) if isinstance(gap, np.ndarray) else min(gap, float(self.gap[-1]))
        if cr:
            rel_speed = (np.minimum(rel_speed, self.rel_speed[-1]) if isinstance(rel_speed, np.ndarray)
                         else min(rel_speed, float(self.rel_speed[-1])))
        return gap, rel_speed

    def certificate(self) -> Certificate | LagCertificate | None:
        """The certified invariant set stored by ``fs-reach certify --write`` (None without one).

        Refused (TableError) when it is bound to another closed loop or grid: a certificate, like
        the table, holds for one loop only.
        """
        # Decoded once per stored certificate (~50 ms: the mask and its prefix sums); the guard, the
        # HIL's notes and the run's start-up each ask. A certificate put in meta later is another blob.
        blob = self.meta.get("certificate")
        if self._cert and self._cert[0] is blob:
            return self._cert[1]
        try:
            cert: Certificate | LagCertificate | None
            if isinstance(blob, Mapping) and is_lag_record(blob):
                if self.ndim != 4:
                    raise CertificateError("a certificate behind the actuator on a table without the accel axis")
                cert = LagCertificate.from_record(blob, self.meta)
            else:
                cert = Certificate.from_table_meta(self.meta)
        except (CertificateError, KeyError, TypeError, ValueError) as exc:
            raise TableError(self.source, f"unusable certificate: {exc}") from None
        self._cert = (blob, cert)
        return cert

    @property
    def params_sha256(self) -> str:
        return str(self.meta["params_sha256"])

    @property
    def table_id(self) -> int:
        """16-bit identifier published in ECU_STATUS.TABLE_ID."""
        return int(self.params_sha256[:4], 16)

    def check_matches(self, config: EcuConfig, controller: Any = None) -> None:
        """Refuse a table built for another closed loop than `config` (optionally another controller)."""
        cfg = config if controller is None else config.with_controller(controller)
        expected = cfg.params_sha256()
        if expected != self.params_sha256:
            mine, theirs = cfg.meta_blocks(), {k: self.meta[k] for k in ("controller", "vehicle", "disturbance", "criterion")}
            diff = [k for k in mine if json.dumps(mine[k], sort_keys=True) != json.dumps(theirs[k], sort_keys=True)]
            raise TableError(
                self.source,
                f"params_sha256 {self.params_sha256[:12]}... does not match the running configuration "
                f"{cfg.name!r} ({expected[:12]}...); differing blocks: {diff}",
            )
        mine_act, table_act = cfg.vehicle.actuator_interval, self.actuator
        if not table_act.covers(mine_act):
            raise TableError(
                self.source,
                f"its actuator interval ({table_act.describe()}) does not cover vehicle.actuator of the "
                f"running configuration {cfg.name!r} ({mine_act.describe()})",
            )

    # ------------------------------------------------------------------ I/O
    @classmethod
    def load(cls, path: str | Path) -> "SafetyTable":
        src = str(path)
        if not Path(path).is_file():
            raise TableError(src, "no such table file")
        with open(path, "rb") as fh:
            head = fh.read(4)
        if head != b"PK\x03\x04":  # every .npz is a zip archive
            raise TableError(src, f"not a safety table: expected a .npz (zip) file written by fs-reach build, "
                                  f"found {_describe(head, path)}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                missing = [k for k in (*AXES, "value", "meta") if k not in npz.files]
                if missing:
                    raise TableError(src, f"missing arrays {missing}")
                members = {k: npz[k] for k in (*AXES, "value", "meta")}
                odd = [k for k, v in members.items() if not isinstance(v, np.ndarray)]   # numpy hands back the
                if odd:                                                                  # bytes of a non-.npy member
                    raise TableError(src, f"members {odd} are not .npy arrays")
                arrays = {k: np.array(members[k]) for k in (*AXES, "value")}
                accel = np.array(npz[ACCEL_AXIS]) if ACCEL_AXIS in npz.files else None
                meta_raw = members["meta"]
        except TableError:
            raise
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
            raise TableError(src, f"not a readable .npz table (truncated or corrupt?): {exc}") from None
        except Exception as exc:  # zlib.error and friends from a flipped bit
            raise TableError(src, f"corrupt table: {type(exc).__name__}: {exc}") from None
        try:
            meta = json.loads(str(meta_raw.item() if meta_raw.ndim == 0 else meta_raw))
        except (ValueError, TypeError, SystemError) as exc:   # SystemError: code points numpy let past 0x10FFFF
            raise TableError(src, f"meta is not valid JSON: {exc}") from None
        return cls(arrays["gap"], arrays["rel_speed"], arrays["ego_speed"], arrays["value"], meta, source=src,
                   ego_accel=accel)

    def save(self, path: str | Path) -> Path:
        """Write atomically (temp file in the same folder, then rename)."""
        path = Path(path)
        with atomic_output(path) as fh:
            accel = {} if self.ego_accel is None else {ACCEL_AXIS: self.ego_accel}
            np.savez_compressed(
                fh, gap=self.gap, rel_speed=self.rel_speed, ego_speed=self.ego_speed, **accel,  # type: ignore[arg-type]  # savez's stub types **kwds as ArrayLike; the optional axis dict widens it
                value=self.value.astype(np.float32), meta=np.array(json.dumps(self.meta, sort_keys=True)),
            )
        return path

    # --------------------------------------------------------------- lookup
    def interpolate(self, gap: Any, rel_speed: Any, ego_speed: Any, ego_accel: Any = None, *,
                    clamp_edges: bool = False) -> np.ndarray:
        """Multilinear V at arbitrary states (arrays); NaN outside the grid.

        `ego_accel`: the actual acceleration, needed by a 4-D table and refused by a 3-D one.
        `clamp_edges`: read states beyond a clamped far edge at the edge (the guard's rule).
        """
        if clamp_edges:
            gap, rel_speed = self.clamp_query(np.asarray(gap, float), np.asarray(rel_speed, float))
        return multilinear(self.axes, self.value, gap, rel_speed, ego_speed, *self._accel_point(ego_accel))

    def _accel_point(self, ego_accel: Any) -> tuple[Any, ...]:
        if (ego_accel is None) != (self.ego_accel is None):
            raise ValueError(f"{self.source}: a {self.ndim}-D table is read at (gap, rel_speed, ego_speed"
                             f"{', ego_accel' if self.ndim == 4 else ''}), got "
                             f"{'no' if ego_accel is None else 'an'} ego_accel")
        return () if ego_accel is None else (ego_accel,)

    def value_at(self, gap: float, rel_speed: float, ego_speed: float, ego_accel: float | None = None) -> float:
        """Scalar multilinear V (the guard's per-cycle lookup); NaN outside the grid.

        A bisection per axis and 8 (3-D) or 16 (4-D) corners: O(log n) per axis, no numpy.
        """
        axes, flat, *strides = self._fast
        point = (gap, rel_speed, ego_speed, *self._accel_point(ego_accel))
        idx = []
        fr = []
        for (lo, hi, n, pts), x in zip(axes, point):
            if not (lo <= x <= hi):  # also False for NaN
                return math.nan
            # bisect on the tuple: O(log n) without numpy's per-call overhead
            a, b = 0, n - 1
            while b - a > 1:
                m = (a + b) >> 1
                if pts[m] <= x:
                    a = m
                else:
                    b = m
            idx.append(a)
            fr.append((x - pts[a]) / (pts[a + 1] - pts[a]))
        if len(idx) == 3:
            i, j, k = idx
            s0, s1 = strides
            return blend_corners(flat, i * s0 + j * s1 + k, s0, s1, fr[0], fr[1], fr[2])
        i, j, k, m = idx
        s0, s1, s2 = strides
        return blend_corners4(flat, i * s0 + j * s1 + k * s2 + m, s0, s1, s2, fr[0], fr[1], fr[2], fr[3])

    @classmethod
    def from_config(cls, config: EcuConfig, gap: np.ndarray, rel_speed: np.ndarray, ego_speed: np.ndarray,
                    value: np.ndarray, *, horizon_s: float, scheme: str, solver_version: str,
                    created: str, controller: Any = None, extra: Mapping[str, Any] | None = None,
                    ego_accel: np.ndarray | None = None, actuator: Mapping[str, float] | None = None,
                    ) -> "SafetyTable":
        """Assemble a table (with its meta and hash) for `config` (optionally another controller).

        A 4-D table gives its `ego_accel` axis and the `actuator` interval it holds for
        (tau_lo, tau_hi, dead_time_max, recorded as meta.actuator).
        """
        cfg = config if controller is None else config.with_controller(controller)
        meta: dict[str, Any] = dict(cfg.meta_blocks())
        meta.update(horizon_s=float(horizon_s), scheme=scheme, solver_version=solver_version,
                    created=created, params_sha256=cfg.params_sha256())
        if extra:
            meta.update(extra)
        if actuator is not None:
            meta["actuator"] = {k: float(actuator[k]) for k in ACTUATOR_KEYS}
        if not math.isfinite(meta["horizon_s"]):
            raise ValueError("horizon_s must be finite")
        return cls(np.asarray(gap, float), np.asarray(rel_speed, float), np.asarray(ego_speed, float),
                   np.asarray(value, dtype=np.float32), meta,
                   ego_accel=None if ego_accel is None else np.asarray(ego_accel, float))


def _describe(head: bytes, path: str | Path) -> str:
    """A few words on what a non-table file is, for the error message."""
    if not head:
        return "an empty file"
    if head.startswith(b"\x93NUM"):
        return "a single .npy array"
    with open(path, "rb") as fh:
        start = fh.read(64)
    try:
        text = start.decode("utf-8")
    except UnicodeDecodeError:
        return f"binary data starting {start[:8].hex(' ')}"
    return f"a text file starting {text.splitlines()[0][:40]!r}" if text.strip() else "a blank text file"
