"""`fs-reach show` with a certificate: W slices against the HJ boundary and the drives (docs/certify.md)."""

from __future__ import annotations

import struct
from bisect import bisect_left
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.model.certificate import BIT_FS, BIT_W, decode_mask
from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.cli import EXIT_OK, main
from offline_reach.data.fractions import load_drive
from offline_reach.show.figure import SLICE_SPEEDS, render
from offline_reach.show.certificate import (FALLBACK_ONLY, FS_ALLOWED, OUTSIDE, DATA_BAND, cell_classes, layer_of,
                                            w_slice)
from reach_b2_helpers import target_table

DPI = 90   # offline_reach.show.figure.save_figure


@pytest.fixture(scope="module")
def paper():
    table = SafetyTable.load(resolve_table("paper"))
    cert = table.certificate()
    if cert is None:
        pytest.skip("the shipped paper table carries no certificate (fs-reach certify paper --write)")
    return table, cert


def _png_size(path: Path) -> tuple[int, int]:
    raw = path.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n" and raw[12:16] == b"IHDR" and path.stat().st_size > 50_000
    return struct.unpack(">II", raw[16:24])


def _brute_class(mask: np.ndarray, axes, g: float, r: float, e: float) -> int:
    """A state's class by hand: the cell with axis[i] < x <= axis[i+1] (the lowest cell at axis[0])."""
    idx = []
    for a, x in zip(axes, (g, r, e)):
        if not (a[0] <= x <= a[-1]):
            return OUTSIDE
        idx.append(max(bisect_left(list(a), x) - 1, 0))
    m = int(mask[tuple(idx)])
    return OUTSIDE if not m & BIT_W else (FS_ALLOWED if m & BIT_FS else FALLBACK_ONLY)


def test_slices_are_the_mask_layers_and_add_up_to_the_stored_coverage(paper) -> None:
    table, cert = paper
    raw = decode_mask(table.meta["certificate"])
    ea = np.asarray(cert.ego_speed)
    hj = in_w = fs = 0
    for k in range(raw.shape[2]):
        centre = 0.5 * (ea[k] + ea[k + 1])
        s = w_slice(table, cert, centre)
        assert s is not None and s.layer == k and (s.ego_lo, s.ego_hi) == (ea[k], ea[k + 1])
        layer = raw[:, :, k]
        want = np.where(layer & BIT_W == 0, OUTSIDE, np.where(layer & BIT_FS > 0, FS_ALLOWED, FALLBACK_ONLY))
        assert np.array_equal(s.classes, want)
        if centre >= 1.0:             # the coverage figure's cells (centre ego >= 1 m/s)
            n = s.counts()
            hj, in_w, fs = hj + n["hj_cells"], in_w + n["hj_in_W"], fs + n["hj_fs_allowed"]
    cov = cert.meta["coverage"]       # measured by fs-reach certify --write over the whole grid
    assert hj == cov["hj_cells"]
    assert in_w / hj == pytest.approx(cov["in_W"], rel=1e-12)
    assert fs / hj == pytest.approx(cov["fs_allowed"], rel=1e-12)
    # the slice speeds sit on faces: the lower layer, as CertifyResult.cell_index
    assert ea[layer_of(cert, 5.0) + 1] == 5.0 and layer_of(cert, ea[0]) == 0
    assert layer_of(cert, ea[-1]) == ea.size - 2 and layer_of(cert, ea[-1] + 0.1) is None
    # cell_classes agrees with a by-hand lookup on random states, faces and off-grid ones included
    rng = np.random.default_rng(7)
    axes = (cert.gap, cert.rel_speed, cert.ego_speed)
    pts = np.column_stack([rng.uniform(-5, 170, 3000), rng.uniform(-22, 17, 3000), rng.uniform(0, 36, 3000)])
    pts[:500, 0] = rng.choice(cert.gap, 500)
    pts[500:1000, 2] = rng.choice(cert.ego_speed, 500)
    got = cell_classes(cert, pts[:, 0], pts[:, 1], pts[:, 2])
    assert got.tolist() == [_brute_class(raw, axes, *p) for p in pts]
    assert {FS_ALLOWED, FALLBACK_ONLY, OUTSIDE} <= set(got.tolist())


def _w_axes(fig, n: int):
    return fig.axes[-n:]


def test_show_certified_table_with_data(paper, shared_data, tmp_path, capsys) -> None:
    table, cert = paper
    drives = sorted(shared_data.glob("*_1hz.csv"))
    if not drives:
        pytest.skip(f"no *_1hz.csv drive in {shared_data}")
    png = tmp_path / "paper.png"
    assert main(["show", "paper", "-o", str(png), "--data", *map(str, drives)]) == EXIT_OK
    out = capsys.readouterr().out
    assert f"wrote {png}" in out and "W panels: slices of the certified invariant set" in out
    assert "skipped" not in out
    assert _png_size(png) == (17 * DPI, round((8.5 + 5.4) * DPI))

    loaded = [load_drive(p) for p in drives]
    data = tuple(np.concatenate([getattr(d, k) for d in loaded]) for k in ("gap", "rel_speed", "ego_speed"))
    fig = render(table, data=data, certificate=cert)
    try:
        assert len(fig.axes) == 1 + 2 * len(SLICE_SPEEDS)
        raw = decode_mask(table.meta["certificate"])
        axes = (cert.gap, cert.rel_speed, cert.ego_speed)
        shown = 0
        for ax, ego in zip(_w_axes(fig, len(SLICE_SPEEDS)), SLICE_SPEEDS):
            s = w_slice(table, cert, ego)
            mesh = ax.collections[0]
            assert np.array_equal(np.asarray(mesh.get_array()).reshape(s.classes.shape), s.classes)
            assert any(len(seg) > 1 for seg in ax.collections[1].allsegs[0])      # the HJ V = 0 line
            band = np.abs(data[2] - ego) <= DATA_BAND
            want = [_brute_class(raw, axes, g, r, e) for g, r, e in zip(*(d[band] for d in data))]
            for c in (FS_ALLOWED, FALLBACK_ONLY, OUTSIDE):
                pts = [col for col in ax.collections if col.get_gid() == f"data-class-{c}"]
                assert len(pts) == 1 and len(pts[0].get_offsets()) == want.count(c)
            shown += int(band.sum())
        assert shown > 1000           # the drives' 1,594 states with a lead, by band
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == ["W, FS allowed", "W, fallback only", "outside W", "HJ V = 0", "data, cell FS allowed",
                          "data, cell fallback only", "data, cell outside W"]
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_show_certified_table_without_data(paper, tmp_path, capsys) -> None:
    table, cert = paper
    png = tmp_path / "paper.png"
    assert main(["show", "paper", "-o", str(png)]) == EXIT_OK
    assert "W panels: slices" in capsys.readouterr().out
    assert _png_size(png)[1] == round((8.5 + 5.4) * DPI)
    fig = render(table, certificate=cert, speeds=(10.0, 20.0))
    try:
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == ["W, FS allowed", "W, fallback only", "outside W", "HJ V = 0"]
        assert not any(str(c.get_gid()).startswith("data-") for ax in fig.axes for c in ax.collections)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_uncertified_tables_keep_the_hj_figure_and_say_why(tmp_path, capsys) -> None:
    plain = target_table().save(tmp_path / "plain.npz")
    png = tmp_path / "plain.png"
    assert main(["show", str(plain), "-o", str(png)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "note: W panels skipped: the table has no certificate" in out
    assert _png_size(png) == (17 * DPI, round(8.5 * DPI))         # today's figure, no W row
    # a certificate bound to another closed loop is not drawn either (the guard refuses it too)
    paper = SafetyTable.load(resolve_table("paper"))
    if "certificate" not in paper.meta:
        pytest.skip("the shipped paper table carries no certificate")
    t = target_table()
    cert = dict(paper.meta["certificate"])
    cert["meta"] = {**cert["meta"], "params_sha256": "0" * 64}
    bad = SafetyTable(t.gap, t.rel_speed, t.ego_speed, t.value, {**t.meta, "certificate": cert},
                      source=str(tmp_path / "bad.npz")).save(tmp_path / "bad.npz")
    assert main(["show", str(bad), "-o", str(png)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "note: W panels skipped:" in out and "unusable certificate" in out
    assert _png_size(png)[1] == round(8.5 * DPI)
