"""fs-reach CLI: clear messages and exit codes for bad input; verify / export / show commands."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from offline_reach.cli import EXIT_FAILED, EXIT_INPUT, EXIT_OK, main
from reach_b2_helpers import target_table

PROJECT = Path(__file__).resolve().parent.parent


def test_missing_table_is_a_clear_input_error(tmp_path, capsys):
    missing = tmp_path / "nope.npz"
    for argv in (["verify", str(missing)], ["show", str(missing), "-o", str(tmp_path / "f.png")],
                 ["export", str(missing), "--format", "c", "-o", str(tmp_path / "t.h")]):
        assert main(argv) == EXIT_INPUT
        err = capsys.readouterr().err
        assert "cannot use table" in err and "no such table file" in err and str(missing) in err
    assert not (tmp_path / "f.png").exists() and not (tmp_path / "t.h").exists()


def test_corrupt_and_truncated_tables_are_refused(tmp_path, capsys):
    good = target_table().save(tmp_path / "good.npz")
    data = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.npz").write_bytes(b"this is not a table")
    for name in ("trunc.npz", "junk.npz"):
        assert main(["verify", str(tmp_path / name), "--samples", "10"]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert "cannot use table" in err and name in err and "Traceback" not in err


def test_bad_arguments_exit_2_via_the_console_entry(tmp_path):
    def run(*a: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "offline_reach.cli", *a], capture_output=True,
                              text=True, cwd=PROJECT)
    r = run("verify")                                      # missing TABLE
    assert r.returncode == 2 and "usage" in r.stderr
    r = run("export", "x.npz", "--format", "rust", "-o", "x.h")
    assert r.returncode == 2 and "invalid choice" in r.stderr
    r = run("build", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "t.npz"))
    assert r.returncode == 2 and "cannot use reach config" in r.stderr
    assert not (tmp_path / "t.npz").exists()
    r = run("data-fractions", "--data", str(tmp_path / "missing.csv"))
    assert r.returncode == 2 and "no such driving-data file" in r.stderr


def test_verify_command_fails_an_overstated_table_and_writes_json(tmp_path, capsys):
    bad = target_table(offset=2.0).save(tmp_path / "bad.npz")
    out = tmp_path / "rep.json"
    assert main(["verify", str(bad), "--samples", "600", "--seed", "1", "--dt", "0.02", "-q",
                 "--json", str(out)]) == EXIT_FAILED
    text = capsys.readouterr().out
    assert "false-safe states" in text and "FAIL" in text
    rep = json.loads(out.read_text())
    assert rep["passed"] is False and rep["n_false_safe"] > 0 and rep["n_samples"] == 600

    ok = target_table(offset=-50.0).save(tmp_path / "ok.npz")
    assert main(["verify", str(ok), "--samples", "300", "--dt", "0.02", "-q"]) == EXIT_OK
    assert "PASS" in capsys.readouterr().out


def test_show_writes_a_png_and_export_writes_a_header(tmp_path):
    table = target_table(n=(13, 9, 9))
    path = table.save(tmp_path / "t.npz")
    png = tmp_path / "fig.png"
    assert main(["show", str(path), "-o", str(png)]) == EXIT_OK
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    hdr = tmp_path / "t.h"
    assert main(["export", str(path), "--format", "c", "-o", str(hdr)]) == EXIT_OK
    assert "fs_table_lookup" in hdr.read_text()
    assert main(["export", str(path), "-o", str(hdr), "--prefix", "9x"]) == EXIT_INPUT


def test_boundary_gap_of_a_distance_table_is_zero_gap():
    # l = gap: V > 0 exactly above gap 0, so the boundary gap is gap[0]..gap[1] everywhere
    from offline_reach.show.figure import boundary_gap
    t = target_table(profile="original_distance")
    gs = boundary_gap(t)
    assert np.all(gs >= t.gap[0]) and np.all(gs <= t.gap[1])
    th = target_table(profile="paper")   # l = gap - 0.4 ego: boundary at gap = 0.4 ego
    gh = boundary_gap(th)
    assert np.allclose(gh, 0.4 * th.ego_speed[None, :].repeat(th.rel_speed.size, 0), atol=1e-4)
