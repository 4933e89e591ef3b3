"""The dataset-reading examples of docs/log_decoding.md, run as written, agree with the CSV outputs;
the real drives decode into one dataset and overlay from it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.logs.cli import main as logs_main

from decode_helpers import fs_drive, write_log

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "log_decoding.md"
DATA = ROOT.parent / "shared" / "data"
pd = pytest.importorskip("pandas", reason="pandas not installed (pip install 'fs-ecu[fleet]')")
pytest.importorskip("pyarrow", reason="pyarrow not installed (pip install 'fs-ecu[parquet]')")


def _examples() -> dict[str, str]:
    blocks = re.findall(r"```python\n(# example: (\w+)\n.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    return {name: code for code, name in blocks}


def test_the_doc_has_an_example_per_reader():
    assert sorted(_examples()) == ["dask", "duckdb", "pandas"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("docs_ds")
    logs = [write_log(fs_drive(duration=5.0 + 2 * i, t0=50.0 * i).messages, d / f"drive{i}.log") for i in range(3)]
    assert logs_main(["decode", *map(str, logs), "-o", str(d / "csv"), "--profile", "fs_ecu", "--workers", "1",
                      "-q"]) == 0
    assert logs_main(["decode", *map(str, logs), "-o", str(d / "ds"), "--format", "parquet", "--profile", "fs_ecu",
                      "--workers", "1", "-q"]) == 0
    return d


@pytest.mark.parametrize("name", ["pandas", "dask", "duckdb"])
def test_doc_example_reads_the_rows_of_the_csv_outputs(name, dataset):
    pytest.importorskip({"pandas": "pandas", "dask": "dask.dataframe", "duckdb": "duckdb"}[name])
    env: dict = {"DATASET": str(dataset / "ds")}
    exec(compile(_examples()[name], f"{DOC.name}:{name}", "exec"), env)
    df, min_gap = env["df"], env["min_gap"]
    for i in range(3):
        csv = pd.read_csv(dataset / "csv" / f"drive{i}.csv")
        rows = df[df["drive"].astype(str) == f"drive{i}"].sort_values("t")
        assert len(rows) == len(csv)
        np.testing.assert_allclose(rows["gap"].to_numpy(float), csv["gap"].to_numpy(float), rtol=2e-6,
                                   equal_nan=True)
        want = csv.loc[(csv.lead_valid == 1) & (csv.ego_valid == 1), "gap"].min()
        assert float(min_gap[f"drive{i}"]) == pytest.approx(want, rel=2e-6)


@pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data (the real drives) is not present")
def test_real_drives_in_one_dataset_and_overlaid_from_it(tmp_path, capsys):
    ds = tmp_path / "rav4_fleet"
    logs = [DATA / "rav4_2017_tssp_60s.candump.log", DATA / "rav4_drive_2020-07-08_1hz.csv",
            DATA / "rav4_drive_2020-07-26_1hz.csv"]
    assert logs_main(["decode", *map(str, logs), "-o", str(ds), "--format", "parquet", "--workers", "1", "-q"]) == 0
    frame = pd.read_parquet(ds)
    assert frame.groupby(frame["drive"].astype(str)).size().to_dict() == {
        "rav4_2017_tssp_60s": 1200, "rav4_drive_2020-07-08_1hz": 1695, "rav4_drive_2020-07-26_1hz": 1273}
    tables = ROOT / "fs_ecu" / "tables"
    out = tmp_path / "overlay.png"
    assert logs_main(["overlay", str(ds), "--table", str(tables / "paper.npz"), "--table",
                      str(tables / "original_distance.npz"), "--table", str(tables / "original_headway.npz"),
                      "-o", str(out), "--json", str(tmp_path / "o.json"), "--speeds", "10", "15", "20", "25"]) == 0
    rep = json.loads((tmp_path / "o.json").read_text())
    assert [d["points"] for d in rep["data"]] == [1199, 1289, 305]
    inside = {Path(t["table"]).stem: (t["n_safe"], t["n"]) for t in rep["tables"]}
    assert inside == {"paper": (2790, 2793), "original_distance": (2793, 2793), "original_headway": (93, 2793)}
    assert out.read_bytes()[:4] == b"\x89PNG"
