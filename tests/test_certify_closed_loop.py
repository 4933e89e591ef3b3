"""The certified guard in the loop: from states in W, 60 s of bang-bang leads, ages and noise at bounds."""

from __future__ import annotations

import pytest

from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import certify
from offline_reach.certify.check import check_closed_loop


@pytest.mark.parametrize("name", ["paper", "original_headway"])
def test_no_violation_no_exit(name):
    res = certify(SafetyTable.load(resolve_table(name)))
    out = check_closed_loop(res, n=2000, horizon_s=60.0, seed=3)
    assert out["criterion_violations"] == 0
    assert out["exits_from_invariant"] == 0
    assert out["min_criterion_m"] >= 0.0
    # the guard is not simply braking all the time: the FollowerStopper drives most periods
    assert out["fs_share"] > 0.3
