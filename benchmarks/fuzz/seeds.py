"""Seed inputs per target: frames from the project's own encoders, files in the formats the readers take.

``python -m benchmarks.fuzz.seeds`` writes them to tests/fuzz_corpus/<target>/seed-* (committed, small).
:func:`shared_seeds` adds excerpts of the recorded drives in ../shared/data when that folder exists; they
stay out of the repository (the data's README asks that they are not copied into the project).
"""

from __future__ import annotations

import io
import json
import sys
import tempfile
from pathlib import Path

import can
import numpy as np

from .targets import NPZ_SEP, TARGETS, frame_record

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "fuzz_corpus"
SHARED = ROOT.parent / "shared" / "data"


def _fs_frames() -> list[bytes]:
    from fs_ecu.can.codec import FsCodec

    codec = FsCodec(rx=(), tx=("EGO_SPEED", "RADAR_LEAD"))
    ids = (codec.frame_id("EGO_SPEED"), codec.frame_id("RADAR_LEAD"))   # frames() indexes rx_ids in this order
    out = []
    drive = b""
    for k in range(12):
        ego = codec.encode("EGO_SPEED", {"SPEED": 10.0 + 0.5 * k})
        radar = codec.encode("RADAR_LEAD", {"LEAD_VALID": 1, "LEAD_GAP": 30.0 - k, "LEAD_REL_SPEED": -0.5})
        drive += frame_record(ids.index(ego.arbitration_id), bytes(ego.data), dt_choice=2)
        drive += frame_record(ids.index(radar.arbitration_id), bytes(radar.data), dt_choice=0)
    out.append(drive)
    lost = codec.encode("RADAR_LEAD", {"LEAD_VALID": 0, "LEAD_GAP": 0.0, "LEAD_REL_SPEED": 0.0})
    out.append(frame_record(1, bytes(lost.data)) + frame_record(1, bytes(lost.data), dt_choice=7))
    return out


def _toyota_frames() -> list[bytes]:
    from fs_ecu.can.motorola import MotorolaLayout
    from fs_ecu.can.opendbc_dbc import merged_database
    from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC
    from fs_ecu.vehicles.toyota_rav4_tss2.checksum import toyota_checksum
    from fs_ecu.vehicles.toyota_rav4_tss2.carstate import ToyotaReceiver
    from fs_ecu.model.config import load_config

    ids = list(ToyotaReceiver(load_config("toyota_rav4_tss2")).layouts)   # the order frames() indexes
    db = merged_database(PT_DBC, RADAR_DBC)

    def rec(name: str, dt: int = 0, **signals: float) -> bytes:
        lay = MotorolaLayout(db.get_message_by_name(name))
        data = lay.pack(signals)
        if lay.has_checksum:
            data[-1] = toyota_checksum(lay.frame_id, data)
        return frame_record(ids.index(lay.frame_id), bytes(data), dt_choice=dt)

    cycle = b""
    for k in range(3):
        kph = 36.0 + k
        cycle += rec("SPEED", 4, SPEED=kph)
        cycle += rec("WHEEL_SPEEDS", WHEEL_SPEED_FR=kph, WHEEL_SPEED_FL=kph, WHEEL_SPEED_RR=kph, WHEEL_SPEED_RL=kph)
        cycle += rec("PCM_CRUISE", CRUISE_ACTIVE=1, GAS_RELEASED=1, CRUISE_STATE=8)
        cycle += rec("PCM_CRUISE_2", MAIN_ON=1, ACC_FAULTED=0, SET_SPEED=100.0)
        cycle += rec("BRAKE_MODULE", BRAKE_PRESSED=0)
        cycle += rec("TRACK_A_0", LONG_DIST=30.0 - k, LAT_DIST=0.2, REL_SPEED=-1.0, VALID=1)
        cycle += rec("TRACK_A_1", LONG_DIST=327.0, VALID=0)
    return [cycle]


def _candump() -> bytes:
    lines = [f"({1600000000.0 + 0.01 * i:.6f}) can0 {0xC0 + (i % 3) * 0x10:03X}#{(i * 0x1111) & 0xFFFF:04X}00112233"
             for i in range(20)]
    lines += ["(1600000000.300000) can1 1FFFFFFF#DEADBEEF", "(1600000000.310000) can0 123#R",
              "(1600000000.320000) can0 200##1001122334455667788"]
    return ("\n".join(lines) + "\n").encode()


def _asc() -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "seed.asc"
        with can.ASCWriter(str(path)) as w:
            for i in range(10):
                w.on_message_received(can.Message(timestamp=1600000000.0 + 0.01 * i, arbitration_id=0xC0 + i,
                                                  data=bytes([i, 1, 2, 3]), channel=0))
        return path.read_bytes()


def _libpanda() -> bytes:
    rows = ["Time,Bus,MessageID,Message,MessageLength"]
    rows += [f"{1580765128 + i},{i % 3},{180 + i % 2},{(i * 0x1D0B7A5E) & 0xFFFFFFFF:016x},8" for i in range(15)]
    return ("\n".join(rows) + "\n").encode()


def _drive() -> bytes:
    rows = ["t_s,ego_speed_mps,lead_gap_m,rel_speed_mps,ego_accel_mps2"]
    rows += [f"{i * 0.1:.3f},{10 + 0.1 * i:.4f},{30 - 0.2 * i:.2f},{-0.5:.4f},{0.1:.4f}" for i in range(10)]
    rows += ["1.000,11.0,,,0.0", "1.100,11.1,,,0.0"]
    return ("\n".join(rows) + "\n").encode()


def _config() -> list[bytes]:
    return [p.read_bytes() for p in sorted((ROOT / "fs_ecu" / "profiles").glob("*.yaml"))]


def _table() -> list[bytes]:
    """A small table in both of the target's forms: the .npz file as written, and its .npy parts."""
    from benchmarks.reliability.common import stand_in_table
    from fs_ecu.model.config import load_config

    table = stand_in_table(load_config("paper"))
    small = type(table)(table.gap[::6], table.rel_speed[::3], table.ego_speed[::4],
                        table.value[::6, ::3, ::4], table.meta)
    raw = io.BytesIO()
    np.savez(raw, gap=small.gap, rel_speed=small.rel_speed, ego_speed=small.ego_speed, value=small.value,
             meta=np.array(json.dumps(small.meta, sort_keys=True)))
    parts = []
    for name in ("gap", "rel_speed", "ego_speed", "value"):
        b = io.BytesIO()
        np.save(b, getattr(small, name))
        parts.append(b.getvalue())
    b = io.BytesIO()
    np.save(b, np.array(json.dumps(small.meta, sort_keys=True)))
    parts.append(b.getvalue())
    return [b"\0" + raw.getvalue(), b"\1" + NPZ_SEP.join(parts)]


def seeds() -> dict[str, list[bytes]]:
    return {"fs_receive": _fs_frames(), "toyota_receive": _toyota_frames(), "candump_log": [_candump()],
            "asc_log": [_asc()], "libpanda_csv": [_libpanda()], "drive_csv": [_drive()],
            "config_yaml": _config(), "table_npz": _table()}


def shared_seeds(target: str, lines: int = 40) -> list[bytes]:
    """The first `lines` lines of the recorded files for `target` (empty without ../shared/data)."""
    files = {"candump_log": "*.candump.log", "libpanda_csv": "libpanda_*.csv", "drive_csv": "rav4_drive_*.csv"}
    if target not in files or not SHARED.is_dir():
        return []
    out = []
    for path in sorted(SHARED.glob(files[target])):
        with open(path, "rb") as fh:
            out.append(b"".join(fh.readline() for _ in range(lines)))
    return out


def write(folder: Path = CORPUS) -> list[Path]:
    written = []
    for target, inputs in seeds().items():
        assert target in TARGETS
        d = folder / target
        d.mkdir(parents=True, exist_ok=True)
        for old in d.glob("seed-*"):
            old.unlink()
        for i, data in enumerate(inputs):
            p = d / f"seed-{i}"
            p.write_bytes(data)
            written.append(p)
    return written


if __name__ == "__main__":
    for p in write():
        print(p.relative_to(ROOT), p.stat().st_size)
    sys.exit(0)
