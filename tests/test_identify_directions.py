"""Braking and driving fitted apart: a car that brakes faster than it drives gets the hull of both."""

from __future__ import annotations

import numpy as np

from fs_ecu.ecu.maneuvers import MANEUVERS
from fs_ecu.logs.identify.analysis import identify_cuts
from fs_ecu.logs.identify.fit import Segment, simulate_speed
from fs_ecu.logs.identify.log import Cut

DT = 0.01
BY = {m.name: m for m in MANEUVERS}


def _cut(name: str, accel: float, tau: float, theta: float, rng: np.random.Generator, i: int) -> Cut:
    a = np.concatenate([np.zeros(100), np.full(300, accel), np.zeros(100)])
    v = simulate_speed(a, DT, tau, theta, 9.0) + rng.normal(0.0, 0.005, a.size)
    return Cut(BY[name], float(i), Segment(f"{name}#{i}", DT, a, v))


def test_directions_that_differ_are_reported_and_the_block_is_their_hull() -> None:
    rng = np.random.default_rng(0)
    cuts = [_cut("brake_step_1", -1.0, 0.2, 0.05, rng, i) for i in range(3)] + \
           [_cut("gas_step_1", 1.0, 0.6, 0.05, rng, i) for i in range(3)]
    ident = identify_cuts(cuts)
    brake, drive = ident.by_direction["braking"], ident.by_direction["driving"]
    assert abs(brake.tau - 0.2) <= 0.02 and abs(drive.tau - 0.6) <= 0.02
    assert ident.directions_differ
    block = ident.block
    assert block["tau_lo"] <= 0.2 and block["tau_hi"] >= 0.6 and block["dead_time_max"] >= 0.05


def test_one_car_in_both_directions_is_one_interval() -> None:
    rng = np.random.default_rng(1)
    cuts = [_cut("brake_step_1", -1.0, 0.4, 0.1, rng, i) for i in range(3)] + \
           [_cut("gas_step_1", 1.0, 0.4, 0.1, rng, i) for i in range(3)]
    ident = identify_cuts(cuts)
    assert not ident.directions_differ
    f = ident.fit
    assert ident.block["tau_lo"] <= f.tau_interval[0] and ident.block["tau_hi"] >= f.tau_interval[1]
    assert f.tau_interval[0] <= 0.4 <= f.tau_interval[1]
