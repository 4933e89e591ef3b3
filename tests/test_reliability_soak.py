"""A short lockstep soak through the full bus path: no growth, nothing lost, invariants hold."""

from __future__ import annotations

import reliability_helpers  # noqa: F401  (puts benchmarks/ on sys.path)
from benchmarks.reliability.soak import lockstep_soak


def test_lockstep_soak_two_minutes() -> None:
    row = lockstep_soak(2 / 60)
    assert row.violations == 0, row.examples
    assert row.lost == 0
    d = row.details
    assert d["sent"] == d["ecu_in"] == d["log_rx"] and d["ecu_out"] == d["received"] == d["log_tx"]
    assert d["rss_growth_mb"] < 5.0
    assert d["node"]["cmd_sent"] >= 2 * 60 * 50
