"""The decode figures in README.md and docs/log_decoding.md are the benchmark's block, between its markers."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("bench_decode", ROOT / "benchmarks" / "bench_decode.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _block(doc: Path) -> str:
    text = doc.read_text(encoding="utf-8")
    assert text.count(bench.BEGIN) == 1 and text.count(bench.END) == 1, doc
    return text[text.index(bench.BEGIN):text.index(bench.END) + len(bench.END)]


def test_both_docs_hold_the_same_benchmark_block():
    blocks = [_block(d) for d in bench.DOCS]
    assert blocks[0] == blocks[1] and "CLI vs the loop" in blocks[0]


def test_the_block_is_what_docs_block_writes_for_its_figures():
    block = _block(bench.DOCS[0])
    ratio = float(re.search(r"\*\*CLI vs the loop\*\* \| \*\*([\d.]+)x\*\*", block).group(1))
    frames = int(re.search(r"\(([\d,]+) frames,", block).group(1).replace(",", ""))
    assert ratio > 0 and frames >= 2_000_000
    res = {"log": "x.log", "frames": 2_000_000, "log_mb": 80.0, "profile": "p", "machine": "m", "load_before": [1.0],
           "load_after": [1.0], "help": {"wall_s": 0.1, "cpu_s": 0.05},
           "cli": {"wall_s": 0.8, "cpu_s": 0.7, "frames_per_s": 2_500_000},
           "loop": {"wall_s": 9.0, "cpu_s": 9.0, "frames_per_s": 222_222}, "ratio_cli_vs_loop": 11.2,
           "ratio_cli_vs_loop_cpu": 12.9,
           "library": {"wall_s": 0.4, "cpu_s": 0.4, "frames_per_s": 5_000_000, "frames_per_cpu_s": 5_000_000}}
    out = bench.docs_block(res)
    assert out.startswith(bench.BEGIN) and out.endswith(bench.END) and "**11.2x**" in out and "5,000,000" in out
