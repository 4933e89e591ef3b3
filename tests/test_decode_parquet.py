"""The Parquet dataset: 6 logs on a 2-worker LocalCluster into one dataset that pandas, dask.dataframe
and DuckDB read as the CSV outputs; a run killed mid-way and re-run leaves every drive exactly once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.logs.cli import main as logs_main
from fs_ecu.logs.decode import decode_log
from fs_ecu.logs.decode.dataset import META_KEY, drive_id, drives, read_dataset

from decode_helpers import fs_drive, write_log

pa = pytest.importorskip("pyarrow", reason="pyarrow not installed (pip install 'fs-ecu[parquet]')")
pq = pytest.importorskip("pyarrow.parquet")
pd = pytest.importorskip("pandas", reason="pandas not installed (pip install 'fs-ecu[fleet]')")
distributed = pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'fs-ecu[fleet]')")
dd = pytest.importorskip("dask.dataframe", reason="dask.dataframe not installed (pip install 'fs-ecu[fleet]')")
duckdb = pytest.importorskip("duckdb", reason="duckdb not installed (pip install 'fs-ecu[fleet]')")

ROOT = Path(__file__).resolve().parent.parent
COLUMNS = ["t", "gap", "rel_speed", "ego_speed", "lead_valid", "ego_valid", "lead_source", "lead_age", "ego_age",
           "n_rejected"]


def _repeat(src: Path, times: int, out: Path) -> Path:
    """`src` repeated `times` times, each copy shifted to follow the previous one (a long drive)."""
    lines = src.read_bytes().splitlines()
    ts = np.array([float(ln[1:ln.index(b")")]) for ln in lines])
    span = ts[-1] - ts[0] + 0.02
    with open(out, "wb") as fh:
        for r in range(times):
            fh.write(b"".join(b"(%.6f)%s\n" % (t + r * span, ln[ln.index(b")") + 1:]) for ln, t in zip(lines, ts)))
    return out


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet6")
    return [write_log(fs_drive(duration=6.0 + i, t0=100.0 * i).messages, d / f"car{i}.log") for i in range(6)]


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c, distributed.Client(c) as client:
        yield c, client


@pytest.fixture(scope="module")
def csv_dir(logs, tmp_path_factory):
    out = tmp_path_factory.mktemp("csv6")
    assert logs_main(["decode", *map(str, logs), "-o", str(out), "--profile", "fs_ecu", "--workers", "1", "-q"]) == 0
    return out


def _csv(csv_dir: Path, log: Path) -> "pd.DataFrame":
    return pd.read_csv(csv_dir / f"{log.stem}.csv")[COLUMNS]


def _same_rows(frame: "pd.DataFrame", csv: "pd.DataFrame") -> None:
    """The dataset's rows of one drive equal the CSV's (to the CSV's 6 significant digits)."""
    frame = frame.sort_values("t").reset_index(drop=True)
    assert len(frame) == len(csv)
    for c in COLUMNS:
        a, b = frame[c].to_numpy(float), csv[c].to_numpy(float)
        np.testing.assert_allclose(a, b, rtol=2e-6, atol=1e-6, equal_nan=True, err_msg=c)


def test_six_logs_on_a_local_cluster_into_one_dataset(logs, cluster, csv_dir, tmp_path, capsys):
    c, client = cluster
    ds = tmp_path / "fleet"
    with distributed.get_task_stream(client) as stream:
        assert logs_main(["decode", *map(str, logs), "-o", str(ds), "--format", "parquet", "--profile", "fs_ecu",
                          "--scheduler", c.scheduler_address]) == 0
    ran = [t for t in stream.data if "decode_one" in t["key"]]
    assert len(ran) == 6 and {t["worker"] for t in ran} <= set(client.scheduler_info()["workers"])
    assert drives(ds) == sorted(drive_id(p) for p in logs) == [f"car{i}" for i in range(6)]
    # typed columns and the metadata in each file's footer
    f = pq.ParquetFile(ds / "drive=car0" / "part-0.parquet")
    schema = f.schema_arrow
    assert schema.field("lead_valid").type == pa.bool_() and schema.field("lead_source").type == pa.int16()
    assert schema.field("n_rejected").type == pa.int32() and schema.field("gap").type == pa.float64()
    meta = json.loads(f.metadata.metadata[META_KEY.encode()])
    ref = decode_log(logs[0], profile="fs_ecu").meta
    assert meta["profile"] == "fs_ecu" and meta["drive"] == "car0" and meta["fs_ecu_version"]
    assert len(meta["dbc_sha256"]) == 64 and meta["rejected"] == ref["rejected"] and sum(meta["rejected"].values()) > 0
    # pandas, dask.dataframe and DuckDB read the same rows as the CSV outputs
    pandas_df = pd.read_parquet(ds)
    dask_df = dd.read_parquet(ds).compute()
    duck_df = duckdb.sql(f"SELECT * FROM read_parquet('{ds}/*/*.parquet', hive_partitioning = true)").df()
    for frame in (pandas_df, dask_df, duck_df):
        assert sorted(frame["drive"].astype(str).unique()) == [f"car{i}" for i in range(6)]
        for log in logs:
            _same_rows(frame[frame["drive"].astype(str) == log.stem], _csv(csv_dir, log))
    # a re-run decodes nothing again
    capsys.readouterr()
    assert logs_main(["decode", *map(str, logs), "-o", str(ds), "--format", "parquet", "--profile", "fs_ecu",
                      "--scheduler", c.scheduler_address]) == 0
    assert capsys.readouterr().out.count("already in the dataset, skipped") == 6


def test_killed_mid_way_then_rerun_leaves_every_drive_once(logs, cluster, csv_dir, tmp_path):
    c, _ = cluster
    big = _repeat(logs[2], 400, tmp_path / "car2.log")          # the third drive takes long enough to be killed in
    batch = [logs[0], logs[1], big, logs[3], logs[4], logs[5]]
    ds = tmp_path / "fleet"
    cmd = [sys.executable, "-m", "fs_ecu.logs.cli", "decode", *map(str, batch), "-o", str(ds), "--format", "parquet",
           "--profile", "fs_ecu", "--workers", "1", "-q"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(ds.glob(".tmp-drive=car2-*")):
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)                          # mid-way: while car2's partition is being written
    proc.wait()
    assert drives(ds) == ["car0", "car1"] and list(ds.glob(".tmp-drive=car2-*"))
    assert len(pd.read_parquet(ds)) == sum(len(_csv(csv_dir, p)) for p in logs[:2])   # readers skip the half drive
    # re-run, on the cluster: the two done are skipped, the rest decoded once each
    assert logs_main(["decode", *map(str, batch), "-o", str(ds), "--format", "parquet", "--profile", "fs_ecu",
                      "--scheduler", c.scheduler_address, "-q"]) == 0
    assert drives(ds) == [f"car{i}" for i in range(6)]
    assert not list(ds.glob(".tmp-*"))
    assert all(len(list((ds / f"drive=car{i}").glob("*.parquet"))) == 1 for i in range(6))
    frame = pd.read_parquet(ds)
    counts = frame.groupby(frame["drive"].astype(str)).size()
    assert counts["car2"] == len(decode_log(big, profile="fs_ecu").series["t"])
    for i in (0, 1, 3, 4, 5):
        _same_rows(frame[frame["drive"].astype(str) == f"car{i}"], _csv(csv_dir, logs[i]))


def test_drive_ids_and_refusals(logs, tmp_path, capsys):
    assert drive_id("rav4_2017_tssp_60s.candump.log") == "rav4_2017_tssp_60s"
    assert drive_id("a b/c.log.gz") == "c" and drive_id("drive 1.asc") == "drive_1"
    ds = tmp_path / "one"
    assert logs_main(["decode", str(logs[0]), "-o", str(ds), "--format", "parquet", "--drive-id", "my-drive",
                      "-q"]) == 0
    assert drives(ds) == ["my-drive"]
    cols, meta = read_dataset(ds)["my-drive"]
    assert cols["lead_valid"].dtype == np.int8 and meta["drive"] == "my-drive"
    assert logs_main(["decode", str(logs[0]), str(logs[1]), "-o", str(ds), "--format", "parquet",
                      "--drive-id", "x"]) == 2
    assert "one drive" in capsys.readouterr().err
    assert logs_main(["decode", str(logs[0]), "-o", str(tmp_path / "a.csv"), "--drive-id", "x"]) == 2
    assert "--format parquet" in capsys.readouterr().err
    assert logs_main(["decode", str(logs[0]), "-o", str(ds), "--format", "parquet", "--drive-id", "../x"]) == 2
