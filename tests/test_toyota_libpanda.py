"""libpanda's CSV (the study's raw-CAN logger) in `fs-ecu decode`, with the toyota_rav4_tss2 profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fs_ecu.logs.cli import main as logs_main
from fs_ecu.logs.decode import decode_log
from fs_ecu.logs.decode.detect import detect_profile
from fs_ecu.logs.decode.libpanda import LibpandaReader

SAMPLE = "libpanda_rav4_0x0b4_2020-02-03.csv"


def test_real_sample_947_of_948_frames(shared_data: Path) -> None:
    path = shared_data / SAMPLE
    reader = LibpandaReader(path)
    chunks = list(reader)
    n = sum(len(c) for c in chunks)
    assert (reader.rows, n, reader.bad_rows) == (948, 947, 1)
    assert "5.90E+90" in reader.bad_examples[0]
    res = decode_log(path, profile="toyota_rav4_tss2")
    assert res.meta["accepted"] == {"SPEED": 947} and res.meta["rejected_total"] == 0
    assert res.meta["unparsed_rows"] == 1 and any("could not be parsed" in w for w in res.meta["warnings"])
    speed = res.series["ego_speed"][res.series["ego_valid"] == 1]
    assert 0.0 <= speed.min() and speed.max() < 40.0 and speed[-1] == pytest.approx(0.0, abs=0.05)  # ends stopped
    assert detect_profile(path) == "toyota_rav4_tss2"


def test_padding_spread_and_bad_rows(tmp_path: Path) -> None:
    p = tmp_path / "lp.csv"
    # SPEED 72 km/h = 00 00 00 00 00 1c 20 f8: its leading zeros dropped as a spreadsheet does
    p.write_text("Time,Bus,MessageID,Message,MessageLength\n"
                 "100,0,180,1c20f8,8\n100,0,180,00000000001c20f8,8\n100,0,180,garbage,8\n"
                 "101,1,180,00000000001c20f8,8\n101,0,180,00,9\n\n")
    reader = LibpandaReader(p)
    (chunk,) = list(reader)
    assert reader.bad_rows == 2 and len(chunk) == 3
    assert bytes(chunk.data[0]).hex() == "00000000001c20f8" == bytes(chunk.data[1]).hex()
    assert np.allclose(chunk.t, [100.0, 100.5, 101.0])        # the frames of one second spread over it
    res = decode_log(p, profile="toyota_rav4_tss2")
    assert res.meta["accepted"] == {"SPEED": 3}
    assert res.series["ego_speed"][0] == pytest.approx(20.0)


def test_cli_decodes_libpanda(tmp_path: Path, shared_data: Path) -> None:
    out = tmp_path / "o.csv"
    assert logs_main(["decode", str(shared_data / SAMPLE), "-o", str(out), "--profile", "toyota_rav4_tss2"]) == 0
    assert out.read_text().splitlines()[0].startswith("t,gap,rel_speed,ego_speed")
