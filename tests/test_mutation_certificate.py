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
@pytest.mark.parametrize("w0", [5.0, 0.3, -0.2, -4.0])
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
