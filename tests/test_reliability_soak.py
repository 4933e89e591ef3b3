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
    # 50 Hz is not the paper certificate's T = 0.05 s: uncertified, and the row says so with both values
    # (the oracle, 0 violations above, checked OUTSIDE_CERTIFIED on every ECU_STATUS)
    assert d["certificate"] == "set aside"
    assert "certificate set aside" in row.note and "running 0.02 s" in row.note and "T = 0.05 s" in row.note


def test_lockstep_soak_at_the_certified_rate_uses_the_certificate() -> None:
    row = lockstep_soak(0.5 / 60, cmd_rate_hz=20.0, log=False)
    assert row.violations == 0, row.examples
    assert row.details["certificate"] == "used" and "certificate used" in row.note
