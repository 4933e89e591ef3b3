"""fs-reach's failure paths: bad input before any work, one line, no file touched; Ctrl-C 130."""

from __future__ import annotations

from pathlib import Path

from cli_failure_helpers import ROOT, assert_interrupted, assert_one_line, checksums, interrupt, run_module
from offline_reach.cli import main
from reach_b2_helpers import target_table


def _rc_err(capsys, *argv: str) -> tuple[int, str]:
    rc = main(list(argv))
    return rc, capsys.readouterr().err


def test_bad_input_is_one_line_exit_2_and_touches_nothing(tmp_path, capsys) -> None:
    text = tmp_path / "t.npz"
    text.write_text("gap,rel_speed,ego_speed\n1,2,3\n")
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes((ROOT / "fs_ecu" / "tables" / "paper.npz").read_bytes()[:3000])
    header = tmp_path / "h.csv"
    header.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n")
    no_lead = tmp_path / "nolead.csv"
    no_lead.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n0,10,,\n1,10,,\n")
    old = tmp_path / "old.json"
    old.write_text("{}\n")
    before = checksums(tmp_path)
    missing = str(tmp_path / "nonexistent" / "x")
    cases = [
        (["verify", str(text)], "not a safety table"),
        (["verify", str(trunc)], "truncated or corrupt"),
        (["verify", "paper", "--json", missing + ".json"], "does not exist"),
        (["verify", "paper", "--samples", "0"], "--samples"),
        (["show", "paper", "-o", missing + ".png"], "does not exist"),
        (["show", "paper", "-o", str(tmp_path / "x.txt")], "expected a .png"),
        (["export", "paper", "-o", str(tmp_path)], "is a folder"),
        (["data-fractions", "--data", str(header)], "no data rows"),
        (["data-fractions", "--data", str(no_lead)], "no state with a lead"),
        (["build", "paper", "-o", missing + ".npz"], "does not exist"),
        (["build", "papr", "-o", str(tmp_path / "t2.npz")], "cannot use reach config"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, f"fs-reach {argv[0]}: error: ", needle)
        assert "nan%" not in capsys.readouterr().out
    assert checksums(tmp_path) == before


def test_verify_says_how_long_it_takes_and_quick_is_small(tmp_path, capsys) -> None:
    table = target_table().save(tmp_path / "t.npz")
    assert main(["verify", str(table), "--quick", "--dt", "0.05"]) in (0, 1)
    err = capsys.readouterr().err
    assert "verify expected: verification 3,000 samples about" in err and "--quick" in err


def test_verify_ctrl_c_is_exit_130_and_writes_no_json(tmp_path) -> None:
    rc, rest = interrupt("offline_reach.cli", "verify", "paper", "--json", str(tmp_path / "rep.json"), cwd=tmp_path,
                         ready="verify [")
    assert_interrupted(rc, rest, "fs-reach verify: ")
    assert list(tmp_path.iterdir()) == []


def test_bad_input_through_the_console_entry(tmp_path) -> None:
    proc = run_module("offline_reach.cli", "verify", str(tmp_path / "none.npz"), cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line(proc.stderr, "fs-reach verify: error: ", "no such table file")


# ------------------------------------------------- garbage inputs, bad numbers
GARBAGE = bytes(range(256)) * 16


def test_garbage_configs_bad_axes_and_wrong_suffixes_are_one_line_exit_2(tmp_path, capsys) -> None:
    junk = tmp_path / "junk.yaml"
    junk.write_bytes(GARBAGE)
    before = checksums(tmp_path)
    cases = [
        (["build", str(junk), "-o", str(tmp_path / "t.npz")], "not a YAML text file"),
        (["sweep", str(junk), "-o", str(tmp_path / "sw")], "not a YAML text file"),
        (["show", "paper", "-o", str(tmp_path / "s.png"), "--gap-max", "nan"], "--gap-max"),
        (["show", "paper", "-o", str(tmp_path / "s.png"), "--gap-max", "-10"], "--gap-max"),
        (["export", "paper", "-o", str(tmp_path / "x.png")], "expected a .h file"),
        (["sweep", "headway", "-o", str(tmp_path / "sw"), "--scheduler", "nonsense://x"],
         "not a dask scheduler address"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, *argv)
        assert rc == 2, (argv, err)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert_one_line(lines[-1], f"fs-reach {argv[0]}: error: ", needle)   # a sweep says its plan first
        assert "Traceback" not in err
    assert checksums(tmp_path) == before and not (tmp_path / "sw").exists()


def test_a_full_disk_on_export_is_one_line_exit_1_and_keeps_the_old_header(tmp_path, capsys, monkeypatch) -> None:
    import errno
    import os

    old = tmp_path / "t.h"
    old.write_text("/* an earlier export */\n")
    before = checksums(tmp_path)

    def full(fd: int) -> None:   # the data reaches the disk at fsync: there it does not fit
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    rc, err = _rc_err(capsys, "export", "paper", "-o", str(old))
    assert rc == 1
    assert_one_line(err, "fs-reach export: error: ", f"No space left on device: {old}")
    assert checksums(tmp_path) == before              # no temp file beside it, the old header intact


def test_version(capsys) -> None:
    import pytest
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("fs-reach ")


def test_build_sigterm_is_one_line_exit_143_and_writes_nothing(tmp_path) -> None:
    import signal
    rc, rest = interrupt("offline_reach.cli", "build", "paper", "-o", str(tmp_path / "t.npz"), cwd=tmp_path,
                         ready="expected", sig=signal.SIGTERM)
    assert_interrupted(rc, rest, "fs-reach build: ", terminated=True)
    assert list(tmp_path.iterdir()) == []


TINY_SWEEP = """\
name: tiny
base: paper
grid: {gap: [0, 160, 13], rel_speed: [-20, 15, 9], ego_speed: [0, 35, 9]}
horizon_s: 2.0
build: {verify_samples: 300, samples_per_round: 300}
axes:
  controller.h.0: [0.2, 0.3, 0.4, 0.5]
"""


def _sweep_ctrl_c(tmp_path: Path, out: Path, when: str) -> tuple[int, str]:
    """Start a sweep in its own process group, Ctrl-C it (the group, as a terminal does) once `when` files exist."""
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "spec.yaml"
    spec.write_text(TINY_SWEEP, encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-m", "offline_reach.cli", "sweep", str(spec), "-o", str(out),
                             "--workers", "1", "--data-dir", str(tmp_path / "none"), "--no-plots", "-q"],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240
        while not (list((out / "points").glob(when)) if (out / "points").is_dir() else []):
            assert proc.poll() is None and time.monotonic() < deadline, f"the sweep ended before {when}"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.stderr is not None
        err = proc.stderr.read()
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return rc, err


def test_sweep_ctrl_c_keeps_only_finished_points_and_says_so(tmp_path) -> None:
    import pytest
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    points = out / "points"
    # at the first table: that point is unfinished (its JSON is written last), so nothing is kept
    rc, err = _sweep_ctrl_c(tmp_path, out, "*.npz")
    line = assert_interrupted(rc, err, "fs-reach sweep: ")
    if not (points.is_dir() and list(points.glob("*.json"))):
        assert "no output file was written" in line and not out.exists(), line
    # at the first finished point (of a new sweep): it is kept, and the line says so
    out = tmp_path / "out2"
    points = out / "points"
    rc, err = _sweep_ctrl_c(tmp_path, out, "*.json")
    line = assert_interrupted(rc, err, "fs-reach sweep: ")
    tables, records = {p.stem for p in points.glob("*.npz")}, {p.stem for p in points.glob("*.json")}
    assert records and tables <= records                        # no table of an unfinished point
    assert not list(points.glob(".*"))                          # no temp file
    assert f"{len(records)} finished point(s) kept in {points}" in line and "resumes" in line, line
