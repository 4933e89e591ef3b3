"""The optimised adversary (differential evolution over d(t)) against the certified guard: no violation."""

from __future__ import annotations

from fs_ecu.model.table import SafetyTable, resolve_table
from offline_reach.certify.core import certify, config_of_table
from offline_reach.certify.adversary import adversarial_search


def test_optimised_leads_find_no_violation_and_no_exit() -> None:
    table = SafetyTable.load(resolve_table("paper"))
    cfg = config_of_table(table)           # ValueError (a failure) if the table is not its profile's
    res = certify(table)
    out = adversarial_search(res, candidates=300, worst=2, pieces=8, horizon_s=20.0, maxiter=3, popsize=4,
                             config=cfg)
    assert out["states"] == 2 and out["evaluations"] >= 2 * 8 * 4
    assert out["criterion_violations"] == 0 and out["exits_from_invariant"] == 0
    # the search does push: its worst state ends closer to l = 0 than it started
    assert all(r["min_criterion_m"] <= r["start"][0] - cfg.criterion.h * r["start"][2] + 1e-9 for r in out["rows"])
