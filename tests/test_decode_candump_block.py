"""The SWAR candump parser (candump_block.py) against python-can's reader on random lines, its refusals,
and the ID filter; the lead selector's skipping of quiet rows against its row-by-row rules."""

from __future__ import annotations

import random

import can
import numpy as np
import pytest

from fs_ecu.logs.decode.candump_block import digit_word, hex_word, parse_uniform_block
from fs_ecu.logs.decode.lead import LeadSelector
from fs_ecu.logs.decode.readers import FrameReader


def _random_log(rng: random.Random, n: int, *, epoch: bool, ext: bool, marker: bool, channels: list[str]) -> bytes:
    t0 = 1_596_000_000.0 if epoch else 12_345.0
    lines = []
    for i in range(n):
        ts = f"({t0 + i * 0.000731:.6f})"
        cid = f"{rng.randrange(1 << 29):08X}" if ext else f"{rng.randrange(1 << 11):03x}"
        dlc = rng.randrange(9)
        data = bytes(rng.randrange(256) for _ in range(dlc)).hex()
        data = data.upper() if rng.random() < 0.5 else data
        lines.append(f"{ts} {rng.choice(channels)} {cid}#{data}" + (f" {rng.choice('RT')}" if marker else ""))
    return ("\n".join(lines) + "\n").encode()


@pytest.mark.parametrize("epoch,ext,marker", [(False, False, False), (True, False, True), (True, True, False)])
def test_swar_path_matches_python_can_on_random_lines(tmp_path, epoch, ext, marker):
    rng = random.Random(hash((epoch, ext, marker)) & 0xFFFF)
    path = tmp_path / "r.log"
    path.write_bytes(_random_log(rng, 3000, epoch=epoch, ext=ext, marker=marker, channels=["can0", "can1", "can9"]))
    reader = FrameReader(path, block_bytes=20_000)
    chunks = list(reader)
    assert reader.fast_blocks == len(chunks) > 1 and reader.token_blocks == reader.slow_blocks == 0
    msgs = list(can.LogReader(str(path)))
    cat = {f: np.concatenate([getattr(c, f) for c in chunks]) for f in ("t", "frame_id", "dlc", "data", "is_extended",
                                                                          "channel")}
    assert len(msgs) == len(cat["t"]) == reader.frames_read
    for i, m in enumerate(msgs):
        assert cat["t"][i] == m.timestamp           # exact: the same double float() gives
        assert cat["frame_id"][i] == m.arbitration_id and bool(cat["is_extended"][i]) == m.is_extended_id
        assert cat["dlc"][i] == len(m.data) and bytes(cat["data"][i][:len(m.data)]) == bytes(m.data)
        assert not cat["data"][i][len(m.data):].any()
        assert reader.channel_names[cat["channel"][i]] == m.channel


def test_keep_ids_parses_only_those_payloads_but_counts_and_spans_every_line(tmp_path):
    rng = random.Random(7)
    path = tmp_path / "k.log"
    path.write_bytes(_random_log(rng, 2000, epoch=False, ext=False, marker=False, channels=["can0"]))
    full = FrameReader(path)
    every = next(iter(full))
    keep = np.unique(every.frame_id)[::3]
    r = FrameReader(path, keep_ids=keep)
    (kept,) = list(r)
    sel = np.isin(every.frame_id, keep)
    assert r.frames_read == kept.frames_read == len(every) and len(kept) == sel.sum()
    assert kept.time_range() == (every.t.min(), every.t.max())
    np.testing.assert_array_equal(kept.data, every.data[sel])
    np.testing.assert_array_equal(kept.t, every.t[sel])


@pytest.mark.parametrize("bad", [b"(12.5) can0 123#0G\n", b"(12.5) can0 123#0011\r\n", b"(12.5) can0 123#R\n",
                                 b"(12.5) can0 123#00112\n", b"(1x.5) can0 123#00\n", b"(12.5) can0 12#0011\n",
                                 b"(12.5)  can0 123#00\n", b"(12.5) can0 123##0011\n"])
def test_lines_off_the_layout_go_to_the_general_paths(bad):
    good = b"(10.5) can0 123#0011\n(11.5) can0 456#AABBCCDD\n"
    assert parse_uniform_block(good, lambda s: 0) is not None
    assert parse_uniform_block(good + bad, lambda s: 0) is None


def test_swar_words():
    x = np.frombuffer(b"01234567" b"98765432" b"0123456:", "<u8")
    v, ok = digit_word(x)
    assert v[:2].tolist() == [1234567, 98765432] and ok.tolist() == [True, True, False]
    h, ok = hex_word(np.frombuffer(b"0B7Aff10" b"0b7AFf1g", "<u8"))
    assert int(h[0]).to_bytes(4, "little") == bytes.fromhex("0B7AFF10") and ok.tolist() == [True, False]


def test_lead_skipping_quiet_rows_gives_the_row_by_row_result():
    rng = np.random.default_rng(3)
    rows = 4000
    dist = np.cumsum(rng.normal(0, 0.4, (rows, 16)), axis=0) + rng.uniform(10, 120, 16)
    dist[rng.random((rows, 16)) < 0.01] += 30                  # slot re-use jumps
    lat = np.cumsum(rng.normal(0, 0.05, (rows, 16)), axis=0) + rng.uniform(-3, 3, 16)
    usable = rng.random((rows, 16)) > 0.02
    fast, slow = LeadSelector(), LeadSelector()
    for a in range(0, rows, 700):                               # in chunks: the state carries over
        b = a + 700
        np.testing.assert_array_equal(fast.step(dist[a:b], lat[a:b], usable[a:b]),
                                      slow.step(dist[a:b], lat[a:b], usable[a:b], skip=False))
    assert fast.switches == slow.switches > 5


def test_the_ecus_one_row_step_gives_the_decoders_result():
    # the RAV4 interface calls step_one once per radar scan on plain lists; same rule, same leads
    rng = np.random.default_rng(5)
    rows = 3000
    dist = np.cumsum(rng.normal(0, 0.4, (rows, 16)), axis=0) + rng.uniform(10, 120, 16)
    dist[rng.random((rows, 16)) < 0.01] += 30
    dist[rng.random((rows, 16)) < 0.01] = 255.0                 # "no target"
    lat = np.cumsum(rng.normal(0, 0.05, (rows, 16)), axis=0) + rng.uniform(-3, 3, 16)
    usable = rng.random((rows, 16)) > 0.02
    rows_sel, one = LeadSelector(), LeadSelector()
    want = rows_sel.step(dist, lat, usable)
    got = [one.step_one(dist[k].tolist(), lat[k].tolist(), usable[k].tolist()) for k in range(rows)]
    np.testing.assert_array_equal(np.array(got), want)
    assert one.switches == rows_sel.switches > 5
