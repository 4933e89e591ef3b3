"""`python -m benchmarks.reliability` writes its report to an output folder; docs/ only with --write-docs."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.reliability import run
from benchmarks.reliability.common import CaseResult, ecu_setup


@pytest.fixture
def one_row(monkeypatch):
    rows = [CaseResult(case="fuzz: frames, guard table", inputs=100, violations=0, note="stub")]
    monkeypatch.setattr(run, "run_all", lambda *a, **k: rows)
    return rows


def test_report_goes_to_the_out_folder_and_leaves_docs_alone(one_row, tmp_path, monkeypatch, capsys) -> None:
    docs = tmp_path / "docs"
    monkeypatch.setattr(run, "DOCS", docs)
    rc = run.main(["--quick", "--no-plots", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 0
    text = (tmp_path / "out" / run.LATEST).read_text()
    assert "fuzz: frames, guard table" in text and "stub" in text
    assert not docs.exists()
    assert str(Path.cwd()) not in text and "/work/" not in text     # no machine paths in the report
    assert str(tmp_path / "out" / run.LATEST) in out


def test_write_docs_copies_the_report(one_row, tmp_path, monkeypatch, capsys) -> None:
    docs = tmp_path / "docs"
    monkeypatch.setattr(run, "DOCS", docs)
    rc = run.main(["--quick", "--no-plots", "--out", str(tmp_path / "out"), "--write-docs"])
    capsys.readouterr()
    assert rc == 0
    assert (docs / run.LATEST).read_text() == (tmp_path / "out" / run.LATEST).read_text()


def test_the_table_is_named_relative_to_the_project() -> None:
    note = ecu_setup()[2]
    assert not Path(note.split()[-1]).is_absolute(), note
