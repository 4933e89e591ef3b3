"""The exported C header compiles with gcc and its lookup matches SafetyTable.interpolate."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from offline_reach.tables.export_c import header_text, write_header
from reach_b2_helpers import target_table

MAIN_C = r"""
#include <stdio.h>
#include <math.h>
#include "table.h"
int main(void) {
    float g, r, e;
    while (scanf("%f %f %f", &g, &r, &e) == 3) {
        float v = fs_table_lookup(g, r, e);
        if (isnan(v)) printf("nan\n"); else printf("%.9g\n", v);
    }
    printf("N %d %d %d ID %u\n", FS_TABLE_N_GAP, FS_TABLE_N_REL, FS_TABLE_N_EGO, FS_TABLE_ID);
    return 0;
}
"""


def _table():
    t = target_table(n=(17, 11, 13))
    # a non-trivial, non-separable value field (so the trilinear weights all matter)
    G, R, E = np.meshgrid(t.gap, t.rel_speed, t.ego_speed, indexing="ij")
    value = (np.sin(G / 7.0) * 20 + R * np.cos(E / 5.0) + 0.01 * G * E).astype(np.float32)
    from fs_ecu.model.table import SafetyTable
    return SafetyTable(t.gap, t.rel_speed, t.ego_speed, value, t.meta)


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    d = tmp_path_factory.mktemp("cexport")
    table = _table()
    write_header(table, d / "table.h")
    (d / "main.c").write_text(MAIN_C)
    exe = d / "lookup"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(d / "main.c"),
                    "-lm"], check=True, cwd=d, capture_output=True)
    return table, exe


def _run(exe: Path, pts: np.ndarray) -> tuple[list[str], str]:
    text = "\n".join(f"{g:.9g} {r:.9g} {e:.9g}" for g, r, e in pts)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.split("\n")
    out = [x for x in out if x]
    return out[:-1], out[-1]


def test_c_lookup_matches_python_at_random_points(compiled):
    table, exe = compiled
    rng = np.random.default_rng(3)
    n = 3000
    pts = np.column_stack([rng.uniform(a[0], a[-1], n) for a in (table.gap, table.rel_speed, table.ego_speed)])
    # float32 inputs on both sides (the C side reads floats)
    pts = pts.astype(np.float32).astype(np.float64)
    lines, tail = _run(exe, pts)
    c = np.array([float(x) for x in lines])
    py = table.interpolate(pts[:, 0], pts[:, 1], pts[:, 2])
    assert c.shape == py.shape and np.all(np.isfinite(c))
    scale = float(np.abs(table.value).max())
    err = np.abs(c - py)
    assert err.max() <= 1e-5 * scale, f"max |C - python| = {err.max():.3g} (scale {scale:.3g})"
    assert tail == f"N {table.gap.size} {table.rel_speed.size} {table.ego_speed.size} ID {table.table_id}"


def test_c_lookup_nodes_exact_and_nan_off_grid(compiled):
    table, exe = compiled
    nodes = np.array([[table.gap[i], table.rel_speed[j], table.ego_speed[k]]
                      for i, j, k in [(0, 0, 0), (3, 4, 5), (16, 10, 12), (16, 0, 12)]])
    off = np.array([[table.gap[0] - 0.5, 0.0, 10.0], [30.0, table.rel_speed[-1] + 0.1, 10.0],
                    [30.0, 0.0, table.ego_speed[-1] + 1.0], [30.0, 0.0, -0.01]])
    lines, _ = _run(exe, np.vstack([nodes, off]))
    vals = [float(x) if x != "nan" else np.nan for x in lines]
    for (g, r, e), v in zip(nodes, vals[:4]):
        i, j, k = (int(np.argmin(np.abs(a - x))) for a, x in zip((table.gap, table.rel_speed, table.ego_speed),
                                                                   (g, r, e)))
        assert np.float32(v) == table.value[i, j, k]  # %.9g round-trips float32
    assert all(np.isnan(v) for v in vals[4:])
    assert np.all(np.isnan(table.interpolate(off[:, 0], off[:, 1], off[:, 2])))


def test_header_rejects_bad_prefix_and_names_the_table(tmp_path):
    table = target_table()
    with pytest.raises(ValueError, match="C identifier"):
        header_text(table, prefix="1bad-name")
    text = header_text(table, prefix="my_tab")
    assert "my_tab_lookup" in text and table.meta["params_sha256"] in text
    assert f"MY_TAB_ID 0x{table.table_id:04X}u" in text


MAIN4_C = r"""
#include <stdio.h>
#include <math.h>
#include "table.h"
int main(void) {
    float g, r, e, a;
    while (scanf("%f %f %f %f", &g, &r, &e, &a) == 4) {
        float v = fs_table_lookup(g, r, e, a);
        if (isnan(v)) printf("nan\n"); else printf("%.9g\n", v);
    }
    return 0;
}
"""


def test_a_4d_table_exports_a_quadrilinear_lookup_that_matches_interpolate(tmp_path: Path) -> None:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    from fs_ecu.model.table import SafetyTable
    t = target_table(n=(9, 7, 8))
    accel = np.linspace(-5.3, 3.5, 6)
    G, R, E, A = np.meshgrid(t.gap, t.rel_speed, t.ego_speed, accel, indexing="ij")
    value = (np.sin(G / 7.0) * 20 + R * np.cos(E / 5.0) + A * np.sin(G / 11.0) + 0.01 * G * E).astype(np.float32)
    meta = dict(t.meta, actuator={"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1})
    table = SafetyTable(t.gap, t.rel_speed, t.ego_speed, value, meta, ego_accel=accel)
    write_header(table, tmp_path / "table.h")
    assert "fs_table_lookup(float gap, float rel_speed, float ego_speed, float ego_accel)" in header_text(table)
    (tmp_path / "main.c").write_text(MAIN4_C)
    exe = tmp_path / "lookup"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(tmp_path / "main.c"),
                    "-lm"], check=True, cwd=tmp_path, capture_output=True)
    rng = np.random.default_rng(4)
    axes = table.axes
    pts = np.column_stack([rng.uniform(a[0] - 1.0, a[-1] + 0.5, 300) for a in axes]).astype(np.float32)
    text = "\n".join(" ".join(f"{x:.9g}" for x in p) for p in pts)
    out = [x for x in subprocess.run([str(exe)], input=text, capture_output=True, text=True,
                                     check=True).stdout.split("\n") if x]
    want = table.interpolate(*pts.T.astype(np.float64))
    got = np.array([np.nan if x == "nan" else float(x) for x in out])
    assert np.array_equal(np.isnan(got), np.isnan(want)) and np.isnan(want).any() and (~np.isnan(want)).any()
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], atol=1e-3)
