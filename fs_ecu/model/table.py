"""Safety lookup tables: the `.npz` format shared by the solver and the guard.

A table file holds

* ``gap``, ``rel_speed``, ``ego_speed``: 1-D strictly increasing float axes;
* ``value``: float32, shape (len(gap), len(rel_speed), len(ego_speed)),
  V > 0 safe, V <= 0 unsafe, in metres of margin;
* ``meta``: a JSON string with ``controller``, ``vehicle``, ``disturbance``,
  ``criterion`` (the closed loop), ``horizon_s``, ``scheme``,
  ``solver_version``, ``created`` and ``params_sha256`` (the hash of the four
  closed-loop blocks, see :func:`fs_ecu.model.config.params_sha256`).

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

from fs_ecu.model.atomic import atomic_output
from fs_ecu.model.certificate import Certificate, CertificateError
from fs_ecu.model.config import EcuConfig, params_sha256

__all__ = ["TableError", "SafetyTable", "REQUIRED_META", "default_table_path", "find_shipped_table", "resolve_table",
           "AXES", "EDGE_AXES", "trilinear", "blend_corners"]

AXES = ("gap", "rel_speed", "ego_speed")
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


def trilinear(axes: Sequence[np.ndarray], values: np.ndarray, gap: Any, rel_speed: Any, ego_speed: Any) -> np.ndarray:
    """Trilinear interpolation of a (gap, rel_speed, ego_speed) grid array; NaN off the grid.

    The one interpolation rule of the project: the guard, the verifier and the C export agree with it.
    """
    pts = np.broadcast_arrays(np.asarray(gap, float), np.asarray(rel_speed, float), np.asarray(ego_speed, float))
    shape = pts[0].shape
    idx, frac, inside = [], [], np.ones(shape, bool)
    for axis, x in zip(axes, pts):
        inside &= (x >= axis[0]) & (x <= axis[-1])
        i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
        t = (x - axis[i]) / (axis[i + 1] - axis[i])
        idx.append(i)
        frac.append(np.clip(t, 0.0, 1.0))
    (i, j, k), (tx, ty, tz) = idx, frac
    out = np.zeros(shape, float)
    for di in (0, 1):
        wx = tx if di else 1.0 - tx
        for dj in (0, 1):
            wy = ty if dj else 1.0 - ty
            for dk in (0, 1):
                wz = tz if dk else 1.0 - tz
                out += wx * wy * wz * values[i + di, j + dj, k + dk]
    out[~inside] = np.nan
    return out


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


def default_table_path(name: str) -> Path:
    """Path of a table shipped with the package (may not exist)."""
    return Path(str(resources.files("fs_ecu") / "tables" / f"{name}.npz"))


_SHIPPED_BY_HASH: dict[str, Path] | None = None


def find_shipped_table(params_sha256: str) -> Path | None:
    """The shipped table that certifies the closed loop with this hash, if any.

    Only each file's small ``meta`` member is read (npz members load lazily),
    once per process; a file that cannot be read is skipped here and refused
    with its reason when it is loaded by name.
    """
    global _SHIPPED_BY_HASH
    if _SHIPPED_BY_HASH is None:
        found: dict[str, Path] = {}
        for path in sorted(default_table_path("x").parent.glob("*.npz")):
            try:
                with np.load(path, allow_pickle=False) as npz:
                    sha = json.loads(str(npz["meta"].item()))["params_sha256"]
            except Exception:
                continue
            found.setdefault(str(sha), path)
        _SHIPPED_BY_HASH = found
    return _SHIPPED_BY_HASH.get(params_sha256)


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
    _fast: tuple = field(default=(), init=False, repr=False)
    _cert: tuple = field(default=(), init=False, repr=False, compare=False)   # (stored blob, decoded)

    def __post_init__(self) -> None:
        self._validate()
        # Plain-Python copies for the scalar lookup in the real-time loop.
        axes = (self.gap, self.rel_speed, self.ego_speed)
        self._fast = (
            tuple((float(a[0]), float(a[-1]), len(a), tuple(float(x) for x in a)) for a in axes),
            self.value.astype(np.float64).ravel().tolist(),
            len(self.rel_speed) * len(self.ego_speed),
            len(self.ego_speed),
        )

    # ----------------------------------------------------------- validation
    def _validate(self) -> None:
        src = self.source
        for name in AXES:
            axis = np.asarray(getattr(self, name))
            if axis.ndim != 1 or axis.size < 2:
                raise TableError(src, f"axis {name!r} must be 1-D with >= 2 points, got shape {axis.shape}")
            if not np.all(np.isfinite(axis)):
                raise TableError(src, f"axis {name!r} has non-finite values")
            if not np.all(np.diff(axis) > 0):
                raise TableError(src, f"axis {name!r} is not strictly increasing")
            setattr(self, name, axis.astype(np.float64))
        shape = (self.gap.size, self.rel_speed.size, self.ego_speed.size)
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

    @property
    def edge_clamps(self) -> tuple[bool, bool]:
        """(gap, rel_speed): whether V beyond that axis's far edge may be read at the edge.

        Set by the build (offline_reach.tables.edges) only after V was checked non-decreasing towards
        the edge on the whole safe part of the edge face and states beyond it were simulated.
        """
        edges = self.meta.get("edges")
        if not isinstance(edges, Mapping):
            return (False, False)
        return tuple(bool(isinstance(edges.get(a), Mapping) and edges[a].get("clamp") is True)  # type: ignore[return-value]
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

    def certificate(self) -> Certificate | None:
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
        return cls(arrays["gap"], arrays["rel_speed"], arrays["ego_speed"], arrays["value"], meta, source=src)

    def save(self, path: str | Path) -> Path:
        """Write atomically (temp file in the same folder, then rename)."""
        path = Path(path)
        with atomic_output(path) as fh:
            np.savez_compressed(
                fh, gap=self.gap, rel_speed=self.rel_speed, ego_speed=self.ego_speed,
                value=self.value.astype(np.float32), meta=np.array(json.dumps(self.meta, sort_keys=True)),
            )
        return path

    # --------------------------------------------------------------- lookup
    def interpolate(self, gap: Any, rel_speed: Any, ego_speed: Any, *, clamp_edges: bool = False) -> np.ndarray:
        """Trilinear V at arbitrary states (arrays); NaN outside the grid.

        `clamp_edges`: read states beyond a clamped far edge at the edge (the guard's rule).
        """
        if clamp_edges:
            gap, rel_speed = self.clamp_query(np.asarray(gap, float), np.asarray(rel_speed, float))
        return trilinear((self.gap, self.rel_speed, self.ego_speed), self.value, gap, rel_speed, ego_speed)

    def value_at(self, gap: float, rel_speed: float, ego_speed: float) -> float:
        """Scalar trilinear V (the guard's per-cycle lookup); NaN outside the grid."""
        axes, flat, s0, s1 = self._fast
        idx = []
        fr = []
        for (lo, hi, n, pts), x in zip(axes, (gap, rel_speed, ego_speed)):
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
        i, j, k = idx
        return blend_corners(flat, i * s0 + j * s1 + k, s0, s1, fr[0], fr[1], fr[2])

    @classmethod
    def from_config(cls, config: EcuConfig, gap: np.ndarray, rel_speed: np.ndarray, ego_speed: np.ndarray,
                    value: np.ndarray, *, horizon_s: float, scheme: str, solver_version: str,
                    created: str, controller: Any = None, extra: Mapping[str, Any] | None = None) -> "SafetyTable":
        """Assemble a table (with its meta and hash) for `config` (optionally another controller)."""
        cfg = config if controller is None else config.with_controller(controller)
        meta: dict[str, Any] = dict(cfg.meta_blocks())
        meta.update(horizon_s=float(horizon_s), scheme=scheme, solver_version=solver_version,
                    created=created, params_sha256=cfg.params_sha256())
        if extra:
            meta.update(extra)
        if not math.isfinite(meta["horizon_s"]):
            raise ValueError("horizon_s must be finite")
        return cls(np.asarray(gap, float), np.asarray(rel_speed, float), np.asarray(ego_speed, float),
                   np.asarray(value, dtype=np.float32), meta)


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
