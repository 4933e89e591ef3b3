"""fs-ecu's failure paths: exit codes, one line on stderr, no file created or changed."""

from __future__ import annotations

import stat
import uuid
from pathlib import Path

import pytest

from cli_failure_helpers import ROOT, assert_interrupted, assert_one_line, checksums, interrupt, run_module
from decode_helpers import fs_drive, write_log
from fs_ecu.cli import main


@pytest.fixture
def old_log(tmp_path: Path) -> Path:
    """An earlier recording that must survive every failed start."""
    p = tmp_path / "drive.asc"
    write_log(fs_drive(duration=2.0).messages, p)
    return p


def _rc_err(capsys, *argv: str) -> tuple[int, str]:
    rc = main(list(argv))
    return rc, capsys.readouterr().err


# ------------------------------------------------------------------ run --log
def test_existing_log_is_refused_before_the_bus(tmp_path, old_log, capsys) -> None:
    before = checksums(tmp_path)
    rc, err = _rc_err(capsys, "run", "--interface", "socketcan", "--channel", "fsecu_nonexist0", "--table", "none",
                      "--log", str(old_log))
    assert rc == 2
    assert_one_line(err, "fs-ecu run: error: ", "--overwrite")
    assert checksums(tmp_path) == before


def test_failed_bus_leaves_the_log_untouched_even_with_overwrite(tmp_path, old_log, capsys) -> None:
    before = checksums(tmp_path)
    rc, err = _rc_err(capsys, "run", "--interface", "socketcan", "--channel", "fsecu_nonexist0", "--table", "none",
                      "--log", str(old_log), "--overwrite")
    assert rc == 1
    assert_one_line(err, "fs-ecu run: error: ", "cannot open CAN bus")
    assert checksums(tmp_path) == before
    rc, err = _rc_err(capsys, "run", "--interface", "socketcan", "--channel", "fsecu_nonexist0", "--table", "none",
                      "--log", str(tmp_path / "new.log"))
    assert rc == 1 and not (tmp_path / "new.log").exists()


def test_log_append_keeps_the_old_frames_and_names_the_channel(tmp_path, capsys) -> None:
    log = tmp_path / "run.log"
    ch = f"fs-append-{uuid.uuid4().hex[:8]}-bus"
    argv = ["run", "--interface", "virtual", "--channel", ch, "--table", "none", "--duration", "0.3", "--log", str(log)]
    assert main(argv) == 0
    first = log.read_bytes()
    assert main(argv) == 2 and "--log-append" in capsys.readouterr().err
    assert main(argv + ["--log-append"]) == 0
    after = log.read_bytes()
    assert after.startswith(first) and len(after) > len(first)
    lines = after.decode().splitlines()
    assert lines and all(f" {ch} " in ln for ln in lines) and "vcan0" not in after.decode()
    capsys.readouterr()
    rc, err = _rc_err(capsys, "run", "--interface", "virtual", "--channel", ch, "--table", "none", "--duration", "0.3",
                      "--log", str(tmp_path / "x.asc"), "--log-append")
    assert rc == 2
    assert_one_line(err, "fs-ecu run: error: ", "cannot append")


def test_demo_plot_into_a_missing_folder_is_refused(tmp_path, capsys) -> None:
    rc, err = _rc_err(capsys, "demo", "--seconds", "1", "--plot", str(tmp_path / "nonexistent" / "dir" / "x.png"))
    assert rc == 2
    assert_one_line(err, "fs-ecu demo: error: ", "does not exist")
    assert not (tmp_path / "nonexistent").exists()


# --------------------------------------------------------------------- decode
@pytest.fixture
def fs_log(tmp_path: Path) -> Path:
    return write_log(fs_drive(duration=3.0).messages, tmp_path / "fs.log")


def test_decode_detects_our_dbc_and_writes_a_644_csv(tmp_path, fs_log, capsys) -> None:
    out = tmp_path / "fs.csv"
    assert main(["decode", str(fs_log), "-o", str(out), "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""                                  # -q: nothing on stderr
    rows = out.read_text().splitlines()
    assert len(rows) > 10 and "nan" not in rows[5]            # a real series, not NaN
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


def test_decode_help_states_the_default(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["decode", "--help"])
    assert "default: auto" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("content, needle", [
    ("(1.0) can0 123#0011223344556677\n(1.1) can0 124#00\n", "not a log of a known bus"),
])
def test_decode_log_of_no_known_bus_is_exit_2(tmp_path, capsys, content, needle) -> None:
    log = tmp_path / "other.log"
    log.write_text(content)
    before = checksums(tmp_path)
    rc, err = _rc_err(capsys, "decode", str(log), "-o", str(tmp_path / "o.csv"))
    assert rc == 2
    assert_one_line(err, "fs-ecu decode: error: ", needle)
    assert checksums(tmp_path) == before


def test_decode_bad_inputs_and_outputs(tmp_path, fs_log, capsys) -> None:
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("a,b,c\n1,2,3\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    header = tmp_path / "header.csv"
    header.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n")
    existing = tmp_path / "old.csv"
    existing.write_text("earlier output\n")
    before = checksums(tmp_path)
    cases = [
        ([str(wrong), "-o", str(existing)], "expected a drive CSV"),
        ([str(empty), "-o", str(existing)], "the file is empty"),
        ([str(header), "-o", str(existing)], "no data rows"),
        ([str(fs_log), "-o", str(tmp_path / "d.txt")], "ends in .csv or .npz"),
        ([str(fs_log), "-o", str(tmp_path / "nonexistent" / "x.csv")], "does not exist"),
        ([str(fs_log), "-o", str(fs_log.with_suffix(".csv")), "--format", "npz"], "disagree"),
        ([str(tmp_path / "nope.log"), "-o", str(existing)], "no such file"),
        ([str(fs_log), "-o", str(existing), "--profile", "toyota_rav4_tssp"], "wrong --profile"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, "decode", *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, "fs-ecu decode: error: ", needle)
    assert checksums(tmp_path) == before
    assert not (tmp_path / "d.txt").exists()


# -------------------------------------------------------------------- overlay
def test_overlay_accepts_shipped_names_and_refuses_bad_input(tmp_path, capsys) -> None:
    data = tmp_path / "d.csv"
    data.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n0,10,30,0\n1,10,30,0\n")
    assert main(["overlay", str(data), "--table", "paper", "--table", "original_distance",
                 "-o", str(tmp_path / "ov.png")]) == 0
    capsys.readouterr()
    text = tmp_path / "t.npz"
    text.write_text("gap,rel,ego\n")
    header = tmp_path / "h.csv"
    header.write_text("t_s,ego_speed_mps,lead_gap_m,rel_speed_mps\n")
    before = checksums(tmp_path)
    cases = [
        ([str(data), "--table", str(text), "-o", str(tmp_path / "ov.png")], "not a safety table"),
        ([str(data), "--table", "papr", "-o", str(tmp_path / "ov.png")], "no such table file"),
        ([str(header), "--table", "paper", "-o", str(tmp_path / "ov.png")], "no data rows"),
        ([str(data), "--table", "paper", "-o", str(tmp_path / "nonexistent" / "ov.png")], "does not exist"),
        ([str(data), "--table", "paper", "-o", str(tmp_path / "ov.txt")], "expected a .png"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, "overlay", *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, "fs-ecu overlay: error: ", needle)
    assert checksums(tmp_path) == before


# --------------------------------------------------------------------- Ctrl-C
def test_decode_ctrl_c_is_one_line_exit_130_and_writes_nothing(tmp_path) -> None:
    # a python-can .asc log big enough to take seconds to read
    lines = ["date Thu Jan 1 00:00:00.000 1970", "base hex  timestamps absolute", "internal events logged",
             "Begin Triggerblock Thu Jan 1 00:00:00.000 1970"]
    lines += [f" {i * 0.001:.6f} 1  0C0             Rx   d 8 E8 03 00 00 00 00 05 95" for i in range(600_000)]
    log = tmp_path / "big.asc"
    log.write_text("\n".join(lines) + "\nEnd TriggerBlock\n")
    old = tmp_path / "out.csv"
    old.write_text("earlier output\n")
    before = checksums(tmp_path)
    rc, rest = interrupt("fs_ecu.cli", "decode", str(log), "-o", str(old), "--profile", "fs_ecu", cwd=ROOT,
                         ready="fs-ecu decode: 1 log(s)")
    assert_interrupted(rc, rest, "fs-ecu decode: ")
    assert checksums(tmp_path) == before


def test_bad_input_through_the_console_entry(tmp_path) -> None:
    proc = run_module("fs_ecu.cli", "decode", str(tmp_path / "nope.log"), "-o", str(tmp_path / "o.csv"), cwd=ROOT)
    assert proc.returncode == 2
    assert_one_line(proc.stderr, "fs-ecu decode: error: ", "no such file")


# ------------------------------------------------- garbage inputs, bad numbers
GARBAGE = bytes(range(256)) * 16     # no text, no log: what a wrong file given by mistake holds


def test_binary_garbage_as_yaml_or_can_config_or_blf_is_one_line_exit_2(tmp_path, capsys) -> None:
    junk_yaml = tmp_path / "junk.yaml"
    junk_yaml.write_bytes(GARBAGE)
    junk_blf = tmp_path / "junk.blf"
    junk_blf.write_bytes(GARBAGE)
    text_ini = tmp_path / "can.ini"
    text_ini.write_text("no section header\n")
    good = write_log(fs_drive(duration=1.0).messages, tmp_path / "good.log")
    run = ["run", "--interface", "virtual", "--channel", "fs-garbage-bus", "--table", "none", "--duration", "0.2"]
    before = checksums(tmp_path)
    cases = [
        (["demo", "--seconds", "1", "--config", str(junk_yaml)], "not a YAML text file"),
        (["run", "--config", str(junk_yaml), "--interface", "virtual", "--duration", "0.2"], "not a YAML text file"),
        ([*run, "--can-config", str(junk_yaml)], "not a python-can config file"),
        ([*run, "--can-config", str(text_ini)], "not a python-can config file"),
        ([*run, "--can-config", str(tmp_path / "none.ini")], "no such file"),
        ([*run, "--bitrate", "-5"], "--bitrate must be > 0"),
        (["decode", str(junk_blf), "-o", str(tmp_path / "o.csv")], "not a readable CAN log"),
        (["overlay", str(junk_blf), "--table", "paper", "-o", str(tmp_path / "o.png")], "not a readable CAN log"),
        (["decode", str(good), "-o", str(tmp_path / "o.csv"), "-q", "--scheduler", "nonsense://x"],
         "not a dask scheduler address"),
    ]
    for argv, needle in cases:
        rc, err = _rc_err(capsys, *argv)
        assert rc == 2, (argv, err)
        assert_one_line(err, f"fs-ecu {argv[0]}: error: ", needle)
    assert checksums(tmp_path) == before


def test_a_dead_scheduler_is_one_run_failure() -> None:
    from fs_ecu.dask_scheduler import SchedulerError, dask_client

    pytest.importorskip("distributed")
    with pytest.raises(SchedulerError, match="cannot reach the dask scheduler") as info:
        dask_client("tcp://127.0.0.1:9", timeout="1s")     # the discard port: nothing listens there
    assert not info.value.bad_input


def test_every_table_option_takes_a_shipped_name(capsys) -> None:
    assert main(["demo", "--seconds", "1", "--table", "paper"]) == 0
    ch = f"fs-named-{uuid.uuid4().hex[:8]}"
    assert main(["run", "--interface", "virtual", "--channel", ch, "--table", "paper", "--duration", "0.2"]) == 0
    assert "fs_ecu/tables/paper.npz" in capsys.readouterr().err.replace("\\", "/")
