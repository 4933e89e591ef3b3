"""The reliability report's Toyota case, run small: the car's frames fuzzed, every ECU frame judged by panda's own code."""

from __future__ import annotations

import reliability_helpers  # noqa: F401  (puts benchmarks/ on sys.path)
from benchmarks.reliability.toyota_panda import EPISODE_KINDS, run_toyota_panda_fuzz
from panda_helpers import panda_or_skip


def test_fuzzed_car_nothing_blocked_while_the_ecu_actuates() -> None:
    panda_or_skip()
    row = run_toyota_panda_fuzz(45.0, 3)
    d = row.details
    assert row.violations == 0 and not d["relay_malfunction"] and d["blocked"] == {}, row.examples
    # it did actuate, and it did meet damage of every kind, and panda saw the broken frames too
    assert d["actuating_frames"] > 0.2 * d["acc_frames"]
    assert set(d["episodes"]) == set(EPISODE_KINDS), d["episodes"]
    assert d["invalid_rx"]
    # the ECU stopped on every damaged input it was actuating on, within its staleness bound (3 periods + a cycle)
    assert d["reactions_s"] and row.reaction_max_s is not None and row.reaction_max_s <= 0.2, d["reactions_s"]


def test_the_case_is_deterministic() -> None:
    panda_or_skip()
    a, b = run_toyota_panda_fuzz(8.0, 5), run_toyota_panda_fuzz(8.0, 5)
    assert a.details == b.details and a.inputs == b.inputs
