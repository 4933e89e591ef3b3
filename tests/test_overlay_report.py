"""Overlay: safe-set fractions on small analytic tables, off-grid points apart, figure and CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fs_ecu.logs.cli import main as logs_main
from fs_ecu.model.config import load_config
from fs_ecu.logs.overlay import DataSet, evaluate_table, overlay_report
from fs_ecu.logs.overlay_plot import plot_overlay
from fs_ecu.model.table import SafetyTable

GAP = np.linspace(0.0, 100.0, 51)
REL = np.linspace(-10.0, 10.0, 21)
EGO = np.linspace(0.0, 35.0, 36)


def _table(h: float, name: str) -> SafetyTable:
    """V = gap - h * ego + rel: linear, so trilinear interpolation is exact."""
    g, r, e = np.meshgrid(GAP, REL, EGO, indexing="ij")
    cfg = load_config(name)
    return SafetyTable.from_config(cfg, GAP, REL, EGO, (g - h * e + r).astype(np.float32), horizon_s=10.0,
                                   scheme="analytic-test", solver_version="test", created="2026-01-01T00:00:00Z")


@pytest.fixture(scope="module")
def tables():
    return [_table(1.0, "paper"), _table(2.0, "original_headway")]


def _data():
    # V under h=1: gap - ego + rel
    gap = np.array([20.0, 5.0, 30.0, 12.0, 150.0, 8.0])
    rel = np.array([0.0, 0.0, -2.0, 0.0, 0.0, -12.0])      # the last one is off the rel axis
    ego = np.array([10.0, 10.0, 20.0, 10.0, 20.0, 5.0])    # 150 m is off the gap axis
    t = np.arange(6.0)
    return DataSet("synthetic", t, gap, rel, ego, n_rows=8, n_no_lead=2)


def test_fractions_off_grid_and_worst(tables):
    d = _data()
    r1 = evaluate_table(tables[0], [d], speeds=(10.0, 20.0), worst=3)
    # V(h=1): 10, -5, 8, 2, off, off
    assert (r1["n"], r1["n_safe"], r1["n_unsafe"], r1["n_off_grid"]) == (6, 3, 1, 2)
    assert r1["fraction_safe"] == pytest.approx(3 / 6)           # off-grid points are not safe
    assert r1["fraction_safe_on_grid"] == pytest.approx(3 / 4)
    b10, b20 = r1["bands"]
    assert (b10["n"], b10["n_safe"]) == (3, 2) and (b20["n"], b20["n_safe"], b20["n_off_grid"]) == (2, 1, 1)
    assert [w["t"] for w in r1["worst"]] == [1.0, 3.0, 2.0]
    assert r1["worst"][0]["V"] == pytest.approx(-5.0)
    r2 = evaluate_table(tables[1], [d], speeds=(10.0,))
    # V(h=2): 0 (not safe: V > 0 is required), -15, -12, -8
    assert r2["n_safe"] == 0 and r2["n_unsafe"] == 4 and r2["fraction_safe"] == 0.0


def test_report_and_figure(tables, tmp_path):
    d = _data()
    rep = overlay_report(tables, [d], speeds=(5.0, 10.0, 20.0))
    assert rep["data"][0]["no_lead_or_invalid"] == 2
    assert len(rep["tables"]) == 2
    png = plot_overlay(tables, [d], tmp_path / "o.png", speeds=(5.0, 10.0, 20.0, 40.0))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_cli_with_decoded_series_and_drive_csv(tables, tmp_path, shared_data, capsys):
    paths = []
    for t, name in zip(tables, ("a", "b")):
        paths.append(str(t.save(tmp_path / f"{name}.npz")))
    drive = shared_data / "rav4_drive_2020-07-26_1hz.csv"
    assert logs_main(["decode", str(drive), "-o", str(tmp_path / "drive.npz")]) == 0
    rc = logs_main(["overlay", str(tmp_path / "drive.npz"), str(drive), "--table", paths[0], "--table", paths[1],
                    "-o", str(tmp_path / "ov.png"), "--json", str(tmp_path / "ov.json"), "--speeds", "10", "20"])
    assert rc == 0
    rep = json.loads((tmp_path / "ov.json").read_text())
    assert [b["speed"] for b in rep["tables"][0]["bands"]] == [10.0, 20.0]
    # the same drive twice: every count is even, and the figures agree with a direct evaluation
    raw = np.genfromtxt(drive, delimiter=",", names=True)
    ok = np.isfinite(raw["lead_gap_m"]) & np.isfinite(raw["rel_speed_mps"])
    v = tables[0].interpolate(raw["lead_gap_m"][ok], raw["rel_speed_mps"][ok], raw["ego_speed_mps"][ok])
    t0 = rep["tables"][0]
    assert t0["n"] == 2 * ok.sum() and t0["n_safe"] == 2 * int((v > 0).sum())
    assert t0["n_off_grid"] == 2 * int(np.isnan(v).sum())
    out = capsys.readouterr().out
    assert "inside the safe set" in out and "off the grid" in out
    assert (tmp_path / "ov.png").is_file()


def test_cli_errors_name_the_problem(tmp_path, capsys):
    bad = tmp_path / "t.npz"
    bad.write_bytes(b"not a table")
    d = tmp_path / "d.csv"
    d.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps,ego_accel_mps2\n0,10,20,0,0\n")
    assert logs_main(["overlay", str(d), "--table", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "t.npz" in err and "not a safety table" in err and "a text file" in err
    good = str(_table(1.0, "paper").save(tmp_path / "g.npz"))
    raw = tmp_path / "r.log"
    raw.write_text("(1.0) can0 0C0#0011\n")
    assert logs_main(["overlay", str(raw), "--table", good, "-o", str(tmp_path / "x.png")]) == 2
    assert "r.log" in capsys.readouterr().err and not (tmp_path / "x.png").exists()


def test_shipped_tables_on_the_real_drives(shared_data):
    """The study's finding on both drives: all points inside the original FollowerStopper's distance
    safe set; for the modified one (headway), every point outside already has headway < h."""
    from fs_ecu.logs.overlay import load_data
    from fs_ecu.model.table import default_table_path

    paths = {n: default_table_path(n) for n in ("paper", "original_distance")}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        pytest.skip(f"shipped tables not built yet: {missing}")
    data = load_data(sorted(shared_data.glob("rav4_drive_*_1hz.csv")))
    assert sum(d.gap.size for d in data) > 1000
    dist = evaluate_table(SafetyTable.load(paths["original_distance"]), data)
    assert dist["n_off_grid"] == 0 and dist["fraction_safe"] == 1.0
    paper = SafetyTable.load(paths["paper"])
    rep = evaluate_table(paper, data, worst=50)
    assert rep["n_off_grid"] == 0 and rep["fraction_safe"] > 0.99
    h = paper.meta["criterion"]["h"]
    outside = [w for w in rep["worst"] if w["V"] <= 0]
    assert len(outside) == rep["n_unsafe"]
    assert all(w["gap"] - h * w["ego_speed"] < 0 for w in outside)
