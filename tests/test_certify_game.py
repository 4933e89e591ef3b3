"""The fixed point: W satisfies its own equation, the prefix sums count right, the result API."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import (BIT_F, BIT_FS, BIT_W, DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, attach_certificate,
                                   certify, read_certificate)
from offline_reach.certify.flow import ACTION_FB, ACTION_FS, period_boxes
from offline_reach.certify.game import box_count, prefix_sum


@pytest.fixture(scope="module")
def small():
    """The paper loop on a coarser grid (same physics, fast)."""
    table = SafetyTable.load(resolve_table("paper"))
    axes = (np.linspace(0, 160, 51), np.linspace(-20, 15, 36), np.linspace(0, 35, 36))
    return table, certify(table, axes=axes)


def test_prefix_sum_counts_boxes():
    rng = np.random.default_rng(1)
    bad = (rng.random((7, 6, 5)) < 0.3).astype(np.uint8)
    S = prefix_sum(bad)
    for _ in range(300):
        i0, j0, k0 = rng.integers(0, 7), rng.integers(0, 6), rng.integers(0, 5)
        i1, j1, k1 = rng.integers(i0, 7), rng.integers(j0, 6), rng.integers(k0, 5)
        assert box_count(S, i0, i1, j0, j1, k0, k1) == bad[i0:i1 + 1, j0:j1 + 1, k0:k1 + 1].sum()


def _holds(res, c, action):
    """Brute force: the cell's period under `action` keeps l >= 0 and lands in F u W (no prefix sums)."""
    i, j, k = c
    ga, ra, ea = res.gap, res.rel_speed, res.ego_speed
    box = np.array([[ga[i], ga[i + 1], ra[j], ra[j + 1], ea[k], ea[k + 1]]])
    nb, lb = period_boxes(box, action, res.p)
    b = nb[0]
    if lb[0] < 0:
        return False
    if res.fb.lower(np.array([b[0]]), np.array([b[2] + b[4]]), np.array([b[5]]))[0] >= 0:
        return True
    if b[2] < ra[0] or b[5] > ea[-1] or b[0] < ga[0]:
        return False
    if b[1] > ga[-1] and res.fb.lower(np.array([ga[-1]]), np.array([b[2] + b[4]]), np.array([b[5]]))[0] < 0:
        return False
    if b[3] > ra[-1] and res.fb.lower(np.array([b[0]]), np.array([ra[-1] + b[4]]), np.array([b[5]]))[0] < 0:
        return False
    sel = []
    for axis, lo, hi in ((ga, b[0], b[1]), (ra, b[2], b[3]), (ea, b[4], b[5])):
        cells = np.arange(axis.size - 1)
        sel.append(cells[(axis[:-1] <= hi) & (axis[1:] >= lo)])
    sub = res.mask[np.ix_(*sel)]
    return bool((sub & BIT_W).all())


def test_w_is_a_fixed_point(small):
    _, res = small
    rng = np.random.default_rng(2)
    cells = np.argwhere(np.ones(res.shape, bool))
    for c in cells[rng.choice(len(cells), 1500, replace=False)]:
        m = int(res.mask[tuple(c)])
        fs_ok, fb_ok = _holds(res, c, ACTION_FS), _holds(res, c, ACTION_FB)
        if m & BIT_W:
            assert (m & BIT_F) or fs_ok or fb_ok
            assert bool(m & BIT_FS) == fs_ok
        else:
            assert not (fs_ok or fb_ok)
    s = res.summary()
    assert s["W"] > 0.7 * s["cells"] and s["outside"] > 0
    assert res.meta["iterations"] >= 2


def test_fs_allowed_implies_fallback_and_criterion_on_cell(small):
    _, res = small
    m = res.mask
    assert not (((m & BIT_FS) > 0) & ((m & BIT_W) == 0)).any()
    # the criterion holds on every W cell: gap - h*ego >= 0 at the cell's worst corner
    w = np.argwhere(m & BIT_W)
    h = res.p[12]
    assert (res.gap[w[:, 0]] - h * res.ego_speed[w[:, 2] + 1] >= 0).all()


def test_without_f_the_one_period_game_is_empty(small):
    table, res = small
    bare = certify(table, axes=(res.gap, res.rel_speed, res.ego_speed), terminal_f=False)
    assert bare.summary()["W"] < 0.01 * res.summary()["W"]


def test_decisions_and_cell_index(small):
    _, res = small
    i, j, k = res.cell_index([0.5, 500.0], [0.1, 0.0], [10.0, 10.0])
    assert i[0] == 0 and i[1] == -1
    far = res.decide(120.0, 5.0, 10.0, known_in_invariant=False)
    close = res.decide(2.0, -5.0, 20.0, known_in_invariant=False)
    assert far == DECIDE_FS and close == DECIDE_OUTSIDE
    # "known in I" keeps the fallback only while the box can hold a state of I: 2 m at 20 m/s closing
    # at 5 m/s cannot (a cut-in), so the knowledge is dropped; inside a W cell it is kept
    assert res.decide(2.0, -5.0, 20.0, known_in_invariant=True) == DECIDE_OUTSIDE
    fb_only = np.argwhere(((res.mask & 2) > 0) & ((res.mask & 1) == 0))[0]
    z = [0.5 * (a[q] + a[q + 1]) for a, q in zip((res.gap, res.rel_speed, res.ego_speed), fb_only)]
    assert res.decide(*z, known_in_invariant=True) in (DECIDE_FS, DECIDE_FB)


def test_certificate_round_trip_in_table_meta(small, tmp_path):
    table, _ = small
    res = certify(table)
    stored = attach_certificate(table, res)
    path = stored.save(tmp_path / "t.npz")
    back = read_certificate(SafetyTable.load(path))
    assert np.array_equal(back.mask, res.mask)
    assert back.meta["params_sha256"] == table.params_sha256
    other = SafetyTable.load(resolve_table("original_distance"))
    with pytest.raises(ValueError):
        attach_certificate(other, res)


def test_certifies_full_grid_and_coverage(small):
    table, _ = small
    res = certify(table)
    cov = res.coverage(table)
    assert cov["in_W"] >= 0.9 and cov["fs_allowed"] >= 0.9
    assert res.meta["wall_s"]["total"] < 60


@pytest.mark.parametrize("name", ["paper", "original_headway"])
def test_w_does_not_depend_on_the_far_edges(name: str) -> None:
    # leaving through gap > 160 m or rel > +15 m/s counts as inside only through F (grid-free);
    # certified on a box 80 m and 10 m/s larger (same cells), W on the shipped cells is unchanged
    tab = SafetyTable.load(resolve_table(name))
    base = certify(tab)
    g, r, e = tab.gap, tab.rel_speed, tab.ego_speed
    dg, dr = g[1] - g[0], r[1] - r[0]
    g2 = np.concatenate([g, g[-1] + dg * np.arange(1, int(round(80 / dg)) + 1)])
    r2 = np.concatenate([r, r[-1] + dr * np.arange(1, int(round(10 / dr)) + 1)])
    big = certify(tab, axes=(g2, r2, e))
    sub = big.mask[: base.mask.shape[0], : base.mask.shape[1], :]
    assert big.mask.shape[0] > base.mask.shape[0] and big.mask.shape[1] > base.mask.shape[1]
    np.testing.assert_array_equal(sub, base.mask)
    assert (base.mask & BIT_W).any()
