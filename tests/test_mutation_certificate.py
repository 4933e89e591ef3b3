"""The certificate's run-time rules, each pinned so a wrong line fails a test (benchmarks/mutation).

Plain-Python calls on hand-made masks, lattices and records (fs_ecu/model/certificate.py,
certified_rule.py, fallback_bound.py): the cell ranges and box counts against a brute force over the
mask, the decision against the module doc's rule read cell by cell, the lattice's rounding directions,
the closed forms against their derivatives, and the record's decoding and refusals.
tests/test_guard_certified.py checks the same decision against the offline certifier on the shipped
table (too slow to run per mutant).
"""

from __future__ import annotations

import base64
import math
import zlib

import numpy as np
import pytest

from fs_ecu.model.certificate import (Certificate, CertificateError, decode_lattice, decode_mask, encode_lattice)
from fs_ecu.model.certified_rule import (BIT_FS, BIT_W, DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE, box_count, cell_range,
                                         decide, decision_data, motion_box)
from fs_ecu.model.fallback_bound import (NO_F, Lattice, ego_delta, ego_delta_integral, fallback_model, lead_gain,
                                         lookup, max_periods_for)

INF = math.inf
PARAMS = dict(latency_radar_s=0.15, latency_ego_s=0.06, e_gap=0.04, e_rel=0.025, e_ego=0.01, T=0.05)


# --------------------------------------------------------------------------- cells
def _cells_brute(a: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """The doc's definition: i0 the largest i with a[i] < lo, i1 the largest with a[i] <= hi, clipped."""
    below = np.nonzero(a < lo)[0]
    upto = np.nonzero(a <= hi)[0]
    i0 = int(below[-1]) if below.size else -1
    i1 = int(upto[-1]) if upto.size else -1
    return max(i0, 0), min(i1, a.size - 2)


@pytest.mark.parametrize("a", [np.linspace(0.0, 160.0, 101), np.linspace(-20.0, 15.0, 71),
                               np.array([0.0, 0.3, 0.4, 2.0, 2.1, 7.0, 7.5])], ids=["gap", "rel", "uneven"])
def test_the_cell_range_is_the_brute_forces(a: np.ndarray) -> None:
    inv = (a.size - 1) / (a[-1] - a[0])
    pts = [float(x) for x in a]
    probes = pts + [math.nextafter(p, -INF) for p in pts] + [math.nextafter(p, INF) for p in pts]
    probes += [a[0] - 5.0, a[-1] + 5.0, 0.5 * (a[0] + a[-1])]
    rng = np.random.default_rng(0)
    for lo, hi in list(zip(probes, probes[::-1])) + [tuple(sorted(rng.uniform(a[0] - 2, a[-1] + 2, 2)))
                                                      for _ in range(300)]:
        lo, hi = min(lo, hi), max(lo, hi)
        assert cell_range(pts, lo, hi, inv) == _cells_brute(a, lo, hi), (lo, hi)


def _prefix_data(bad: np.ndarray):
    d = decision_data((np.arange(bad.shape[0] + 1.0), np.arange(bad.shape[1] + 1.0), np.arange(bad.shape[2] + 1.0)),
                      np.where(bad, 0, BIT_FS | BIT_W).astype(np.uint8), -3.0, 1.5, -3.5, 3.5, PARAMS, NO_F)
    return d


def test_the_box_count_is_the_brute_forces() -> None:
    rng = np.random.default_rng(1)
    bad = rng.random((5, 4, 6)) < 0.3
    d = _prefix_data(bad)
    for _ in range(400):
        i0, i1 = sorted(rng.integers(0, 5, 2))
        j0, j1 = sorted(rng.integers(0, 4, 2))
        k0, k1 = sorted(rng.integers(0, 6, 2))
        want = int(bad[i0:i1 + 1, j0:j1 + 1, k0:k1 + 1].sum())
        assert box_count(d.s_fs, d.s0, d.s1, i0, i1, j0, j1, k0, k1) == want
        assert box_count(d.s_w, d.s0, d.s1, i0, i1, j0, j1, k0, k1) == want
    assert box_count(d.s_fs, d.s0, d.s1, 2, 1, 0, 3, 0, 5) == 0
    assert box_count(d.s_fs, d.s0, d.s1, 0, 4, 3, 2, 0, 5) == 0
    assert box_count(d.s_fs, d.s0, d.s1, 0, 4, 0, 3, 5, 4) == 0
    assert box_count(d.s_fs, d.s0, d.s1, 0, 4, 0, 3, 0, 5) == int(bad.sum()) > 0


def test_the_decision_data_reads_its_inputs() -> None:
    axes = (np.linspace(0.0, 10.0, 6), np.linspace(-4.0, 4.0, 5), np.linspace(0.0, 6.0, 4))
    mask = np.zeros((5, 4, 3), dtype=np.uint8)
    lat = Lattice(np.arange(6.0), 2, 3, 0.0, 0.0, 2.0)
    d = decision_data(axes, mask, -3, 1.5, -3.5, 3.0, PARAMS, lat, seq=lambda x: x.tolist())
    assert (d.u_min, d.u_max, d.d_min, d.d_max, d.lat_r, d.lat_e, d.n_g, d.n_r, d.n_e, d.T) == \
        (-3.0, 1.5, -3.5, 3.0, 0.15, 0.06, 0.04, 0.025, 0.01, 0.05)
    assert (d.g_inv, d.r_inv, d.e_inv) == (0.5, 0.5, 0.5)
    assert d.ga == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0] and d.s1 == 4 and d.s0 == 5 * 4
    assert d.f == Lattice([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], 2, 3, 0.0, 0.0, 2.0)
    with pytest.raises(ValueError, match=r"mask shape \(5, 4, 2\) does not match the axes' cells \(5, 4, 3\)"):
        decision_data(axes, np.zeros((5, 4, 2), dtype=np.uint8), -3, 1.5, -3.5, 3.0, PARAMS, lat)


# --------------------------------------------------------------------------- the decision
AXES = (np.linspace(0.0, 60.0, 31), np.linspace(-10.0, 6.0, 17), np.linspace(0.0, 20.0, 11))


def _cert_data(seed: int, lat: Lattice = NO_F, p_fs: float = 0.85, p_w: float = 0.9):
    rng = np.random.default_rng(seed)
    shape = tuple(a.size - 1 for a in AXES)
    g = AXES[0][:-1, None, None] + np.zeros(shape)
    # FS allowed and W mostly far from the lead, with holes
    fs = (rng.random(shape) < p_fs) & (g > 15.0)
    w = fs | ((rng.random(shape) < p_w) & (g > 6.0))
    mask = (np.where(fs, BIT_FS, 0) | np.where(w, BIT_W, 0)).astype(np.uint8)
    return decision_data(AXES, mask, -3.0, 1.5, -3.5, 3.5, PARAMS, lat, seq=lambda x: x.tolist()), mask


def _decide_brute(mg, mr, me, known, d, mask) -> int:
    """The module doc's rule with the touched cells read one by one."""
    if not all(-1e12 < v < 1e12 for v in (mg, mr, me)):
        return DECIDE_OUTSIDE
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = motion_box(mg, mr, me, d.u_min, d.u_max, d.d_min, d.d_max, d.lat_r,
                                                    d.lat_e, d.n_g, d.n_r, d.n_e)
    ga, ra, ea = AXES
    inside = ga[0] <= g_lo and g_hi <= ga[-1] and ra[0] <= r_lo and r_hi <= ra[-1] and ea[0] <= e_lo and e_hi <= ea[-1]
    touches = g_lo <= ga[-1] and g_hi >= ga[0] and r_lo <= ra[-1] and r_hi >= ra[0] and e_lo <= ea[-1] and e_hi >= ea[0]
    (i0, i1), (j0, j1), (k0, k1) = _cells_brute(ga, g_lo, g_hi), _cells_brute(ra, r_lo, r_hi), \
        _cells_brute(ea, e_lo, e_hi)
    box = mask[i0:i1 + 1, j0:j1 + 1, k0:k1 + 1]
    if inside and np.all(box & BIT_FS):
        return DECIDE_FS
    L_next = max(r_lo + e_lo + d.d_min * d.T, 0.0)
    if lookup(g_lo - (e_hi + 0.5 * d.u_max * d.T) * d.T, L_next, e_hi + d.u_max * d.T, d.f, False) >= 0.0:
        return DECIDE_FS
    if inside and np.all(box & BIT_W):
        return DECIDE_FB
    if lookup(g_lo, r_lo + e_lo, e_hi, d.f, False) >= 0.0:
        return DECIDE_FB
    if known and ((touches and np.any(box & BIT_W)) or lookup(g_hi, r_hi + e_hi, e_lo, d.f, True) >= 0.0):
        return DECIDE_FB
    return DECIDE_OUTSIDE


def _lattice() -> Lattice:
    """B - g0 = -20 - 1.5 ego + 0.1 lead on 1 m/s steps (lead, ego in [0, 30])."""
    n = 31
    return Lattice([-20.0 - 1.5 * j + 0.1 * i for i in range(n) for j in range(n)], n, n, 0.0, 0.0, 1.0)


@pytest.mark.parametrize("seed,lat", [(0, NO_F), (1, NO_F), (2, _lattice()), (3, _lattice())])
def test_the_decision_is_the_rule_read_cell_by_cell(seed: int, lat: Lattice) -> None:
    d, mask = _cert_data(seed, lat)
    rng = np.random.default_rng(10 + seed)
    seen = set()
    for mg, mr, me in zip(rng.uniform(-5.0, 70.0, 1500), rng.uniform(-12.0, 8.0, 1500), rng.uniform(-1.0, 22.0, 1500)):
        for known in (False, True):
            got = decide(mg, mr, me, known, d)
            assert got == _decide_brute(mg, mr, me, known, d, mask), (mg, mr, me, known)
            seen.add(got)
    assert seen == {DECIDE_FS, DECIDE_FB, DECIDE_OUTSIDE}


@pytest.mark.parametrize("bad", [math.nan, INF, -INF, 1e12, -1e12])
def test_a_non_finite_measurement_is_outside(bad: float) -> None:
    d, _ = _cert_data(0, _lattice())
    assert decide(40.0, 0.0, 5.0, True, d) != DECIDE_OUTSIDE
    for args in ((bad, 0.0, 5.0), (40.0, bad, 5.0), (40.0, 0.0, bad)):
        assert decide(*args, True, d) == DECIDE_OUTSIDE


def test_the_box_is_every_motion_in_the_input_age() -> None:
    # ego 10 +- 0.01 over 0.06 s at [-3, 1.5]; rel -2 +- 0.025 over 0.15 s at lead [-3.5, 3.5]
    g_lo, g_hi, r_lo, r_hi, e_lo, e_hi = motion_box(30.0, -2.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06,
                                                    0.04, 0.025, 0.01)
    assert (e_lo, e_hi) == pytest.approx((10.0 - 0.01 - 0.18, 10.0 + 0.01 + 0.09))
    assert r_lo == pytest.approx(-2.025 - 5.0 * 0.15) and r_hi == pytest.approx(-1.975 + 6.5 * 0.15)
    assert g_lo == pytest.approx(30.0 - 0.04 + (-2.025 * 0.15 - 0.5 * 5.0 * 0.0225))
    assert r_hi == pytest.approx(-1.0) and g_hi == pytest.approx(30.04)      # the top is clipped at 0
    # a closing speed faster than the ego's: the gap cannot fall by more than the ego's way
    g_lo2, *_ = motion_box(30.0, -40.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)
    assert g_lo2 == pytest.approx(30.0 - 0.04 - (10.1 + 3.0 * 0.15) * 0.15)
    # a receding lead: the gap's lower side is not raised; a fast-falling top is clipped at 0
    g_lo3, g_hi3, *_ = motion_box(30.0, 5.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)
    assert g_lo3 == pytest.approx(30.0 - 0.04)
    assert g_hi3 == pytest.approx(30.04 + 0.15 * (5.025 + 6.5 * 0.15))
    *_, r_hi4, _e, _e2 = motion_box(30.0, -9.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)
    assert motion_box(30.0, -9.0, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)[1] == \
        pytest.approx(30.04) and r_hi4 < 0.0
    assert motion_box(30.0, 0.0, 0.05, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)[4] == 0.0


# --------------------------------------------------------------------------- F's lattice
@pytest.mark.parametrize("lead,ego,upper,value", [
    (3.5, 2.5, False, 0.3 - 4.5),     # lead down, ego up
    (3.5, 2.5, True, 0.4 - 3.0),      # lead up, ego down
    (3.0, 2.0, False, 0.3 - 3.0),
    (-1.0, -1.0, False, 0.0),
    (-1.0, -1.0, True, 0.0),
    (99.0, 2.0, False, 0.4 - 3.0),    # the last lead column bounds from below
    (2.0, 99.0, True, 0.2 - 1.5 * 4),  # the last ego row
])
def test_the_f_lookup_rounds_the_right_way(lead: float, ego: float, upper: bool, value: float) -> None:
    lat = Lattice([0.1 * i - 1.5 * j for i in range(5) for j in range(5)], 5, 5, 0.0, 0.0, 1.0)
    assert lookup(7.0, lead, ego, lat, upper) == pytest.approx(7.0 + value)


def test_the_f_lookup_refuses_and_estimates() -> None:
    lat = Lattice([0.1 * i - 1.5 * j for i in range(5) for j in range(5)], 5, 5, 0.0, 0.0, 1.0)
    assert lookup(7.0, 2.0, 4.5, lat, False) == -INF          # beyond the ego rows: no proof
    assert lookup(7.0, 4.5, 2.0, lat, True) == INF            # beyond the lead columns: no estimate
    for args in ((math.nan, 2.0, 2.0), (7.0, math.nan, 2.0), (7.0, 2.0, math.nan)):
        assert lookup(*args, lat, False) == -INF and lookup(*args, lat, True) == -INF
    assert lookup(7.0, 2.0, 2.0, NO_F, False) == lookup(7.0, 2.0, 2.0, NO_F, True) == -INF
    m = [0.1 * i - 1.5 * j for i in range(5) for j in range(5)]
    m[3 * 5 + 1] = -INF
    assert lookup(7.0, 2.5, 1.5, Lattice(m, 5, 5, 0.0, 0.0, 1.0), True) == INF
    assert lookup(7.0, 0.2, 1.0, Lattice(m, 5, 5, 0.5, 0.0, 1.0), False) == -INF      # below a lattice not from 0
    assert lookup(7.0, 1.5, 1.0, Lattice(m, 5, 5, 0.5, 1.0, 1.0), False) == pytest.approx(7.0 + 0.1)


def test_the_lattice_round_trips_and_refuses_a_wrong_size() -> None:
    lat = Lattice(np.arange(6.0) - 2.5, 2, 3, 0.5, 1.0, 2.0)
    rec = encode_lattice(lat)
    assert (rec["n_lead"], rec["n_ego"], rec["L0"], rec["e0"], rec["step"]) == (2, 3, 0.5, 1.0, 2.0)
    back = decode_lattice(rec)
    assert list(back.m) == list(lat.m) and back[1:] == lat[1:] and back.m.dtype == np.float64
    assert np.frombuffer(zlib.decompress(base64.b64decode(rec["m_zlib_b64"])), "<f8").tolist() == list(lat.m)
    with pytest.raises(CertificateError, match=r"^F lattice of 5 values does not fill 2 x 3$"):
        encode_lattice(Lattice(np.arange(5.0), 2, 3, 0.0, 0.0, 1.0))
    rec["n_ego"] = 2
    with pytest.raises(CertificateError, match=r"^F lattice of 48 bytes does not fill 2 x 2 float64$"):
        decode_lattice(rec)


def test_the_mask_decodes_to_its_shape_or_is_refused() -> None:
    m = (np.arange(24) % 8).astype(np.uint8).reshape(2, 3, 4)
    rec = {"shape": [2, 3, 4], "mask_zlib_b64": base64.b64encode(zlib.compress(m.tobytes())).decode()}
    out = decode_mask(rec)
    assert out.dtype == np.uint8 and np.array_equal(out, m) and out.flags.writeable
    rec["shape"] = [2, 3, 5]
    with pytest.raises(CertificateError, match=r"^mask of 24 bytes does not fill the shape \(2, 3, 5\)$"):
        decode_mask(rec)


def _table_meta(mask: np.ndarray, lat: Lattice | None, sha: str = "abc") -> dict:
    cert = {"meta": {"params_sha256": sha, "params": dict(PARAMS)},
            "axes": {"gap": AXES[0].tolist(), "rel_speed": AXES[1].tolist(), "ego_speed": AXES[2].tolist()},
            "shape": list(mask.shape), "mask_zlib_b64": base64.b64encode(zlib.compress(mask.tobytes())).decode()}
    if lat is not None:
        cert["fallback_bound"] = encode_lattice(lat)
    return {"params_sha256": "abc", "vehicle": {"u_min": -3.0, "u_max": 1.5}, "disturbance": {"d_min": -3.5,
                                                                                           "d_max": 3.5},
            "certificate": cert}


def test_a_certificate_from_a_table_decides_as_its_rule() -> None:
    d, mask = _cert_data(2, _lattice())
    c = Certificate.from_table_meta(_table_meta(mask, _lattice()))
    assert c is not None and c.has_f and (c.u_min, c.u_max, c.d_min, c.d_max) == (-3.0, 1.5, -3.5, 3.5)
    assert (c.lat_r, c.lat_e, c.n_g, c.n_r, c.n_e) == (0.15, 0.06, 0.04, 0.025, 0.01)
    assert c.gap == tuple(AXES[0].tolist()) and np.array_equal(c.mask, mask)
    rng = np.random.default_rng(5)
    for mg, mr, me in zip(rng.uniform(-5.0, 70.0, 300), rng.uniform(-12.0, 8.0, 300), rng.uniform(-1.0, 22.0, 300)):
        for known in (False, True):
            assert c.decide(mg, mr, me, known) == decide(mg, mr, me, known, d)
        assert c.candidate_box(mg, mr, me) == motion_box(mg, mr, me, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04,
                                                          0.025, 0.01)
    # in_f reads the lead's speed rel + ego: lead 12, ego 10 -> -20 - 15 + 1.2
    assert c.in_f(33.8, 2.0, 10.0) and not c.in_f(33.7, 2.0, 10.0) and not c.in_f(33.8, 1.0, 10.0)
    bare = Certificate.from_table_meta(_table_meta(mask, None))
    assert bare is not None and not bare.has_f and bare.lattice is NO_F and not bare.in_f(1e6, 0.0, 0.0)
    assert Certificate.from_table_meta({"params_sha256": "abc"}) is None


def test_a_certificate_of_another_loop_or_grid_is_refused() -> None:
    _, mask = _cert_data(0)
    with pytest.raises(CertificateError, match="^the certificate was computed for another closed loop than the table's$"):
        Certificate.from_table_meta(_table_meta(mask, None, sha="other"))
    meta = _table_meta(mask, None)
    meta["certificate"]["axes"]["gap"] = AXES[0][:-1].tolist()
    with pytest.raises(CertificateError, match="does not match the axes' cells"):
        Certificate.from_table_meta(meta)


# --------------------------------------------------------------------------- closed forms
# 1.5 and 0.9: saturated (above u_max tau = 0.75) but under u_max / tau = 3 and under 1; -1.0: unsaturated
@pytest.mark.parametrize("w0", [5.0, 1.5, 0.9, 0.3, -0.2, -1.0, -2.0, -4.0])
def test_the_held_command_response_and_its_integral(w0: float) -> None:
    """G' = clip((w0 - G)/tau, umin, umax) from G(0) = 0, and the integral's derivative is G."""
    tau, umin, umax, eps = 0.5, -3.0, 1.5, 1e-6
    assert ego_delta(0.0, w0, tau, umin, umax) == 0.0 and ego_delta_integral(0.0, w0, tau, umin, umax) == 0.0
    for s in (0.05, 0.4, 1.0, 2.5, 6.0):
        g = ego_delta(s, w0, tau, umin, umax)
        dg = (ego_delta(s + eps, w0, tau, umin, umax) - ego_delta(s - eps, w0, tau, umin, umax)) / (2 * eps)
        assert dg == pytest.approx(min(max((w0 - g) / tau, umin), umax), rel=1e-5, abs=1e-7)
        di = (ego_delta_integral(s + eps, w0, tau, umin, umax) - ego_delta_integral(s - eps, w0, tau, umin, umax)) \
            / (2 * eps)
        assert di == pytest.approx(g, rel=1e-6, abs=1e-9)
    assert ego_delta(30.0, w0, tau, umin, umax) == pytest.approx(w0)


def test_the_slowest_lead() -> None:
    assert lead_gain(10.0, 2.0, -2.0) == 16.0
    assert lead_gain(10.0, 5.0, -2.0) == 25.0 == lead_gain(10.0, 9.0, -2.0)      # stopped after 5 s
    assert lead_gain(0.0, 3.0, -2.0) == 0.0 == lead_gain(-1.0, 3.0, -2.0)
    assert lead_gain(10.0, 3.0, 0.0) == 30.0
    assert lead_gain(10.0, 4.9, -2.0) == pytest.approx(10 * 4.9 - 4.9 ** 2)


def test_the_fallback_model() -> None:
    fm = fallback_model(0.5, -3, 1.5, -3.5, 0.05, 0.06, 0.01, 1.0, 2)
    assert (fm.tau, fm.u_min, fm.u_max, fm.d_min, fm.T, fm.h, fm.n_sub, fm.e_tail) == \
        (0.5, -3.0, 1.5, -3.5, 0.05, 2.0, 10, 0.01)
    assert fm.fb_w == pytest.approx(3.0 * 0.06 + 0.01 - 1.0)
    assert fm.K == pytest.approx(3.5 + 3.0 + 2.0 * 3.0 / 0.5)
    assert fallback_model(0.5, -1, 2.5, -3.5, 0.05, 0.06, 0.01, 1.0, 0).K == pytest.approx(3.5 + 2.5)
    assert all(type(v) is float for k, v in fm._asdict().items() if k != "n_sub") and type(fm.n_sub) is int
    assert max_periods_for(10.0, 0.05) == 700 and max_periods_for(0.0, 0.1) == 250


# --------------------------------------------------------------------------- the envelope and B
FM3 = fallback_model(0.5, -3.0, 1.5, -3.5, 0.05, 0.06, 0.01, 1.0, 1.0, n_sub=4, e_tail=0.05)


def test_the_envelope_takes_the_largest_command_every_period() -> None:
    from fs_ecu.model.fallback_bound import envelope
    ts, ints, es, tail = envelope(6.0, FM3, 2000)
    dt = FM3.T / FM3.n_sub
    assert ts[0] == 0.0 and ints[0] == 0.0 and es[0] == 6.0
    assert np.allclose(np.diff(ts), dt) and len(ts) % FM3.n_sub == 1
    for k in (0, 3, 40):
        e = es[k * FM3.n_sub]
        w = max(FM3.fb_w, -e)
        for j in range(1, FM3.n_sub + 1):
            s = j * dt
            q = k * FM3.n_sub + j
            assert ts[q] == pytest.approx(k * FM3.T + s)
            assert es[q] == pytest.approx(e + ego_delta(s, w, 0.5, -3.0, 1.5))
            assert ints[q] == pytest.approx(ints[k * FM3.n_sub] + e * s + ego_delta_integral(s, w, 0.5, -3.0, 1.5))
    # it ends in the v = 0 tail: at most e_tail, the first period end there
    ends = es[::FM3.n_sub]
    assert tail == es[-1] == ends[-1] and 0.0 <= tail <= 0.05 and ends[-2] > 0.05
    # no braking fallback, or too few periods: no tail
    assert envelope(6.0, FM3._replace(fb_w=0.1), 2000)[3] < 0.0
    assert len(envelope(6.0, FM3._replace(fb_w=0.1), 2000)[0]) == 1
    short = envelope(6.0, FM3, 3)
    assert short[3] < 0.0 and len(short[0]) == 3 * FM3.n_sub + 1


def test_m_is_the_envelopes_worst_instant_less_the_curvature_and_the_tail() -> None:
    from fs_ecu.model.fallback_bound import m_from_envelope
    fm = FM3._replace(K=8.0, T=0.4, n_sub=4, h=1.0, tau=0.5)        # K dt^2 / 8 = 0.01
    ts = np.array([0.0, 0.1, 0.2])
    ints = np.array([0.0, 1.0, 1.5])
    es = np.array([10.0, 5.0, 0.04])
    # lead 2 m/s, d_min -3.5: gains 0, 0.1825, 0.33; lb = -10, -5.8175, -1.21
    assert m_from_envelope(2.0, ts, ints, es, 0.04, fm) == pytest.approx(-10.0 - 0.01)
    # a tail worse than every instant: 0.33 - 1.5 - 100 * 0.5 - 100
    assert m_from_envelope(2.0, ts, ints, es, 100.0, fm) == pytest.approx(0.33 - 1.5 - 150.0)
    es2 = np.array([0.0, 0.0, 0.0])
    assert m_from_envelope(2.0, ts, ints, es2, 0.0, fm) == pytest.approx(-1.5 + 0.33 - 0.01)


def test_the_point_bound_is_monotone_refuses_and_is_below_the_start() -> None:
    from fs_ecu.model.fallback_bound import envelope, m_from_envelope, point_bound
    assert point_bound(30.0, 5.0, -0.1, FM3) == -INF and point_bound(30.0, -0.1, 5.0, FM3) == -INF
    assert point_bound(30.0, 5.0, 5.0, FM3._replace(fb_w=0.1)) == -INF
    assert point_bound(30.0, 0.0, 0.0, FM3) == -INF        # a standing ego: its fallback does not brake
    assert point_bound(30.0, 0.0, 0.5, FM3) > -INF
    ts, ints, es, tail = envelope(8.0, FM3, max_periods_for(8.0, FM3.T))
    assert point_bound(30.0, 6.0, 8.0, FM3) == 30.0 + m_from_envelope(6.0, ts, ints, es, tail, FM3)
    for ego in (0.5, 4.0, 12.0):
        for lead in (0.0, 6.0):
            b = point_bound(30.0, lead, ego, FM3)
            assert point_bound(31.0, lead, ego, FM3) == pytest.approx(b + 1.0)
            assert point_bound(30.0, lead + 3.0, ego, FM3) >= b
            assert point_bound(30.0, lead, ego + 1.0, FM3) <= b
            assert b <= 30.0 - FM3.h * ego


# --------------------------------------------------------------------------- which loop it covers
# the paper profile's own assumptions: period 1/20 s, ages 3 x 0.05 and 3 x 0.02 s, 0.01 resolutions, and its
# fallback (decel 5.3, tau 1.0, hold 0.05: offset 5.565 m/s)
PAPER_PARAMS = dict(T=0.05, latency_radar_s=3.0 * 0.05, latency_ego_s=3.0 * 0.02, e_gap=0.01, e_rel=0.01, e_ego=0.01)
PAPER_FALLBACK = dict(decel=5.3, tau=1.0, hold_s=0.05)


@pytest.fixture(scope="module")
def paper_config():
    from fs_ecu.model.config import load_config
    return load_config("paper")


def _covering(params: dict | None = None, fallback: object = PAPER_FALLBACK) -> Certificate:
    """A certificate (decoded from a table's meta, as the guard reads it) with these assumptions."""
    _, mask = _cert_data(0)
    meta = _table_meta(mask, None)
    meta["certificate"]["meta"]["params"] = dict(PAPER_PARAMS, **(params or {}))
    if fallback is not None:
        meta["certificate"]["meta"]["fallback"] = fallback
    c = Certificate.from_table_meta(meta)
    assert c is not None
    return c


def _run(config, guard: dict | None = None, vehicle: dict | None = None, **ecu: float):
    from dataclasses import replace
    return replace(config, ecu=replace(config.ecu, **ecu), guard=replace(config.guard, **(guard or {})),
                   vehicle=replace(config.vehicle, **(vehicle or {})))


def test_the_profile_a_certificate_was_computed_for_is_covered(paper_config) -> None:
    from fs_ecu.model.certificate import assumption_mismatches
    assert assumption_mismatches(_covering(), paper_config) == []
    # younger inputs, finer sensors, a lower fallback command: covered too
    assert assumption_mismatches(_covering(dict(latency_radar_s=0.2, latency_ego_s=0.1, e_gap=0.02, e_rel=0.05,
                                                e_ego=0.3), dict(decel=5.0, tau=1.0, hold_s=0.05)), paper_config) == []


# (run-time change, the one Mismatch it gives: key, running, certified, text)
MISMATCHES = [
    (dict(cmd_rate_hz=40.0), "T", 1.0 / 40.0, 0.05,
     "command period: running 0.025 s (ecu.cmd_rate_hz 40 Hz), certified T = 0.05 s "
     "(another period is another sampled system)"),
    (dict(radar_period_s=0.06), "latency_radar_s", 3.0 * 0.06, 0.15,
     "radar input age: running freshness limit 0.18 s (ecu.stale_periods 3 x ecu.radar_period_s 0.06 s) > "
     "certified latency_radar_s = 0.15 s"),
    (dict(ego_period_s=0.025), "latency_ego_s", 3.0 * 0.025, 0.06,
     "ego speed input age: running freshness limit 0.075 s (ecu.stale_periods 3 x ecu.ego_period_s 0.025 s) > "
     "certified latency_ego_s = 0.06 s"),
    (dict(gap_resolution_m=0.04), "e_gap", 0.04, 0.01,
     "gap error bound: running 0.04 m (ecu.gap_resolution_m) > certified e_gap = 0.01 m"),
    (dict(rel_speed_resolution_mps=0.025), "e_rel", 0.025, 0.01,
     "rel speed error bound: running 0.025 m/s (ecu.rel_speed_resolution_mps) > certified e_rel = 0.01 m/s"),
    (dict(ego_speed_resolution_mps=0.02), "e_ego", 0.02, 0.01,
     "ego speed error bound: running 0.02 m/s (ecu.ego_speed_resolution_mps) > certified e_ego = 0.01 m/s"),
    (dict(guard=dict(fallback_hold_s=0.02)), "fallback_offset", 5.3 * 1.02, 5.3 * 1.05,
     "fallback offset decel*(tau + hold_s): running 5.406 m/s (guard.fallback_hold_s 0.02 s) < certified "
     "5.565 m/s (hold_s 0.05 s): the fallback would command more"),
]


@pytest.mark.parametrize("change,key,running,certified,text", MISMATCHES, ids=[m[1] for m in MISMATCHES])
def test_each_uncovered_assumption_is_one_mismatch_with_both_values(paper_config, change, key, running, certified,
                                                                    text) -> None:
    from fs_ecu.model.certificate import Mismatch, assumption_mismatches, set_aside_note
    change = dict(change)
    found = assumption_mismatches(_covering(), _run(paper_config, change.pop("guard", None), **change))
    assert found == [Mismatch(key, pytest.approx(running, rel=1e-15), pytest.approx(certified, rel=1e-15), text)]
    assert str(found[0]) == text
    assert set_aside_note(found) == (
        "the table's certificate does not cover the running loop and is set aside: the guard uses the HJ "
        "table rules only and FAULT OUTSIDE_CERTIFIED (0x400) is set on every cycle; " + text)


def test_every_uncovered_assumption_is_listed_in_order(paper_config) -> None:
    from fs_ecu.model.certificate import assumption_mismatches, set_aside_note
    cfg = _run(paper_config, dict(fallback_hold_s=0.02), cmd_rate_hz=40.0, stale_periods=4.0, gap_resolution_m=0.04,
               rel_speed_resolution_mps=0.025, ego_speed_resolution_mps=0.02)
    found = assumption_mismatches(_covering(), cfg)
    assert [m.key for m in found] == ["T", "latency_radar_s", "latency_ego_s", "e_gap", "e_rel", "e_ego",
                                      "fallback_offset"]
    assert [m.running for m in found] == pytest.approx([0.025, 0.2, 0.08, 0.04, 0.025, 0.02, 5.406])
    assert [m.certified for m in found] == pytest.approx([0.05, 0.15, 0.06, 0.01, 0.01, 0.01, 5.565])
    assert "(ecu.stale_periods 4 x ecu.radar_period_s 0.05 s)" in found[1].text
    note = set_aside_note(found)
    assert note.endswith("; ".join(m.text for m in found)) and note.count("; ") == len(found)


@pytest.mark.parametrize("record", [None, {}, dict(decel=5.3, tau=1.0), dict(tau=1.0, hold_s=0.05),
                                    dict(decel=5.3, hold_s=0.05), [5.3, 1.0, 0.05]],
                         ids=["none", "empty", "no-hold", "no-decel", "no-tau", "not-a-mapping"])
def test_a_certificate_without_its_fallback_is_not_covered(paper_config, record) -> None:
    from fs_ecu.model.certificate import assumption_mismatches
    c = _covering(fallback=record)
    if record is None:
        assert "fallback" not in c.meta
    (m,) = assumption_mismatches(c, paper_config)
    assert (m.key, m.running, m.text) == ("fallback_offset", 5.565,
                                          "fallback: the certificate does not record the fallback it was computed with")
    assert math.isnan(m.certified)


def test_the_comparisons_admit_the_rounding_and_nothing_more(paper_config) -> None:
    """Each bound at exactly its slack (1e-9 relative) is met; the next float beyond is not."""
    from fs_ecu.model.certificate import assumption_mismatches
    r = 1e-9
    # an error bound at certified * (1 + 1e-9): met; one float above: not
    at = 0.01 * (1.0 + r)
    assert assumption_mismatches(_covering(), _run(paper_config, gap_resolution_m=at)) == []
    (m,) = assumption_mismatches(_covering(), _run(paper_config, gap_resolution_m=math.nextafter(at, 1.0)))
    assert (m.key, m.running, m.certified) == ("e_gap", math.nextafter(at, 1.0), 0.01)
    # the command period: |t_run - T| == 1e-9 T exactly is the same period; 1e-8 T is another
    hz, t_cert = 19.99112048502706, 0.05002220859751105
    assert abs(1.0 / hz - t_cert) == r * t_cert
    assert assumption_mismatches(_covering(dict(T=t_cert)), _run(paper_config, cmd_rate_hz=hz)) == []
    (m,) = assumption_mismatches(_covering(dict(T=0.05 * (1.0 + 1e-8))), paper_config)
    assert (m.key, m.running, m.certified) == ("T", 0.05, 0.05 * (1.0 + 1e-8))
    assert assumption_mismatches(_covering(dict(T=0.05 * (1.0 + 5e-10))), paper_config) == []
    # the fallback offset at exactly certified * (1 - 1e-9): met; one float below: not
    offset = paper_config.fallback().offset
    certified = offset / (1.0 - r)
    assert certified * (1.0 - r) == offset
    assert assumption_mismatches(_covering(fallback=dict(decel=certified, tau=1.0, hold_s=0.0)), paper_config) == []
    above = math.nextafter(certified, INF)
    assert above * (1.0 - r) > offset
    (m,) = assumption_mismatches(_covering(fallback=dict(decel=above, tau=1.0, hold_s=0.0)), paper_config)
    assert (m.key, m.running, m.certified) == ("fallback_offset", offset, above)
    assert m.text.endswith(f"< certified {above:.6g} m/s (hold_s 0 s): the fallback would command more")


def _behind_the_actuator(tau_lo: float, tau_hi: float, dead_time_max: float):
    """A certificate behind the actuator [tau_lo, tau_hi], dead time <= dead_time_max, for the paper's loop."""
    from fs_ecu.model.lag_certificate import LagCertificate
    lat = dict(n_lead=1, n_ego=1, n_acc=1, L0=0.0, e0=0.0, a0=0.0, step=1.0, a_step=1.0,
               m_zlib_b64=base64.b64encode(zlib.compress(np.zeros(1, "<f8").tobytes())).decode())
    cert = dict(meta=dict(params_sha256="abc", params=dict(PAPER_PARAMS), fallback=dict(PAPER_FALLBACK),
                          actuator=dict(tau_lo=tau_lo, tau_hi=tau_hi, dead_time_max=dead_time_max)),
                lag_fallback_bound=lat)
    meta = dict(params_sha256="abc", vehicle=dict(u_min=-5.3, u_max=2.0, tau=1.0),
                disturbance=dict(d_min=-5.3, d_max=2.0))
    return LagCertificate.from_record(cert, meta)


def test_a_certificate_behind_the_actuator_covers_only_actuators_inside_its_own(paper_config) -> None:
    from fs_ecu.model.actuator import ActuatorParams
    from fs_ecu.model.certificate import assumption_mismatches
    cert = _behind_the_actuator(0.1, 0.4, 0.12)
    inside = _run(paper_config, vehicle=dict(actuator=ActuatorParams(0.2, 0.3, 0.1)))
    assert assumption_mismatches(cert, inside) == []
    assert assumption_mismatches(cert, _run(paper_config, vehicle=dict(actuator=ActuatorParams(0.1, 0.4, 0.12)))) == []
    for run in (ActuatorParams(0.2, 0.5, 0.1), ActuatorParams(0.05, 0.3, 0.1), ActuatorParams(0.2, 0.3, 0.2)):
        (m,) = assumption_mismatches(cert, _run(paper_config, vehicle=dict(actuator=run)))
        assert (m.key, m.running, m.certified) == ("actuator", run.tau_hi, 0.4)
        assert m.text == (f"actuator: running {run.describe()} (vehicle.actuator) is not inside the certified "
                          "tau_a in [0.1, 0.4] s, dead time <= 0.12 s")
        assert run.describe() in m.text and m.text == str(m)
    # the profile without an actuator block runs the instant actuator: inside [0, tau_hi] only from tau_lo = 0
    (m,) = assumption_mismatches(cert, paper_config)
    assert (m.key, m.running, m.certified) == ("actuator", 0.0, 0.4)
    assert assumption_mismatches(_behind_the_actuator(0.0, 0.4, 0.12), paper_config) == []
    # a certificate without an actuator says nothing about one
    assert assumption_mismatches(_covering(), _run(paper_config, vehicle=dict(actuator=ActuatorParams(0.2, 0.5, 0.1)))
                                 ) == []


def test_the_lattice_record_is_float64_whatever_the_lattice_holds() -> None:
    """encode_lattice stores little-endian float64: integer, float32 or big-endian values decode to the same numbers."""
    for m in (np.arange(6), np.arange(6, dtype=np.float32) - 2.5, (np.arange(6.0) - 2.5).astype(">f8"),
              [0.5, 1.5, -2.0, 3.0, 4.0, 5.0]):
        back = decode_lattice(encode_lattice(Lattice(m, 2, 3, 0.0, 0.0, 1.0)))
        assert back.m.dtype == np.float64 and back.m.tolist() == [float(v) for v in m]


def test_a_decoded_certificate_keeps_its_decision_data_as_lists() -> None:
    """The ECU's per-cycle reads are plain-float list reads (the module doc): axes, prefix sums and F's values."""
    _, mask = _cert_data(2, _lattice())
    c = Certificate.from_table_meta(_table_meta(mask, _lattice()))
    for seq in (c.data.ga, c.data.ra, c.data.ea, c.data.s_fs, c.data.s_w, c.data.f.m):
        assert type(seq) is list
    assert type(c.data.ga[0]) is float and type(c.data.s_w[-1]) is int and type(c.data.f.m[0]) is float


def test_in_f_reads_the_lower_bound_between_the_lattice_nodes() -> None:
    _, mask = _cert_data(2, _lattice())
    c = Certificate.from_table_meta(_table_meta(mask, _lattice()))
    # lead 12.5, ego 10.5: the proof rounds the lead down and the ego up: -20 - 16.5 + 1.2 = -35.3
    # (the estimate from above would be -20 - 15 + 1.3 = -33.7)
    assert c.in_f(35.3 + 1e-9, 2.0, 10.5) and not c.in_f(34.0, 2.0, 10.5)
    assert lookup(34.0, 12.5, 10.5, c.data.f, True) >= 0.0


# --------------------------------------------------------------------------- cells, exhaustively
def _probes(a: np.ndarray) -> list[float]:
    pts = [float(x) for x in a]
    mids = [0.5 * (x + y) for x, y in zip(pts, pts[1:])]
    return sorted(set(pts + mids + [math.nextafter(p, -INF) for p in pts] + [math.nextafter(p, INF) for p in pts]
                      + [pts[0] - 3.0, pts[0] - 0.5, pts[-1] + 0.5, pts[-1] + 3.0]))


@pytest.mark.parametrize("a", [np.array([0.0, 0.3, 0.4, 2.0, 2.1, 7.0, 7.5]),      # dense at the start
                               np.array([-3.0, 5.0, 5.5, 6.0, 6.5, 6.75, 7.0]),    # dense at the end
                               np.array([1.0, 2.0]),                                # one cell
                               np.linspace(-2.0, 3.0, 11), np.array([0.0, 4.0, 4.1, 9.0, 9.05, 9.1, 20.0]),
                               # uniform, but the guess just past the top rounds one cell short (q < n - 1)
                               np.array([-20.0, 0.3]), np.linspace(-20.0, 6.0, 16)],
                         ids=["dense-start", "dense-end", "one-cell", "uniform", "clustered", "short-guess",
                              "short-guess-16"])
def test_the_cell_range_is_the_brute_forces_for_every_pair_of_ends(a: np.ndarray) -> None:
    """Every (lo, hi) from the nodes, their neighbours, the midpoints and beyond both ends, on axes where the
    index guess by the mean spacing is off in both directions."""
    inv = (a.size - 1) / (a[-1] - a[0])
    pts, probes = [float(x) for x in a], _probes(a)
    if a[0] == -20.0:
        assert (math.nextafter(pts[-1], INF) - pts[0]) * inv < a.size - 1      # the case this axis is here for
    for ia, lo in enumerate(probes):
        for hi in probes[ia:]:
            assert cell_range(pts, lo, hi, inv) == _cells_brute(a, lo, hi), (lo, hi)
    # a range below the axis is empty: (0, -1); one above it is (n - 1, n - 2)
    assert cell_range(pts, pts[0] - 3.0, pts[0] - 1.0, inv) == (0, -1)
    assert cell_range(pts, pts[-1] + 1.0, pts[-1] + 3.0, inv) == (a.size - 1, a.size - 2)


def test_an_empty_range_counts_no_cell_however_reversed() -> None:
    rng = np.random.default_rng(4)
    bad = rng.random((5, 4, 6)) < 0.5
    d = _prefix_data(bad)
    full = (0, 4, 0, 3, 0, 5)
    for axis in range(3):
        for lo, hi in ((3, 1), (3, 0), (2, 0), (4, 0)):
            r = list(full)
            r[2 * axis], r[2 * axis + 1] = lo, hi
            assert box_count(d.s_fs, d.s0, d.s1, *r) == 0 == box_count(d.s_w, d.s0, d.s1, *r), r
    assert box_count(d.s_fs, d.s0, d.s1, *full) == int(bad.sum())


def test_the_decision_data_is_float64_and_int64_with_cells_per_unit() -> None:
    axes = (np.array([2, 4, 6, 8, 10]), np.array([-4, -2, 0, 2]), np.array([1, 4, 7]))     # integers, not from 0
    lat = Lattice(np.arange(6), 2, 3, 0.0, 0.0, 2.0)
    d = decision_data(axes, np.zeros((4, 3, 2), dtype=np.uint8), -3, 1.5, -3.5, 3.0, PARAMS, lat)
    for arr in (d.ga, d.ra, d.ea, d.f.m):
        assert isinstance(arr, np.ndarray) and arr.dtype == np.float64
    assert d.s_fs.dtype == np.int64 and d.s_w.dtype == np.int64 and int(d.s_fs[-1]) == 4 * 3 * 2
    assert (d.g_inv, d.r_inv, d.e_inv) == (4 / 8, 3 / 6, 2 / 6)


# --------------------------------------------------------------------------- the decision at its edges
P0 = dict(latency_radar_s=0.0, latency_ego_s=0.0, e_gap=0.0, e_rel=0.0, e_ego=0.0, T=1.0)   # the box is the point


def _point_data(mask_bits: int, lat: Lattice = NO_F):
    shape = tuple(a.size - 1 for a in AXES)
    return decision_data(AXES, np.full(shape, mask_bits, dtype=np.uint8), -3.0, 2.0, -3.0, 3.0, P0, lat,
                         seq=lambda x: x.tolist())


def test_a_box_on_the_grids_edge_is_inside_it() -> None:
    """The grid is closed: a state on any of its six faces is inside (every cell allows FS: FS); beyond: outside."""
    d = _point_data(BIT_FS | BIT_W)
    assert motion_box(0.0, -10.0, 0.0, -3.0, 2.0, -3.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (0.0, 0.0, -10.0, -10.0,
                                                                                         0.0, 0.0)
    for z in ((0.0, 0.0, 5.0), (60.0, 0.0, 5.0), (30.0, -10.0, 5.0), (30.0, 6.0, 5.0), (30.0, 0.0, 0.0),
              (30.0, 0.0, 20.0)):
        assert decide(*z, False, d) == DECIDE_FS, z
    for z in ((-0.01, 0.0, 5.0), (60.01, 0.0, 5.0), (30.0, -10.01, 5.0), (30.0, 6.01, 5.0), (30.0, 0.0, 20.01)):
        assert decide(*z, False, d) == DECIDE_OUTSIDE, z


def _m(i: int, j: int) -> float:
    return 0.25 * i - 1.5 * j - 20.0         # exact in binary: thresholds fall on representable gaps


F_EXACT = Lattice([_m(i, j) for i in range(31) for j in range(31)], 31, 31, 0.0, 0.0, 1.0)


def _lower(gap: float, lead: float, ego: float) -> float:
    """The doc's lower bound on F_EXACT's nodes: lead down to a node (the last column beyond), ego up (none beyond)."""
    if ego > 30.0:
        return -INF
    return gap + _m(min(math.floor(max(lead, 0.0)), 30), math.ceil(max(ego, 0.0)))


def _upper(gap: float, lead: float, ego: float) -> float:
    """... and from above: lead up (no estimate beyond the last column), ego down (the last row beyond)."""
    if lead > 30.0:
        return INF
    return gap + _m(math.ceil(max(lead, 0.0)), min(math.floor(max(ego, 0.0)), 30))


def test_the_f_rules_at_their_exact_thresholds() -> None:
    """No cell allows FS or is in W, so only F decides: FS where one period of any command (ego up by u_max T = 2,
    its way e + 1, the lead down by 3) stays in F, FB where the state is in F, and, known, where it may be."""
    d = _point_data(0, F_EXACT)
    on_the_dot = set()
    for e in (0.0, 1.0, 2.5, 4.0, 7.0):
        for lead in (0.0, 2.0, 4.0, 4.5, 10.0, 28.0, 33.0):
            for g in np.arange(0.0, 60.0, 0.125):
                g = float(g)
                fs, fb, may = _lower(g - (e + 1.0), max(lead - 3.0, 0.0), e + 2.0), _lower(g, lead, e), \
                    _upper(g, lead, e)
                on_the_dot |= {name for name, b in (("fs", fs), ("fb", fb), ("may", may)) if b == 0.0}
                want = DECIDE_FS if fs >= 0.0 else (DECIDE_FB if fb >= 0.0 else DECIDE_OUTSIDE)
                assert decide(g, lead - e, e, False, d) == want, (g, lead, e)
                if want == DECIDE_OUTSIDE and may >= 0.0:
                    want = DECIDE_FB
                assert decide(g, lead - e, e, True, d) == want, (g, lead, e, "known")
    assert on_the_dot == {"fs", "fb", "may"}        # each rule is met with B == 0 exactly somewhere in the sweep


def test_a_measurement_at_the_absurd_bound_is_refused() -> None:
    """|x| < 1e12 exactly: -1e12 and below are no state, even where the estimate from above would admit one."""
    d = _point_data(0, F_EXACT)
    assert decide(10.0, 30.0, 3.0, True, d) == DECIDE_FB and decide(10.0, 30.0, 3.0, False, d) == DECIDE_OUTSIDE
    # (lead 33: beyond the lattice, the estimate from above is +inf)
    assert decide(math.nextafter(-1e12, 0.0), 30.0, 3.0, True, d) == DECIDE_FB
    for mg in (-1e12, -1e12 - 0.5, -1e12 - 1.0):
        assert decide(mg, 30.0, 3.0, True, d) == DECIDE_OUTSIDE, mg


def test_the_box_clips_only_negative_speeds_and_tops() -> None:
    # the ego's lower side 0.7 - 0.01 - 0.18 = 0.51 is kept (only a negative one is clipped to 0)
    assert motion_box(30.0, -2.0, 0.7, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)[4] == pytest.approx(0.51)
    # the rel's top -0.5 + 0.025 + 6.5 * 0.15 = 0.5 > 0 raises the gap's top by 0.15 * 0.5
    g_hi = motion_box(30.0, -0.5, 10.0, -3.0, 1.5, -3.5, 3.5, 0.15, 0.06, 0.04, 0.025, 0.01)[1]
    assert g_hi == pytest.approx(30.04 + 0.15 * 0.5)


# --------------------------------------------------------------------------- F's pieces at their edges
def test_the_integral_is_the_area_under_the_response() -> None:
    """Against a quadrature of G itself: pins the integral's constant part, which its derivative does not see."""
    tau, umin, umax = 0.5, -3.0, 1.5
    for w0 in (5.0, 1.5, 0.9, 0.3, -0.2, -1.0, -2.0, -4.0):
        for s in (0.4, 2.5):
            n = 4000
            h = s / n
            area = sum(ego_delta((k + 0.5) * h, w0, tau, umin, umax) for k in range(n)) * h     # midpoint rule
            assert ego_delta_integral(s, w0, tau, umin, umax) == pytest.approx(area, rel=1e-6, abs=1e-9), (w0, s)


def test_a_slow_lead_below_one_meter_per_second_still_moves() -> None:
    assert lead_gain(0.5, 0.1, -2.0) == pytest.approx(0.05 - 0.01)
    assert lead_gain(1.0, 0.2, -2.0) == pytest.approx(0.2 - 0.04)


def test_the_envelope_starts_its_tail_only_below_e_tail_and_the_braking_limit() -> None:
    from fs_ecu.model.fallback_bound import envelope
    # from e_tail itself (the v = 0 command, unsaturated: 0.05 < 3 * 0.5): the tail at once
    ts, _, _, tail = envelope(0.05, FM3, 100)
    assert tail == 0.05 and len(ts) == 1
    # a fallback commanding 0 from here (w = -e), e_tail 2: exactly -u_min tau = 1.5 is not yet the tail
    fm = FM3._replace(e_tail=2.0, fb_w=-10.0)
    ts, _, es, tail = envelope(1.5, fm, 100)
    assert len(ts) == FM3.n_sub + 1 and tail == es[-1] < 1.5
    # 3 m/s with e_tail 5: saturated braking (above 1.5): periods until the speed is under 1.5
    ts, _, es, tail = envelope(3.0, fm._replace(e_tail=5.0), 100)
    ends = es[::FM3.n_sub]
    assert len(ts) > FM3.n_sub + 1 and tail == ends[-1] < 1.5 <= ends[-2]


def _lookup_brute(gap: float, lead: float, ego: float, lat: Lattice, upper: bool) -> float:
    """The doc's rounding read off the node coordinates: lower: lead down (below the lattice: its first column
    if it starts at 0, else none), ego up (none beyond); upper: lead up (none beyond: +inf), ego down."""
    leads = [lat.L0 + i * lat.step for i in range(lat.n_lead)]
    egos = [lat.e0 + j * lat.step for j in range(lat.n_ego)]
    if upper:
        if lead > leads[-1]:
            return INF
        i = next(i for i, x in enumerate(leads) if x >= lead)
        j = max([j for j, y in enumerate(egos) if y <= ego] or [0])
        v = lat.m[i * lat.n_ego + j]
        return INF if v == -INF else gap + v
    if lead < leads[0] and lat.L0 > 0.0:
        return -INF
    if ego > egos[-1]:
        return -INF
    i = max([i for i, x in enumerate(leads) if x <= lead] or [0])
    j = next(j for j, y in enumerate(egos) if y >= ego)
    return gap + lat.m[i * lat.n_ego + j]


@pytest.mark.parametrize("L0,e0", [(0.0, 0.0), (1.0, 0.5)])
def test_the_f_lookup_is_the_node_rounding_on_a_coarse_lattice(L0: float, e0: float) -> None:
    """Step 2, 4 x 5 nodes: every node, every half step between, and beyond each end, both roundings."""
    nl, ne, step = 4, 5, 2.0
    lat = Lattice([0.25 * i - 1.5 * j - 0.125 * i * j for i in range(nl) for j in range(ne)], nl, ne, L0, e0, step)
    leads = [L0 + 0.5 * k for k in range(-4, 2 * (nl - 1) * 2 + 5)]
    egos = [e0 + 0.5 * k for k in range(-4, 2 * (ne - 1) * 2 + 5)]
    for lead in leads:
        for ego in egos:
            for upper in (False, True):
                assert lookup(3.0, lead, ego, lat, upper) == _lookup_brute(3.0, lead, ego, lat, upper), \
                    (lead, ego, upper)


@pytest.mark.parametrize("profile", ["paper", "toyota_rav4_tss2"])
def test_a_shipped_f_lattice_re_encodes_to_its_stored_record(profile: str) -> None:
    """Re-certifying the same table writes the same bytes: the record is the lattice's float64 bytes at zlib's
    level 9, nothing else (a shipped table re-attached by `fs-reach certify --write` does not change)."""
    from fs_ecu.ecu.guard import load_guard_table
    from fs_ecu.model.config import load_config
    rec = load_guard_table(load_config(profile), "default").meta["certificate"]["fallback_bound"]
    assert encode_lattice(decode_lattice(rec)) == rec
