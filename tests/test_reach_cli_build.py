"""fs-reach build: solve + tighten + verify + atomic write; Ctrl-C leaves no table."""

from __future__ import annotations

from pathlib import Path

import pytest

from fs_ecu.model.table import SafetyTable
from offline_reach.cli import EXIT_INTERRUPTED, EXIT_OK, build_table, main

TINY = """\
name: tiny
profile: paper
controller: fs
system: closed_loop
grid:
  gap: [0.0, 40.0, 11]
  rel_speed: [-8.0, 8.0, 9]
  ego_speed: [0.0, 16.0, 9]
horizon_s: 1.5
scheme: weno5_rk3
dissipation: local
cfl: 0.75
"""


@pytest.fixture()
def tiny_config(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def test_build_writes_a_tightened_verified_table(tiny_config, tmp_path):
    out = tmp_path / "tiny.npz"
    table, verification, written = build_table(str(tiny_config), out, verify_samples=1500,
                                               samples_per_round=1500, quiet=True)
    assert written and out.exists()
    loaded = SafetyTable.load(out)
    meta = loaded.meta
    assert meta["soundness"]["method"].startswith("node_min_with_simulation")
    assert meta["verification"]["passed"] is True and meta["verification"]["n_false_safe"] == 0
    assert meta["verification"]["excess_max"] <= 0.05
    assert meta["build"]["tightened"] is True and "solve" in meta["build"]["steps_wall_s"]
    # tightened values never exceed the HJ solve's
    assert meta["soundness"]["margin_max_m"] >= meta["soundness"]["settings"]["floor"]


def test_ctrl_c_during_build_leaves_no_table(tiny_config, tmp_path):
    out = tmp_path / "tiny.npz"
    calls = []

    def interrupt(frac: float, label: str) -> None:
        calls.append(frac)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_table(str(tiny_config), out, verify_samples=200, samples_per_round=200, quiet=True,
                    progress=interrupt)
    assert not out.exists()
    assert list(tmp_path.glob(".tiny.npz.*")) == []   # no temp file left either


def test_ctrl_c_keeps_the_previous_table(tiny_config, tmp_path, monkeypatch, capsys):
    # an existing table survives an interrupted rebuild (atomic replace), and the CLI exits 130
    out = tmp_path / "tiny.npz"
    from reach_b2_helpers import target_table
    target_table().save(out)
    before = out.read_bytes()

    import offline_reach.soundness as soundness

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(soundness, "tighten_table", boom)
    assert main(["build", str(tiny_config), "-o", str(out), "-q"]) == EXIT_INTERRUPTED
    assert "interrupted (Ctrl-C); no output file was written" in capsys.readouterr().err
    assert out.read_bytes() == before


def test_build_refuses_the_both_brake_config(tmp_path, capsys):
    assert main(["build", "both_brake", "-o", str(tmp_path / "bb.npz"), "-q"]) == 2
    assert "only closed_loop" in capsys.readouterr().err


def test_reusing_a_saved_solve_gives_the_same_tightened_table(tiny_config, tmp_path):
    hj = tmp_path / "tiny_hj.npz"
    a, _, _ = build_table(str(tiny_config), tmp_path / "a.npz", verify_samples=0, samples_per_round=300,
                          quiet=True, save_hj=hj)
    raw = SafetyTable.load(hj)
    assert "soundness" not in raw.meta and (a.value <= raw.value).all()
    b, _, _ = build_table(str(tiny_config), tmp_path / "b.npz", verify_samples=0, samples_per_round=300,
                          quiet=True, from_hj=hj)
    assert (a.value == b.value).all()
    with pytest.raises(Exception, match="not a raw solve"):
        build_table(str(tiny_config), tmp_path / "c.npz", verify_samples=0, quiet=True, from_hj=tmp_path / "a.npz")
