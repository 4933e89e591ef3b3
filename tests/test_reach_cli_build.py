"""fs-reach build: solve + tighten + verify + atomic write; Ctrl-C leaves no table."""

from __future__ import annotations

from pathlib import Path

import pytest

from fs_ecu.model.table import SafetyTable
from offline_reach.tables.build import BuildSettings, build_table
from offline_reach.cli import EXIT_INTERRUPTED, EXIT_OK, main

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
    result = build_table(str(tiny_config), out, BuildSettings(verify_samples=1500, samples_per_round=1500), quiet=True)
    assert result.written and result.passed and out.exists()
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
        if label.startswith("sim"):          # the tightening's simulation (the solve reports "t=...")
            calls.append(frac)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_table(str(tiny_config), out, BuildSettings(verify_samples=200, samples_per_round=200), quiet=True,
                    progress=interrupt)
    assert not out.exists()
    assert list(tmp_path.glob(".tiny.npz.*")) == []   # no temp file left either


def test_ctrl_c_keeps_the_previous_table(tiny_config, tmp_path, monkeypatch, capsys):
    # an existing table survives an interrupted rebuild (atomic replace), and the CLI exits 130
    out = tmp_path / "tiny.npz"
    from reach_b2_helpers import target_table
    target_table().save(out)
    before = out.read_bytes()

    import offline_reach.tables.build as build

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(build, "tighten_table", boom)
    assert main(["build", str(tiny_config), "-o", str(out), "-q"]) == EXIT_INTERRUPTED
    assert "interrupted (Ctrl-C); no output file was written" in capsys.readouterr().err
    assert out.read_bytes() == before


def test_build_refuses_the_both_brake_config(tmp_path, capsys):
    assert main(["build", "both_brake", "-o", str(tmp_path / "bb.npz"), "-q"]) == 2
    assert "only closed_loop" in capsys.readouterr().err


def test_reusing_a_saved_solve_gives_the_same_tightened_table(tiny_config, tmp_path):
    hj = tmp_path / "tiny_hj.npz"
    a = build_table(str(tiny_config), tmp_path / "a.npz", BuildSettings(verify_samples=0, samples_per_round=300),
                    quiet=True, save_hj=hj).table
    raw = SafetyTable.load(hj)
    assert "soundness" not in raw.meta and (a.value <= raw.value).all()
    b = build_table(str(tiny_config), tmp_path / "b.npz", BuildSettings(verify_samples=0, samples_per_round=300),
                    quiet=True, from_hj=hj).table
    assert (a.value == b.value).all()
    with pytest.raises(Exception, match="not a raw solve"):
        build_table(str(tiny_config), tmp_path / "c.npz", BuildSettings(verify_samples=0), quiet=True,
                    from_hj=tmp_path / "a.npz")


def test_build_result_reports_steps_messages_and_a_failed_verification(tiny_config, tmp_path):
    """A deliberately overstated raw solve fails verification: BuildResult says so, nothing is written."""
    import numpy as np

    from offline_reach.tables.build import BuildResult

    hj = tmp_path / "tiny_hj.npz"
    said: list[str] = []
    ok = build_table(str(tiny_config), tmp_path / "ok.npz", BuildSettings(verify_samples=300, samples_per_round=300),
                     quiet=True, save_hj=hj, say=said.append)
    assert isinstance(ok, BuildResult) and ok.written and ok.passed and ok.out == tmp_path / "ok.npz"
    assert set(ok.steps_wall_s) == {"solve", "tighten", "verify"} and all(v >= 0 for v in ok.steps_wall_s.values())
    assert said == ok.messages
    assert ok.messages[1].startswith("[build] expected: tightening 300 samples about")
    assert ok.messages[-1].startswith(f"[build] wrote {tmp_path / 'ok.npz'}")
    assert ok.verification is not None and ok.verification["n_samples"] >= 300
    assert ok.table.meta["build"]["steps_wall_s"].keys() == ok.steps_wall_s.keys()

    raw = SafetyTable.load(hj)
    high = tmp_path / "high_hj.npz"
    SafetyTable(raw.gap, raw.rel_speed, raw.ego_speed, raw.value + np.float32(5.0), raw.meta).save(high)
    bad = build_table(str(tiny_config), tmp_path / "bad.npz", BuildSettings(tighten=False, verify_samples=300),
                      quiet=True, from_hj=high)
    assert not bad.passed and not bad.written and not (tmp_path / "bad.npz").exists()
    assert bad.verification["n_false_safe"] > 0 and "tighten" not in bad.steps_wall_s
    assert "verification FAILED" in bad.messages[-1]
    kept = build_table(str(tiny_config), tmp_path / "kept.npz",
                       BuildSettings(tighten=False, verify_samples=300, keep_failed=True), quiet=True, from_hj=high)
    assert kept.written and not kept.passed and (tmp_path / "kept.npz").exists()


def test_cli_build_prints_the_result_and_is_silent_with_q(tiny_config, tmp_path, capsys):
    out = tmp_path / "tiny.npz"
    assert main(["build", str(tiny_config), "-o", str(out), "--verify-samples", "300", "--samples-per-round", "300",
                 "-q"]) == EXIT_OK
    err = capsys.readouterr().err
    assert "[build] expected: tightening 300 samples" in err and f"[build] wrote {out}" in err
    assert "[build] solve [" not in err and "█" not in err     # no progress bar with -q
    assert main(["build", str(tiny_config), "-o", str(out), "--verify-samples", "300", "--samples-per-round",
                 "300"]) == EXIT_OK
    err = capsys.readouterr().err
    for bar in ("[build] solve [", "[build] tighten [", "[build] verify ["):
        assert bar in err and "100.0%" in err, bar


TINY_4D = """\
name: tiny4d
profile: paper
controller: fallback
grid:
  gap: [0.0, 40.0, 9]
  rel_speed: [-8.0, 8.0, 7]
  ego_speed: [0.0, 16.0, 7]
  ego_accel: [-5.3, 3.5, 7]
actuator: {tau_lo: 0.2, tau_hi: 0.6, dead_time_max: 0.1}
horizon_s: 1.0
"""


def test_a_saved_4d_solve_of_a_config_with_its_own_actuator_block_is_reused(tmp_path):
    """The config's actuator block (its profile has none) is the loop the saved solve covers: reusing it
    must compare with that interval, not with the profile's instant car."""
    spec = tmp_path / "tiny4d.yaml"
    spec.write_text(TINY_4D)
    hj = tmp_path / "tiny4d_hj.npz"
    fast = BuildSettings(tighten=False, verify_samples=0, certify=False)
    a = build_table(str(spec), tmp_path / "a.npz", fast, quiet=True, save_hj=hj).table
    b = build_table(str(spec), tmp_path / "b.npz", fast, quiet=True, from_hj=hj).table
    assert a.ndim == b.ndim == 4 and (a.value == b.value).all()
    assert b.actuator is not None and (b.actuator.tau_lo, b.actuator.tau_hi) == (0.2, 0.6)
