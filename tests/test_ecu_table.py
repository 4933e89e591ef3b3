"""Safety table format: load/validation errors, atomic save, hash mismatch, interpolation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable, TableError

from ecu_helpers import linear_gap_table

CFG = load_config("paper")


def _table(value_fn=None) -> SafetyTable:
    gap = np.array([0.0, 10.0, 30.0, 60.0])
    rel = np.array([-10.0, 0.0, 10.0])
    ego = np.array([0.0, 15.0, 30.0])
    G, R, E = np.meshgrid(gap, rel, ego, indexing="ij")
    fn = value_fn or (lambda g, r, e: 0.5 * g + 0.25 * r - 0.4 * e + 1.0)
    return SafetyTable.from_config(CFG, gap, rel, ego, fn(G, R, E).astype(np.float32), horizon_s=8.0,
                                   scheme="test", solver_version="t1", created="2026-12-14T00:00:00Z")


def _write_npz(path: Path, **arrays) -> Path:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _arrays(t: SafetyTable) -> dict:
    return {"gap": t.gap, "rel_speed": t.rel_speed, "ego_speed": t.ego_speed, "value": t.value,
            "meta": np.array(json.dumps(t.meta))}


def test_save_load_round_trip(tmp_path) -> None:
    t = _table()
    path = t.save(tmp_path / "sub" / "t.npz")
    u = SafetyTable.load(path)
    for a in ("gap", "rel_speed", "ego_speed", "value"):
        assert np.array_equal(getattr(t, a), getattr(u, a))
    assert u.value.dtype == np.float32 and u.meta == t.meta and u.source == str(path)
    assert u.table_id == int(CFG.params_sha256()[:4], 16)
    for k in ("controller", "vehicle", "disturbance", "criterion", "horizon_s", "scheme", "solver_version",
              "created", "params_sha256"):
        assert k in u.meta
    u.check_matches(CFG)
    assert not [p for p in tmp_path.rglob("*.tmp")]


def test_save_is_atomic_when_interrupted(tmp_path, monkeypatch) -> None:
    path = _table().save(tmp_path / "t.npz")
    before = path.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt("power cut mid-write")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        _table(lambda g, r, e: g - 100.0).save(path)
    assert path.read_bytes() == before           # the old table is intact
    assert list(tmp_path.iterdir()) == [path]     # no temp file left behind


def test_trilinear_interpolation_exact_on_linear_and_nan_off_grid() -> None:
    t = _table()
    f = lambda g, r, e: 0.5 * g + 0.25 * r - 0.4 * e + 1.0  # noqa: E731
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, -10, 0], [60, 10, 30], size=(200, 3))
    vec = t.interpolate(pts[:, 0], pts[:, 1], pts[:, 2])
    assert np.allclose(vec, f(*pts.T), atol=1e-4)
    for (g, r, e), v in zip(pts[:20], vec[:20]):
        assert t.value_at(float(g), float(r), float(e)) == pytest.approx(v, abs=1e-9)
    for off in ([60.01, 0, 0], [-0.01, 0, 0], [5, 10.5, 5], [5, 0, 30.5], [float("nan"), 0, 0]):
        assert np.isnan(t.interpolate(*off)) and np.isnan(t.value_at(*map(float, off)))
    assert t.value_at(60.0, 10.0, 30.0) == pytest.approx(f(60, 10, 30), abs=1e-5)  # upper corner inside


def test_hash_mismatch_refused_with_differing_blocks() -> None:
    t = _table()
    with pytest.raises(TableError, match=r"differing blocks: \['controller'\]"):
        t.check_matches(CFG.with_controller(CFG.fallback()))
    t.check_matches(load_config("paper"))  # same closed loop
    with pytest.raises(TableError, match="does not match"):
        linear_gap_table(load_config("original_headway")).check_matches(CFG)


@pytest.mark.parametrize("mutate, reason", [
    (lambda a: a.pop("value"), "missing arrays"),
    (lambda a: a.pop("meta"), "missing arrays"),
    (lambda a: a.__setitem__("value", a["value"].astype(np.float64)), "float32"),
    (lambda a: a.__setitem__("value", a["value"][:, :, :2]), "does not match the axes"),
    (lambda a: a.__setitem__("gap", a["gap"][::-1].copy()), "strictly increasing"),
    # complex values numpy orders as increasing whose real parts are not (found by the fuzz pass)
    (lambda a: a.__setitem__("gap", a["gap"] * np.exp(-1j * np.linspace(0.0, 3.0, a["gap"].size))),
     "must hold real numbers, got dtype complex128"),
    (lambda a: a.__setitem__("ego_speed", a["ego_speed"].astype(str)), "must hold real numbers"),
    (lambda a: a.__setitem__("rel_speed", np.array([0.0])), ">= 2 points"),
    (lambda a: a.__setitem__("ego_speed", np.array([0.0, np.nan, 30.0])), "non-finite"),
    (lambda a: a["value"].__setitem__((0, 0, 0), np.nan), "non-finite"),
    (lambda a: a.__setitem__("meta", np.array("{not json")), "not valid JSON"),
    (lambda a: a.__setitem__("meta", np.array(json.dumps({"controller": {}}))), "meta lacks"),
])
def test_load_validation_errors(tmp_path, mutate, reason) -> None:
    arrays = _arrays(_table())
    arrays = {k: np.array(v) for k, v in arrays.items()}
    mutate(arrays)
    path = _write_npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(TableError) as exc:
        SafetyTable.load(path)
    assert reason in str(exc.value) and str(path) in str(exc.value)


def test_edited_meta_fails_its_own_hash(tmp_path) -> None:
    arrays = _arrays(_table())
    meta = json.loads(str(arrays["meta"]))
    meta["controller"]["r"] = 35.0  # edited without re-hashing
    arrays["meta"] = np.array(json.dumps(meta))
    path = _write_npz(tmp_path / "edited.npz", **arrays)
    with pytest.raises(TableError, match="does not match its own"):
        SafetyTable.load(path)


def test_missing_truncated_and_garbage_files(tmp_path) -> None:
    with pytest.raises(TableError, match="no such table file"):
        SafetyTable.load(tmp_path / "none.npz")
    good = _table().save(tmp_path / "t.npz").read_bytes()
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(good[: len(good) // 2])
    with pytest.raises(TableError):
        SafetyTable.load(trunc)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file at all")
    with pytest.raises(TableError, match="not a safety table"):
        SafetyTable.load(junk)
