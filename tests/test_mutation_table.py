"""The safety table's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

The scalar lookup is the multilinear one on 3-D and 4-D cells, a refusal names the file and says
why, the far-edge clamp moves only clamped axes and only when asked, the 4-D table keeps its axis and
actuator through a file, and the shipped tables are found by hash and actuator (fs_ecu/model/table.py).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import fs_ecu.model.table as table_mod
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import load_config
from fs_ecu.model.controller import FollowerStopperParams
from fs_ecu.model.table import (SafetyTable, TableError, default_table_path, find_shipped_table, multilinear,
                                resolve_table, table_actuator, trilinear)

CFG = load_config("paper")
RNG = np.random.default_rng(24)
ACT = {"tau_lo": 0.1, "tau_hi": 0.4, "dead_time_max": 0.05}
GAP = np.array([0.0, 10.0, 30.0, 60.0])
REL = np.array([-10.0, 0.0, 10.0])
EGO = np.array([0.0, 15.0, 30.0])
ACC = np.array([-4.0, 0.0, 2.0])


def _table3(value: np.ndarray | None = None, **kw) -> SafetyTable:
    v = RNG.uniform(-5.0, 5.0, (4, 3, 3)) if value is None else value
    return SafetyTable.from_config(CFG, GAP, REL, EGO, v.astype(np.float32), horizon_s=8.0, scheme="test",
                                   solver_version="t1", created="2026-12-14T00:00:00Z", **kw)


def _table4() -> SafetyTable:
    v = RNG.uniform(-5.0, 5.0, (4, 3, 3, 3)).astype(np.float32)
    return SafetyTable.from_config(CFG, GAP, REL, EGO, v, horizon_s=8.0, scheme="test", solver_version="t1",
                                   created="2026-12-14T00:00:00Z", ego_accel=ACC, actuator=ACT)


def _refused(match: str, fn, *args, **kwargs) -> TableError:
    with pytest.raises(TableError, match=match) as info:
        fn(*args, **kwargs)
    return info.value


# --------------------------------------------------------------------------- the lookup
def test_the_scalar_lookup_is_the_multilinear_one_on_every_4d_cell() -> None:
    t = _table4()
    pts = np.column_stack([RNG.uniform(a[0], a[-1], 400) for a in t.axes])
    want = multilinear(t.axes, t.value, *pts.T)
    got = [t.value_at(*map(float, p)) for p in pts]
    assert got == pytest.approx(want.tolist(), abs=1e-9)
    assert t.interpolate(*pts.T) == pytest.approx(want, abs=1e-12)


def test_the_scalar_lookup_is_the_multilinear_one_on_every_3d_cell() -> None:
    t = _table3()
    pts = np.column_stack([RNG.uniform(a[0], a[-1], 300) for a in t.axes])
    want = trilinear(t.axes, t.value, *pts.T)
    assert want.tolist() == multilinear(t.axes, t.value, *pts.T).tolist()
    assert [t.value_at(*map(float, p)) for p in pts] == pytest.approx(want.tolist(), abs=1e-9)


def test_the_grid_edges_belong_to_the_grid() -> None:
    t = _table3()
    assert multilinear(t.axes, t.value, 0.0, -10.0, 0.0) == pytest.approx(float(t.value[0, 0, 0]))
    assert multilinear(t.axes, t.value, 60.0, 10.0, 30.0) == pytest.approx(float(t.value[-1, -1, -1]))
    assert np.isnan(multilinear(t.axes, t.value, -1e-9, 0.0, 0.0))


def test_a_point_needs_one_coordinate_per_axis() -> None:
    t = _table3()
    with pytest.raises(ValueError, match=r"^3-D values on 3 axes need 3 coordinates, got 2$"):
        multilinear(t.axes, t.value, 1.0, 2.0)
    with pytest.raises(ValueError, match=r"^4-D values on 3 axes need 3 coordinates, got 3$"):
        multilinear(t.axes, t.value[..., None].repeat(2, axis=3), 1.0, 2.0, 3.0)


def test_reading_a_table_with_the_wrong_number_of_coordinates() -> None:
    t3, t4 = _table3(), _table4()
    with pytest.raises(ValueError, match=r"^<memory>: a 3-D table is read at \(gap, rel_speed, ego_speed\), "
                                         r"got an ego_accel$"):
        t3.value_at(10.0, 0.0, 10.0, 0.0)
    with pytest.raises(ValueError, match=r"^<memory>: a 4-D table is read at \(gap, rel_speed, ego_speed, "
                                         r"ego_accel\), got no ego_accel$"):
        t4.interpolate(10.0, 0.0, 10.0)
    assert t3.ndim == 3 and t4.ndim == 4


# --------------------------------------------------------------------------- the far-edge clamp
def test_the_clamp_moves_only_clamped_axes_and_only_when_asked() -> None:
    v = np.broadcast_to((GAP[:, None, None] + REL[None, :, None]), (4, 3, 3)).astype(np.float32)
    both = _table3(v, extra={"edges": {"gap": {"clamp": True}, "rel_speed": {"clamp": True}}})
    assert both.edge_clamps == (True, True)
    assert both.clamp_query(80.0, 15.0) == (60.0, 10.0) and both.clamp_query(5.0, -3.0) == (5.0, -3.0)
    g, r = both.clamp_query(np.array([80.0, 5.0]), np.array([15.0, -3.0]))
    assert g.tolist() == [60.0, 5.0] and r.tolist() == [10.0, -3.0]
    assert both.interpolate(80.0, 15.0, 10.0, clamp_edges=True) == pytest.approx(70.0)
    assert np.isnan(both.interpolate(80.0, 15.0, 10.0))           # not asked: off the grid
    gap_only = _table3(v, extra={"edges": {"gap": {"clamp": True}, "rel_speed": {"clamp": False}}})
    assert gap_only.edge_clamps == (True, False)
    assert gap_only.clamp_query(80.0, 15.0) == (60.0, 15.0)
    rel_only = _table3(v, extra={"edges": {"rel_speed": {"clamp": True}}})
    assert rel_only.clamp_query(80.0, 15.0) == (80.0, 10.0)
    assert _table3(v).edge_clamps == (False, False) and _table3(v).clamp_query(80.0, 15.0) == (80.0, 15.0)


# --------------------------------------------------------------------------- validation
def test_an_axis_of_two_points_is_a_grid_and_repeated_points_are_not() -> None:
    v = np.zeros((2, 2, 2), np.float32)
    t = SafetyTable.from_config(CFG, [0, 1], [0, 1], [0, 1], v, horizon_s=1.0, scheme="s", solver_version="v",
                                created="c")
    assert t.gap.dtype == np.float64 and t.gap.tolist() == [0.0, 1.0]
    e = _refused(r"^<memory>: axis 'gap' is not strictly increasing$", SafetyTable.from_config, CFG,
                 [0.0, 1.0, 1.0], [0, 1], [0, 1], np.zeros((3, 2, 2)), horizon_s=1.0, scheme="s",
                 solver_version="v", created="c")
    assert e.source == "<memory>"
    _refused(r"^<memory>: axis 'ego_speed' must be 1-D with >= 2 points, got shape \(1,\)$",
             SafetyTable.from_config, CFG, [0, 1], [0, 1], [0.0], np.zeros((2, 2, 1)), horizon_s=1.0,
             scheme="s", solver_version="v", created="c")


def test_meta_refusals_name_the_table() -> None:
    t = _table3()
    args = (t.gap, t.rel_speed, t.ego_speed, t.value)
    e = _refused(r"^x\.npz: meta must be a JSON object$", SafetyTable, *args, [1], source="x.npz")
    assert (e.source, e.reason) == ("x.npz", "meta must be a JSON object")
    e = _refused(r"^x\.npz: meta\.vehicle must be an object$", SafetyTable, *args, {**t.meta, "vehicle": 3},
                 source="x.npz")
    assert (e.source, e.reason) == ("x.npz", "meta.vehicle must be an object")
    e = _refused(r"^x\.npz: meta\.params_sha256 does not match its own controller/vehicle/disturbance/criterion "
                 r"blocks \(edited or corrupt meta\)$", SafetyTable, *args, {**t.meta, "params_sha256": "0" * 64},
                 source="x.npz")
    assert e.source == "x.npz"
    e = _refused(r"^x\.npz: value has non-finite entries$", SafetyTable, t.gap, t.rel_speed, t.ego_speed,
                 np.full(t.value.shape, np.nan, np.float32), t.meta, source="x.npz")
    assert e.source == "x.npz"


def test_a_bad_actuator_record_is_a_table_error_naming_the_table() -> None:
    t = _table3()
    meta = {**t.meta, "actuator": {"tau_lo": 0.5, "tau_hi": 0.1, "dead_time_max": 0.0}}
    e = _refused(r"^x\.npz: meta\.actuator: tau_lo = 0\.5 s is above tau_hi = 0\.1 s", SafetyTable, t.gap,
                 t.rel_speed, t.ego_speed, t.value, meta, source="x.npz")
    assert e.source == "x.npz" and e.reason.startswith("meta.actuator: tau_lo")
    e = _refused(r"^<meta>: meta\.actuator must be a mapping", table_actuator, {"actuator": [1]})
    assert e.source == "<meta>" and e.reason.startswith("meta.actuator must be a mapping")
    assert table_actuator({"actuator": ACT}) == ActuatorParams(**ACT)
    assert table_actuator({}) == ActuatorParams()


def test_a_3d_table_may_record_only_the_instant_actuator() -> None:
    zero = {"tau_lo": 0.0, "tau_hi": 0.0, "dead_time_max": 0.0}
    assert _table3(actuator=zero).actuator.instant
    for lag in ({"tau_lo": 0.0, "tau_hi": 0.5, "dead_time_max": 0.0},
                {"tau_lo": 0.0, "tau_hi": 0.0, "dead_time_max": 0.5}):
        e = _refused(r"^<memory>: meta\.actuator records a lagging actuator \(\{'tau_lo': 0\.0, 'tau_hi': 0\.\d, "
                     r"'dead_time_max': 0\.\d\}\) but the table has no ego_accel axis$", _table3, actuator=lag)
        assert e.source == "<memory>"


def test_a_4d_table_needs_its_actuator_record() -> None:
    v = np.zeros((4, 3, 3, 3), np.float32)
    e = _refused(r"^<memory>: a table with the ego_accel axis needs meta\.actuator with \['tau_lo', 'tau_hi', "
                 r"'dead_time_max'\], got None$", SafetyTable.from_config, CFG, GAP, REL, EGO, v, horizon_s=1.0,
                 scheme="s", solver_version="v", created="c", ego_accel=ACC)
    assert e.source == "<memory>"


def test_from_config_records_the_build() -> None:
    t = _table3()
    assert (t.meta["horizon_s"], t.meta["scheme"], t.meta["solver_version"], t.meta["created"]) == \
        (8.0, "test", "t1", "2026-12-14T00:00:00Z")
    with pytest.raises(ValueError, match=r"^horizon_s must be finite$"):
        SafetyTable.from_config(CFG, GAP, REL, EGO, np.zeros((4, 3, 3)), horizon_s=float("inf"), scheme="s",
                                solver_version="v", created="c")


def test_check_matches_with_another_controller() -> None:
    other = FollowerStopperParams.original()
    t = _table3(controller=other)
    t.check_matches(CFG, controller=other)
    e = _refused(rf"^<memory>: params_sha256 {t.params_sha256[:12]}\.\.\. does not match the running "
                 rf"configuration 'paper' \({CFG.params_sha256()[:12]}\.\.\.\); differing blocks: \['controller'\]$",
                 t.check_matches, CFG)
    assert e.source == "<memory>"


# --------------------------------------------------------------------------- files
def test_a_4d_table_keeps_its_axis_and_actuator_through_a_file(tmp_path: Path) -> None:
    t = _table4()
    back = SafetyTable.load(t.save(tmp_path / "t4.npz"))
    assert back.ndim == 4 and back.ego_accel is not None and back.ego_accel.tolist() == ACC.tolist()
    assert back.actuator == ActuatorParams(**ACT) and np.array_equal(back.value, t.value)
    assert back.source == str(tmp_path / "t4.npz")


def test_a_3d_table_file_has_exactly_its_members_and_a_canonical_meta(tmp_path: Path) -> None:
    path = _table3().save(tmp_path / "t3.npz")
    with zipfile.ZipFile(path) as z:
        assert sorted(z.namelist()) == sorted(f"{k}.npy" for k in ("gap", "rel_speed", "ego_speed", "value", "meta"))
    with np.load(path) as npz:
        text = str(npz["meta"].item())
    assert list(json.loads(text)) == sorted(json.loads(text))   # keys sorted: the same table, the same bytes
    assert SafetyTable.load(path).ndim == 3


def test_a_pickled_member_is_refused_not_unpickled(tmp_path: Path) -> None:
    t = _table3()
    path = tmp_path / "pickled.npz"
    np.savez(path, gap=np.array(t.gap.tolist(), dtype=object), rel_speed=t.rel_speed, ego_speed=t.ego_speed,
             value=t.value, meta=np.array(json.dumps(t.meta)))
    e = _refused(r"^.*pickled\.npz: not a readable \.npz table \(truncated or corrupt\?\): .*allow_pickle",
                 SafetyTable.load, path)
    assert e.source == str(path)


def test_a_member_that_is_not_npy_is_refused(tmp_path: Path) -> None:
    t = _table3()
    odd = tmp_path / "odd.npz"
    with zipfile.ZipFile(odd, "w") as z:
        for k in ("gap", "rel_speed", "ego_speed", "value"):
            with z.open(f"{k}.npy", "w") as fh:
                np.save(fh, getattr(t, k))
        z.writestr("meta", json.dumps(t.meta))    # not a .npy: numpy hands back its raw bytes
    e = _refused(r"^.*odd\.npz: members \['meta'\] are not \.npy arrays$", SafetyTable.load, odd)
    assert (e.source, e.reason) == (str(odd), "members ['meta'] are not .npy arrays")


def test_a_missing_file_and_a_corrupt_one_name_the_file(tmp_path: Path) -> None:
    e = _refused(r"^.*nothere\.npz: no such table file$", SafetyTable.load, tmp_path / "nothere.npz")
    assert (e.source, e.reason) == (str(tmp_path / "nothere.npz"), "no such table file")
    path = _table3().save(tmp_path / "t.npz")
    raw = bytearray(path.read_bytes())
    bad = tmp_path / "trunc.npz"
    bad.write_bytes(bytes(raw[: len(raw) // 2]))
    e = _refused(r"^.*trunc\.npz: not a readable \.npz table \(truncated or corrupt\?\): ", SafetyTable.load, bad)
    assert e.source == str(bad)


def test_a_flipped_bit_in_a_compressed_member_is_a_corrupt_table(tmp_path: Path) -> None:
    path = _table3(np.zeros((4, 3, 3))).save(tmp_path / "t.npz")
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("value.npy")
    raw = bytearray(path.read_bytes())
    h = info.header_offset           # the local header: name and extra lengths at bytes 26..29
    start = h + 30 + int.from_bytes(raw[h + 26:h + 28], "little") + int.from_bytes(raw[h + 28:h + 30], "little")
    raw[start] ^= 0xFF               # the deflate block's header: zlib refuses it
    bad = tmp_path / "flip.npz"
    bad.write_bytes(bytes(raw))
    with pytest.raises(TableError) as info_e:
        SafetyTable.load(bad)
    assert info_e.value.source == str(bad)
    assert info_e.value.reason.startswith("corrupt table: error: Error -3 while decompressing data")


@pytest.mark.parametrize("content, found", [
    (b"", "an empty file"),
    (b"\x93NUMPY\x01\x00", "a single .npy array"),
    (b"\x00\x01\x02\x03\xfe\xff\x10\x20\x30\x40", "binary data starting 00 01 02 03 fe ff 10 20"),
    (b"time,gap,rel\n1,2,3\n", "a text file starting 'time,gap,rel'"),
    (b"x" * 50 + b"\n", "a text file starting '" + "x" * 40 + "'"),
    (b"   \n\n", "a blank text file"),
    (b"a" * 64 + b"\xff", "a text file starting '" + "a" * 40 + "'"),   # only the first 64 bytes are read
])
def test_a_file_that_is_not_a_table_is_described(tmp_path: Path, content: bytes, found: str) -> None:
    path = tmp_path / "not.npz"
    path.write_bytes(content)
    e = _refused(r"^.*not\.npz: not a safety table: expected a \.npz \(zip\) file written by fs-reach build, "
                 r"found ", SafetyTable.load, path)
    assert e.source == str(path)
    assert e.reason == f"not a safety table: expected a .npz (zip) file written by fs-reach build, found {found}"


# --------------------------------------------------------------------------- shipped tables
def test_shipped_tables_are_found_by_hash_and_actuator(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(table_mod, "_SHIPPED_BY_HASH", None)
    rav4 = load_config("toyota_rav4_tss2")
    assert find_shipped_table(rav4.params_sha256()) == default_table_path("toyota_rav4_tss2")
    assert find_shipped_table(CFG.params_sha256()) == default_table_path("paper")
    assert find_shipped_table(CFG.params_sha256(), ActuatorParams(0.1, 0.2, 0.0)) is None
    assert find_shipped_table("0" * 64) is None
    assert table_mod._SHIPPED_BY_HASH is not None and len(table_mod._SHIPPED_BY_HASH) >= 7


def test_a_table_name_resolves_to_the_shipped_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_table("paper") == default_table_path("paper")
    assert resolve_table("no_such_table") == Path("no_such_table")
    assert resolve_table("paper.npz") == Path("paper.npz")       # a file name is a path, not a shipped name
    Path("paper").write_text("x")
    assert resolve_table("paper") == Path("paper")                # an existing path wins


def test_config_name_is_in_the_mismatch() -> None:
    t = _table3()
    rav4 = replace(load_config("toyota_rav4_tss2"))
    with pytest.raises(TableError, match=r"running configuration 'toyota_rav4_tss2'"):
        t.check_matches(rav4)


def test_a_clamped_scalar_query_stays_a_float() -> None:
    t = _table3(extra={"edges": {"gap": {"clamp": True}, "rel_speed": {"clamp": True}}})
    g, r = t.clamp_query(80.0, 15.0)
    assert type(g) is float and type(r) is float


def test_meta_must_be_one_json_string(tmp_path: Path) -> None:
    t = _table3()
    path = tmp_path / "listmeta.npz"
    np.savez(path, gap=t.gap, rel_speed=t.rel_speed, ego_speed=t.ego_speed, value=t.value,
             meta=np.array([json.dumps(t.meta)]))
    e = _refused(r"^.*listmeta\.npz: meta is not valid JSON: ", SafetyTable.load, path)
    assert e.source == str(path)


def test_an_actuator_the_table_does_not_cover_is_refused_naming_the_table() -> None:
    t = _table3()
    cfg = replace(CFG, vehicle=replace(CFG.vehicle, actuator=ActuatorParams(0.1, 0.3, 0.0)))
    e = _refused(r"^<memory>: its actuator interval \(tau_a in \[0, 0\] s, dead time <= 0 s\) does not cover "
                 r"vehicle\.actuator of the running configuration 'paper' \(tau_a in \[0\.1, 0\.3\] s, dead time "
                 r"<= 0 s\)$", t.check_matches, cfg)
    assert e.source == "<memory>"


# --------------------------------------------------------------------------- the stored certificate
def test_the_certificate_is_decoded_once_per_stored_blob() -> None:
    t = SafetyTable.load(resolve_table("paper"))
    cert = t.certificate()
    assert cert is not None and t.certificate() is cert
    t.meta = dict(t.meta)
    t.meta["certificate"] = dict(t.meta["certificate"])          # another blob, the same content
    again = t.certificate()
    assert again is not None and again is not cert and t.certificate() is again
    del t.meta["certificate"]
    assert t.certificate() is None
    assert _table3().certificate() is None


def test_an_unusable_certificate_is_a_table_error_naming_the_table() -> None:
    t = SafetyTable.load(resolve_table("paper"))
    t.meta = {**t.meta, "certificate": {"version": -1}}
    with pytest.raises(TableError) as info:
        t.certificate()
    assert info.value.source == t.source and info.value.reason.startswith("unusable certificate: ")
    assert str(info.value).startswith(f"{t.source}: unusable certificate: ")


# --------------------------------------------------------------------------- the shipped folder
def test_the_shipped_lookup_skips_an_unreadable_file_and_never_unpickles(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    # the lookup over a folder of real files: a corrupt one first, a pickled one, then the good one
    t = _table3()
    (tmp_path / "a_corrupt.npz").write_bytes(b"PK\x03\x04 not a zip")
    np.savez(tmp_path / "b_pickled.npz", meta=np.array(json.dumps({**t.meta, "params_sha256": "p" * 64}),
                                                        dtype=object))
    t.save(tmp_path / "c_good.npz")
    monkeypatch.setattr(table_mod, "default_table_path", lambda name: tmp_path / f"{name}.npz")
    monkeypatch.setattr(table_mod, "_SHIPPED_BY_HASH", None)
    assert find_shipped_table(t.params_sha256) == tmp_path / "c_good.npz"
    assert find_shipped_table("p" * 64) is None


def test_a_certificate_behind_the_actuator_is_read_from_a_4d_table_and_refused_on_a_3d_one() -> None:
    from fs_ecu.model.lag_certificate import LagCertificate
    from fs_ecu.model.table import SafetyTable, TableError, default_table_path
    lagged = SafetyTable.load(default_table_path("paper_lag"))
    cert = lagged.certificate()
    assert isinstance(cert, LagCertificate) and cert.actuator == lagged.actuator == ActuatorParams(0.2, 0.6, 0.1)
    assert cert.data.u_min == lagged.meta["vehicle"]["u_min"] and cert.data.tau == lagged.meta["vehicle"]["tau"]
    assert lagged.certificate() is cert                          # decoded once per stored record
    flat = SafetyTable.load(default_table_path("paper"))
    wrong = SafetyTable(flat.gap, flat.rel_speed, flat.ego_speed, flat.value,
                        {**flat.meta, "certificate": lagged.meta["certificate"]}, source="three.npz")
    with pytest.raises(TableError, match="unusable certificate: a certificate behind the actuator on a table "
                                         "without the accel axis") as exc:
        wrong.certificate()
    assert "three.npz" in str(exc.value)
