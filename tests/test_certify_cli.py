"""`fs-reach certify` through the real CLI entry: the report, -o / --write, bad input (exit 2, one line).

A small table (the paper loop on a 21 x 11 x 11 grid, V = l) keeps each run to a few seconds;
the certificate's algorithm itself is tested in tests/test_certify_*.py.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from cli_failure_helpers import assert_one_line, checksums
from fs_ecu.model.table import SafetyTable
from offline_reach.certify.core import BIT_W, certify
from offline_reach.cli import EXIT_INPUT, EXIT_OK, main
from reach_b2_helpers import target_table

FEW = ["--soundness-samples", "3000", "--soundness-states", "40"]


@pytest.fixture(scope="module")
def small_table(tmp_path_factory) -> Path:
    """An uncertified table of the paper loop on a coarse grid (same closed loop, so certifiable)."""
    folder = tmp_path_factory.mktemp("certify_cli")
    table = target_table("paper", n=(21, 11, 11), lo=(0.0, -10.0, 0.0), hi=(80.0, 10.0, 30.0))
    return table.save(folder / "small.npz")


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_certify_to_another_file_keeps_the_original_and_stores_the_assumptions(small_table, tmp_path, capsys):
    src = tmp_path / "src.npz"
    shutil.copy(small_table, src)
    before = src.read_bytes()
    out = tmp_path / "certified.npz"
    rc, text, _ = _run(capsys, "certify", str(src), "-o", str(out), "--data", "--latency", "0.2", "0.04",
                       "--errors", "0.05", "0.02", "0.03", *FEW)
    assert rc == EXIT_OK
    m = re.search(r"certified \(20, 10, 10\) cells in [\d.]+ s, (\d+) iterations \(T 0.05 s, ages radar 0.2 s / "
                  r"ego 0.04 s, errors gap 0.05, rel_speed 0.02, ego_speed 0.03\)", text)
    assert m, text
    cov = re.search(r"W covers ([\d.]+)% of the HJ safe set \(ego >= 1 m/s, (\d+) cells\); FS allowed on ([\d.]+)%",
                    text)
    assert cov, text
    assert "soundness: one period" in text and "0 escapes, 0 criterion violations" in text
    assert f"wrote {out}" in text
    assert "real drives" not in text                       # --data with no file: no drive shares

    assert src.read_bytes() == before                      # -o leaves the source alone
    assert SafetyTable.load(src).certificate() is None
    stored = SafetyTable.load(out)
    cert = stored.certificate()
    assert cert is not None
    cm = cert.meta
    assert (cm["latency_radar_s"], cm["latency_ego_s"]) == (0.2, 0.04)
    assert cm["error_bounds"] == {"gap": 0.05, "rel_speed": 0.02, "ego_speed": 0.03}
    assert cm["iterations"] == int(m.group(1))
    assert cm["soundness_tests"]["closed_loop"]["states"] == 40
    assert cm["coverage"]["hj_cells"] == int(cov.group(2))
    assert f"{cm['coverage']['in_W']:.1%}" == f"{cov.group(1)}%"
    # the stored mask is the certificate of those assumptions, recomputed here
    again = certify(SafetyTable.load(src), latency_radar_s=0.2, latency_ego_s=0.04, e_gap=0.05, e_rel=0.02,
                    e_ego=0.03)
    assert np.array_equal(cert.mask, again.mask) and (again.mask & BIT_W).any()
    assert np.array_equal(stored.value, SafetyTable.load(src).value)   # V itself untouched


def test_certify_report_only_writes_nothing_and_write_stores_the_defaults(small_table, tmp_path, capsys):
    t = tmp_path / "t.npz"
    shutil.copy(small_table, t)
    before = checksums(tmp_path)
    rc, text, _ = _run(capsys, "certify", str(t), "--data")
    assert rc == EXIT_OK and "W covers" in text and "wrote" not in text and "soundness" not in text
    assert checksums(tmp_path) == before                   # no --write, no -o: a report only

    rc, text, _ = _run(capsys, "certify", str(t), "--write", "--data", *FEW)
    assert rc == EXIT_OK and f"wrote {t}" in text
    cm = SafetyTable.load(t).certificate().meta
    # defaults: the freshness limits (3 x 50 ms radar, 3 x 20 ms ego) and one DBC step of error
    assert (cm["latency_radar_s"], cm["latency_ego_s"]) == pytest.approx((0.15, 0.06))
    assert cm["error_bounds"] == {"gap": 0.01, "rel_speed": 0.01, "ego_speed": 0.01}


def test_certify_with_the_real_drives_reports_their_share(small_table, shared_data, capsys):
    drive = shared_data / "rav4_drive_2020-07-08_1hz.csv"
    if not drive.is_file():
        pytest.skip(f"{drive.name} not in {shared_data}")
    rc, text, _ = _run(capsys, "certify", str(small_table), "--data", str(drive))
    assert rc == EXIT_OK
    m = re.search(r"real drives: (\d+) states with a lead, ([\d.]+)% inside W", text)
    assert m and int(m.group(1)) > 0 and 0.0 <= float(m.group(2)) <= 100.0, text


def test_certify_bad_input_is_exit_2_one_line_and_touches_nothing(small_table, tmp_path, capsys):
    t = tmp_path / "t.npz"
    shutil.copy(small_table, t)
    before = checksums(tmp_path)
    cases = [
        (["certify", "papr"], "cannot use table: papr"),
        (["certify", str(t), "--write", "--latency", "-0.1", "0.06"], "latency_radar_s must be a finite number >= 0"),
        (["certify", str(t), "--write", "--latency", "0.15", "-1"], "latency_ego_s must be a finite number >= 0"),
        (["certify", str(t), "--write", "--errors", "nan", "0.01", "0.01"], "e_gap must be a finite number"),
        (["certify", str(t), "--soundness-states", "-1"], "soundness sample counts must be >= 0"),
        (["certify", str(t), "-o", str(tmp_path / "x.txt")], "expected a .npz"),
        (["certify", str(t), "-o", str(tmp_path / "missing" / "x.npz")], "does not exist"),
        (["certify", "fallback_headway", "--data"], "needs a FollowerStopper closed loop"),
    ]
    for argv, needle in cases:
        rc, _, err = _run(capsys, *argv)
        assert rc == EXIT_INPUT, (argv, err)
        assert_one_line(err, "fs-reach certify: error: ", needle)
    assert checksums(tmp_path) == before
