"""Many logs: local processes, a dask.distributed LocalCluster (via --scheduler), and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fs_ecu.logs.cli import main as logs_main
from fs_ecu.logs.decode import decode_log, decode_many, load_series
from fs_ecu.logs.decode.fleet import plan_outputs

from decode_helpers import fs_drive, write_log


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet")
    return [write_log(fs_drive(duration=4.0 + i, t0=100.0 * i).messages, d / f"car{i}.log") for i in range(3)]


def _check(results, logs, out_dir, fmt):
    assert [r["source"] for r in results] == [str(p) for p in logs]
    for log, r in zip(logs, results):
        cols, meta = load_series(out_dir / f"{log.stem}.{fmt}")
        ref = decode_log(log, profile="fs_ecu").series
        np.testing.assert_allclose(cols["ego_speed"], ref["ego_speed"], equal_nan=True)
        assert meta["rejected"] == r["rejected"] and r["rejected_total"] > 0


def test_local_processes(logs, tmp_path):
    res = decode_many(logs, tmp_path, profile="fs_ecu", fmt="npz", workers=2)
    _check(res, logs, tmp_path, "npz")


def test_dask_local_cluster_via_cli(logs, tmp_path, capsys):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed (pip install fs-ecu[fleet])")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as stream:
            rc = logs_main(["decode", *map(str, logs), "-o", str(tmp_path), "--profile", "fs_ecu",
                            "--scheduler", cluster.scheduler_address])
        assert rc == 0
        # one task per log ran on the cluster's worker processes (not in this process)
        ran = [t for t in stream.data if "decode_one" in t["key"]]
        assert len(ran) == 3 and {t["worker"] for t in ran} <= set(client.scheduler_info()["workers"])
    out = capsys.readouterr().out
    assert out.count(" -> ") == 3
    results = [json.loads((tmp_path / f"{p.stem}.csv.json").read_text()) for p in logs]
    _check(results, logs, tmp_path, "csv")


def test_cli_single_file_and_errors(logs, tmp_path, capsys):
    assert logs_main(["decode", str(logs[0]), "-o", str(tmp_path / "one.npz"), "--profile", "fs_ecu", "--plot"]) == 0
    assert (tmp_path / "one.npz").is_file()
    assert (tmp_path / "one.png").read_bytes()[:4] == b"\x89PNG"
    assert logs_main(["decode", str(logs[0]), str(logs[1]), "-o", str(tmp_path / "x.csv")]) == 2
    assert "output folder" in capsys.readouterr().err
    assert logs_main(["decode", str(tmp_path / "nope.log"), "-o", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_plan_refuses_colliding_outputs(tmp_path):
    with pytest.raises(ValueError, match="same output"):
        plan_outputs([tmp_path / "a" / "x.log", tmp_path / "b" / "x.log"], tmp_path / "out", "csv")
