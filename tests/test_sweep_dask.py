"""`fs-reach sweep`: specs, a 4-point sweep on a 2-worker LocalCluster, failures, resume after a kill."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from fs_ecu.ecu.guard import Guard
from fs_ecu.model.config import ConfigError
from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import BIT_FS, BIT_W, config_of_table, read_certificate
from offline_reach.sweep.run import pending_points, run_sweep
from offline_reach.sweep.point import CERT_KEYS, point_paths
from offline_reach.sweep.plots import pareto_front
from offline_reach.sweep.spec import load_sweep_spec, sweep_spec_from_mapping

pytest.importorskip("distributed")

TINY = """\
name: tiny
base: paper
grid: {gap: [0, 160, 13], rel_speed: [-20, 15, 9], ego_speed: [0, 35, 9]}
horizon_s: 2.0
build: {verify_samples: 300, samples_per_round: 300}
axes:
  controller.h.0: [0.2, 0.4]
  controller.h.1: {offset_from: controller.h.0, values: [0.8, 1.0]}
"""


def _spec(tmp_path: Path, text: str = TINY) -> Path:
    p = tmp_path / "spec.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def _drive_dir(tmp_path: Path) -> Path:
    """One short synthetic drive: the ego at 12.5 m/s behind a lead swinging between 10 and 15 m/s."""
    d = tmp_path / "data"
    d.mkdir()
    t = np.arange(0.0, 60.0, 1.0)
    lead = 12.5 + 2.5 * np.cos(2 * np.pi * t / 30.0)
    ego = np.full_like(t, 12.5)
    gap = 25.0 + np.cumsum(lead - ego)
    with open(d / "synthetic_1hz.csv", "w", encoding="utf-8") as fh:
        fh.write("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps,ego_accel_mps2\n")
        for row in zip(t, ego, gap, lead - ego, np.zeros_like(t)):
            fh.write(",".join(f"{x:.3f}" for x in row) + "\n")
    return d


def test_spec_axes_ranges_offsets_and_errors(tmp_path: Path) -> None:
    spec = load_sweep_spec(_spec(tmp_path, TINY + "  disturbance.d_min: {start: -4.5, stop: -2.5, num: 3}\n"))
    pts = spec.points()
    assert len(pts) == 2 * 2 * 3
    hs = {tuple(p.blocks["controller"]["h"]) for p in pts}
    assert (0.4, 1.4, 1.8) in hs and (0.2, 1.0, 1.8) in hs          # h2 = h1 + offset; h3 from the base
    assert {p.blocks["disturbance"]["d_min"] for p in pts} == {-4.5, -3.5, -2.5}
    assert len({p.key for p in pts}) == len(pts)
    # the paper's design, reached through offsets, is named exactly like the shipped paper table
    paper = load_sweep_spec(_spec(tmp_path, TINY.replace("values: [0.8, 1.0]", "values: [0.8]")))
    p04 = [p for p in paper.points() if p.blocks["controller"]["h"] == [0.4, 1.2, 1.8]]
    assert SafetyTable.load(resolve_table("paper")).meta["params_sha256"].startswith(p04[0].key)
    assert spec.base.grid.n == (13, 9, 9) and spec.base.horizon_s == 2.0
    for bad in ("axes: {controller.nope: [1]}", "axes: {engine.h: [1]}",
                "axes: {controller.h.1: {offset_from: controller.h.0, values: [1]}}", "axes: {controller.r: []}"):
        with pytest.raises(ConfigError):
            sweep_spec_from_mapping({"base": "paper", **yaml.safe_load(bad)}, "t.yaml")


def test_pareto_front_keeps_the_undominated() -> None:
    x, y = [1.0, 2.0, 3.0, 2.5, 1.5], [0.5, 0.8, 0.9, 0.7, 0.4]
    assert sorted(pareto_front(x, y, "min")) == [0, 1, 2]
    assert sorted(pareto_front(x, y, "max")) == [2]


def test_four_points_on_a_two_worker_local_cluster(tmp_path: Path) -> None:
    spec = load_sweep_spec(_spec(tmp_path))
    out = tmp_path / "out"
    said: list[str] = []
    res = run_sweep(spec, out, data_dir=_drive_dir(tmp_path), workers=2, quiet=True, say=said.append)
    assert any("dashboard: http" in s for s in said)
    assert len(res.records) == 4 and not res.failed and len(res.computed) == 4
    pids = {r["pid"] for r in res.records}
    assert len(pids) == 2 and os.getpid() not in pids                  # the work ran on both workers
    for r in res.records:
        table = SafetyTable.load(out / "points" / r["table"])
        assert table.meta["params_sha256"].startswith(r["key"])       # named by the tables' params hash
        assert list(table.meta["controller"]["h"]) == r["blocks"]["controller"]["h"]
        assert r["verified"] and r["n_false_safe"] == 0
        assert 0.0 < r["safe_share"] < 1.0 and 0.0 <= r["data_inside"] <= 1.0
        assert r["hil"]["rms_jerk_mps3"] is not None and r["hil"]["collisions"] == 0
        _assert_certificate(r, table)
    rows = list(csv.DictReader(open(res.summary, encoding="utf-8")))
    assert {row["key"] for row in rows} == {r["key"] for r in res.records}
    for row in rows:                                                  # the certificate's figures are columns
        assert all(row[k] != "" for k in CERT_KEYS) and 0.0 <= float(row["cert_in_W"]) <= 1.0
    assert {p.name for p in res.plots} == {"pareto.png", "slices.png"}
    again = run_sweep(spec, out, data_dir=None, workers=2, quiet=True, plots=False, say=said.append)
    assert again.computed == [] and sorted(again.skipped) == sorted(r["key"] for r in res.records)


def _assert_certificate(r: dict, table: SafetyTable) -> None:
    """The point's certificate: stored in its npz, bound to its table, the figures those of the mask."""
    guard = Guard(config_of_table(table), table, fallback_table=None)
    assert r["hil_certified"] and guard.certificate is not None      # the replay's guard reads it
    cert = read_certificate(table)                                   # refused on another loop or grid
    assert cert.shape == tuple(n - 1 for n in table.value.shape)
    cov = cert.coverage(table)                                        # recomputed from the stored mask
    assert r["cert_in_W"] == pytest.approx(cov["in_W"]) and r["cert_fs_allowed"] == pytest.approx(cov["fs_allowed"])
    for k in ("cert_in_W", "cert_fs_allowed", "cert_data_in_W", "cert_data_fs"):
        assert 0.0 <= r[k] <= 1.0, (k, r[k])
    assert r["cert_fs_allowed"] <= r["cert_in_W"] and r["cert_data_fs"] <= r["cert_data_in_W"]
    assert r["cert_W_outside_hj"] >= 0.0 and r["cert_iterations"] >= 1 and r["cert_wall_s"] > 0.0
    fs, w = (cert.mask & BIT_FS) > 0, (cert.mask & BIT_W) > 0
    assert not (fs & ~w).any()                                        # FS allowed only inside W
    assert r["certificate"]["cells"]["W"] == int(w.sum()) > 0


def test_a_failed_point_is_recorded_and_the_rest_go_on(tmp_path: Path) -> None:
    text = TINY.replace("controller.h.1: {offset_from: controller.h.0, values: [0.8, 1.0]}",
                        "controller.h.1: [0.1, 1.0]")                 # h2 = 0.1 < h1: not a valid design
    spec = load_sweep_spec(_spec(tmp_path, text))
    res = run_sweep(spec, tmp_path / "out", data_dir=None, workers=1, quiet=True, plots=False, say=lambda s: None)
    bad = [r for r in res.records if r["status"] == "failed"]
    assert len(bad) == 2 and all("h must be non-decreasing" in r["error"] for r in bad)
    assert len([r for r in res.records if r["status"] == "ok"]) == 2
    assert any("no real drives" in n for r in res.records if r["status"] == "ok" for n in r["notes"])


def test_a_point_made_without_the_certificate_is_computed_again(tmp_path: Path) -> None:
    """Records of an older version (settings without the certificate's method) or of a sweep with
    build.certify false do not count as done: their replays ran without the certified guard."""
    spec = load_sweep_spec(_spec(tmp_path))
    out = tmp_path / "out"
    (out / "points").mkdir(parents=True)
    old, same = spec.points()[:2]
    settings = spec.settings_meta()
    assert settings["certify"] and settings["build"]["certify"] is True
    legacy = {k: v for k, v in settings.items() if k != "certify"}
    legacy["build"] = {k: v for k, v in settings["build"].items() if k != "certify"}
    for point, s in ((old, legacy), (same, settings)):
        point_paths(out, point.key)[1].write_text(json.dumps({"key": point.key, "status": "ok", "settings": s}))
    todo, done = pending_points(spec, out)
    assert done == [same.key] and old.key in {p.key for p in todo}
    uncertified = load_sweep_spec(_spec(tmp_path, TINY.replace("samples_per_round: 300}",
                                                               "samples_per_round: 300, certify: false}")))
    assert uncertified.settings_meta()["certify"] is None
    assert pending_points(uncertified, out)[1] == []                  # certified records are not its points
    with pytest.raises(ConfigError, match="build.certify"):
        load_sweep_spec(_spec(tmp_path, TINY.replace("samples_per_round: 300}", "samples_per_round: 300, certify: 1}")))


def test_resume_after_kill_computes_no_point_twice(tmp_path: Path) -> None:
    spec_path = _spec(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "offline_reach.cli", "sweep", str(spec_path), "-o", str(out), "--workers", "1",
           "--data-dir", str(tmp_path / "none"), "--no-plots", "-q"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while not (list((out / "points").glob("*.json")) if (out / "points").is_dir() else []):
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before a point was done"
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)   # the CLI, its LocalCluster's nanny and worker: one session
        proc.wait()
    first = {p.stem: json.loads(p.read_text()) for p in (out / "points").glob("*.json")}
    assert 1 <= len(first) < 4
    spec = load_sweep_spec(spec_path)
    todo, done = pending_points(spec, out)
    assert sorted(done) == sorted(first) and len(todo) == 4 - len(first)
    res = run_sweep(spec, out, data_dir=None, workers=1, quiet=True, plots=False, say=lambda s: None)
    assert sorted(res.skipped) == sorted(first)
    assert not set(res.computed) & set(first)                       # no point computed twice
    assert len(res.records) == 4 and not res.failed
    for key, rec in first.items():                                  # the first run's records are untouched
        assert json.loads((out / "points" / f"{key}.json").read_text())["run_id"] == rec["run_id"]
    assert len({r["run_id"] for r in res.records}) == 2
