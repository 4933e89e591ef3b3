"""Memory stays bounded by the block size, not the log size (tracemalloc peak, 1x vs 8x the log)."""

from __future__ import annotations

import tracemalloc

from fs_ecu.logs.decode import decode_log

from decode_helpers import fs_drive, write_log


def _big_log(src_lines: list[str], copies: int, span: float, path):
    with open(path, "w") as fh:
        for c in range(copies):
            off = c * span
            for ln in src_lines:
                ts, rest = ln.split(")", 1)
                fh.write(f"({float(ts[1:]) + off:.6f}){rest}\n")
    return path


def _peak(path, out) -> tuple[int, dict]:
    tracemalloc.start()
    res = decode_log(path, out, profile="fs_ecu", block_bytes=16 << 10, keep=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak, res.meta


def test_peak_memory_does_not_grow_with_the_log(tmp_path):
    base = write_log(fs_drive(duration=30.0, corrupt=False).messages, tmp_path / "base.log")
    lines = base.read_text().splitlines()
    small = _big_log(lines, 1, 30.0, tmp_path / "small.log")       # ~100 kB, 6x the block
    big = _big_log(lines, 8, 30.0, tmp_path / "big.log")           # ~800 kB
    p_small, m_small = _peak(small, tmp_path / "small.npz")
    p_big, m_big = _peak(big, tmp_path / "big.npz")
    assert m_big["frames"] == 8 * m_small["frames"]
    assert m_big["rows"] > 7 * m_small["rows"]
    # 8x the frames and rows, the same working set (one block + per-stream carries). Holding the
    # big log's text (+700 kB) or its rows (+340 kB, measured with keep=True) would fail this.
    assert p_big - p_small < 160 << 10, (p_small, p_big)
