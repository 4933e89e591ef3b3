"""fs-reach data-fractions on the real drives (../shared/data; skipped when absent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fs_ecu.model.table import SafetyTable, default_table_path
from offline_reach.cli import EXIT_OK, main
from offline_reach.data.fractions import DataError, fractions, load_drive

DRIVES = ("rav4_drive_2020-07-08_1hz.csv", "rav4_drive_2020-07-26_1hz.csv")
SHIPPED = ("original_distance", "original_headway", "paper")


def _shipped(name: str) -> SafetyTable:
    path = default_table_path(name)
    if not path.exists():
        pytest.skip(f"shipped table {path} not built yet")
    return SafetyTable.load(path)


def test_drive_loader_keeps_only_rows_with_a_lead(shared_data):
    for name in DRIVES:
        d = load_drive(shared_data / name)
        assert 0 < d.n < d.rows_total
        assert np.all(np.isfinite(d.gap)) and np.all(np.isfinite(d.rel_speed)) and np.all(d.gap > 0)
        raw = (shared_data / name).read_text().splitlines()[1:]
        assert d.n == sum(1 for line in raw if line.split(",")[2].strip())


def test_loader_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,speed\n0,1\n")
    with pytest.raises(DataError, match="missing columns"):
        load_drive(bad)
    with pytest.raises(DataError, match="no such driving-data file"):
        load_drive(tmp_path / "none.csv")


def test_fractions_on_the_real_drives(shared_data, tmp_path, capsys):
    drives = [load_drive(shared_data / n) for n in DRIVES]
    for name in SHIPPED:
        table = _shipped(name)
        f = fractions(table, drives)
        assert f.n_states == sum(d.n for d in drives)
        assert f.n_inside + f.n_outside + f.n_off_grid == f.n_states
        g = np.concatenate([d.gap for d in drives])
        r = np.concatenate([d.rel_speed for d in drives])
        e = np.concatenate([d.ego_speed for d in drives])
        v = table.interpolate(g, r, e)
        assert f.n_off_grid == int(np.isnan(v).sum())     # off-grid never counted as safe
        assert f.n_inside == int((v > 0).sum())
        # a sound table is below the target: a state already violating l is never inside
        crit = table.meta["criterion"]
        target = g - crit["h"] * e
        assert not np.any((target <= 0) & (v > 0))
    out = tmp_path / "fr.json"
    assert main(["data-fractions", "--data-dir", str(shared_data), "--json", str(out)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "inside (V>0)" in text and "original_headway.npz" in text
    rows = json.loads(out.read_text())
    assert [r["n_states"] for r in rows] == [sum(d.n for d in drives)] * 3
