"""fs-reach's failure paths (issue 12): bad input before any work, one line, no file touched; Ctrl-C 130."""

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
