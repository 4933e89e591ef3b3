"""fs-hil's failure paths: checked before any simulation, one line, --out whole or untouched."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cli_failure_helpers import ROOT, assert_interrupted, assert_one_line, checksums, interrupt, run_module
from decode_helpers import fs_drive, write_log
from hil.cli import main

SHORT = "hard_brake@0:4"     # a few simulated seconds


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A folder with an earlier report and a recording that no failure may touch."""
    old = tmp_path / "old_report"
    old.mkdir()
    (old / "metrics.json").write_text('{"earlier": true}\n')
    (old / "overview.png").write_bytes(b"\x89PNG stale")
    (tmp_path / "drive.asc").write_text("an earlier recording\n")
    return tmp_path


def _rc_err(capsys, *argv: str) -> tuple[int, str]:
    rc = main(list(argv))
    return rc, capsys.readouterr().err


def test_bad_input_fails_before_any_simulation(work, capsys) -> None:
    trunc = work / "trunc.npz"
    trunc.write_bytes((ROOT / "fs_ecu" / "tables" / "paper.npz").read_bytes()[:3000])
    text = work / "text.npz"
    text.write_text("gap,rel_speed,ego_speed\n")
    bad_yaml = work / "bad.yaml"
    bad_yaml.write_text("controller: [\n")
    wrong = work / "wrong.csv"
    wrong.write_text("a,b,c\n1,2,3\n")
    empty = work / "empty.csv"
    empty.write_text("")
    header = work / "header.csv"
    header.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n")
    foreign = work / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("keep me\n")
    out = ["--out", str(work / "old_report")]
    before = checksums(work)
    cases = [
        (["replay", SHORT, "--out", "/proc/nope/h"], "does not exist"),
        (["replay", SHORT, "--config", "papr", *out], "no such profile"),
        (["replay", SHORT, "--table", str(trunc), *out], "truncated or corrupt"),
        (["replay", SHORT, "--table", str(text), *out], "not a safety table"),
        (["replay", SHORT, "--original-table", str(text), *out], "not a safety table"),
        (["replay", SHORT, "--config", str(bad_yaml), *out], "not valid YAML"),
        (["replay", str(wrong), *out], "expected a drive CSV"),
        (["replay", str(empty), *out], "the file is empty"),
        (["replay", str(header), *out], "no data rows"),
        (["replay", SHORT, "--out", str(foreign)], "an earlier run did not write"),
        (["replay", SHORT, "--out", str(work / "drive.asc")], "is a file"),
        (["replay", SHORT, *out, "--log", str(work / "drive.asc")], "--overwrite"),
        (["replay", SHORT, *out, "--log", str(work / "old_report" / "x.asc"), "--overwrite"], "inside --out"),
        (["replay", SHORT, *out, "--log", str(work / "x.foo")], "no writer"),
        (["play", str(empty)], "the file is empty"),
        (["play", str(work / "drive.asc"), "--speed", "-1"], "--speed"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, f"fs-hil {argv[0]}: error: ", needle)   # one line: no progress, no simulation
    assert checksums(work) == before
    assert not Path("/proc/nope").exists()


def test_bus_that_cannot_open_is_exit_1(tmp_path, capsys) -> None:
    log = write_log(fs_drive(duration=0.5).messages, tmp_path / "p.log")
    rc, err = _rc_err(capsys, "play", str(log), "--interface", "socketcan", "--channel", "fshil_nonexist0")
    assert rc == 1
    assert_one_line(err, "fs-hil play: error: ", "cannot open the CAN bus")


def test_out_is_replaced_as_a_whole_and_columns_are_named_for_what_ran(work, capsys) -> None:
    out = work / "old_report"
    assert main(["replay", SHORT, "--config", "original_distance", "--original", "none", "--no-plots",
                 "--out", str(out), "-q"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.txt"]   # no stale PNG beside it
    columns = json.loads((out / "metrics.json").read_text())["columns"]
    assert list(columns) == ["human", "tested_fs"]        # not "modified_fs": h = 0 is the original controller
    assert "tested_fs" in capsys.readouterr().out
    assert not [p for p in work.iterdir() if p.name.startswith(".old_report")]   # no temp folders left


def test_replay_ctrl_c_leaves_the_old_report(work) -> None:
    before = checksums(work)
    rc, rest = interrupt("hil.cli", "replay", "demo", "--out", str(work / "old_report"), cwd=work, ready="t = ")
    assert_interrupted(rc, rest, "fs-hil replay: ")
    assert checksums(work) == before
    assert not [p for p in work.iterdir() if p.name.startswith(".old_report")]


def test_play_ctrl_c(tmp_path) -> None:
    log = write_log(fs_drive(duration=30.0, corrupt=False).messages, tmp_path / "p.log")
    rc, rest = interrupt("hil.cli", "play", str(log), cwd=tmp_path, ready="playing")
    assert_interrupted(rc, rest, "fs-hil play: ")


def test_bad_input_through_the_console_entry(tmp_path) -> None:
    proc = run_module("hil.cli", "replay", "--config", "papr", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line(proc.stderr, "fs-hil replay: error: ", "no such profile")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------- garbage inputs, bad numbers
GARBAGE = bytes(range(256)) * 16


def test_garbage_logs_absurd_values_and_bad_numbers_are_refused_before_work(work, capsys) -> None:
    junk_blf = work / "junk.blf"
    junk_blf.write_bytes(GARBAGE)
    junk_yaml = work / "junk.yaml"
    junk_yaml.write_bytes(GARBAGE)
    huge = work / "huge.csv"   # finite numbers, but no car drives or sees them
    huge.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n"
                    + "".join(f"{i},{1e308 if i == 5 else 10},30,0\n" for i in range(20)))
    log = write_log(fs_drive(duration=0.5).messages, work / "p.log")
    out = ["--out", str(work / "old_report")]
    rav4 = ["--vehicle", "toyota_rav4_tss2"]
    before = checksums(work)
    cases = [
        (["replay", str(junk_blf), *out], "not a readable CAN log"),
        (["replay", SHORT, "--config", str(junk_yaml), *out], "not a YAML text file"),
        (["replay", str(huge), *out], "ego_speed beyond"),
        (["replay", SHORT, *rav4, "--driver-brake", "-10", *out], "driver brake time must be >= 0"),
        (["replay", SHORT, *rav4, "--driver-cancel", "nan", *out], "driver cancel time"),
        (["play", str(junk_blf)], "not a readable CAN log"),
        (["play", str(log), "--speed", "nan"], "--speed"),
        (["play", str(log), "--max-gap", "-1"], "--max-gap"),
        (["play", str(log), "--bitrate", "-5"], "--bitrate"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, f"fs-hil {argv[0]}: error: ", needle)
    assert checksums(work) == before


def test_replay_takes_a_shipped_table_by_name(work, capsys) -> None:
    out = work / "named"
    assert main(["replay", SHORT, "--table", "paper", "--original", "none", "--no-plots", "--out", str(out),
                 "-q"]) == 0
    assert (out / "metrics.json").is_file()


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("fs-hil ")


def test_replay_sigterm_is_one_line_exit_143_and_leaves_the_old_report(work) -> None:
    import signal
    before = checksums(work)
    rc, rest = interrupt("hil.cli", "replay", "demo", "--out", str(work / "old_report"), cwd=work, ready="t = ",
                         sig=signal.SIGTERM)
    assert_interrupted(rc, rest, "fs-hil replay: ", terminated=True)
    assert checksums(work) == before
    assert not [p for p in work.iterdir() if p.name.startswith(".old_report")]
