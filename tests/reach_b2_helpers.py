"""Small tables for the verify / soundness / CLI / export tests (fast: coarse grids, short horizons)."""

from __future__ import annotations

import numpy as np

from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable


def target_table(profile: str = "paper", offset: float = 0.0, horizon_s: float = 2.0,
                 n: tuple[int, int, int] = (13, 9, 9), lo=(0.0, -10.0, 0.0), hi=(60.0, 10.0, 30.0),
                 controller=None) -> SafetyTable:
    """V = l(z) + offset on a coarse grid: an upper bound of the true V for offset >= 0.

    offset > 0 makes a deliberately overstated table (false-safe states must exist).
    """
    cfg = load_config(profile)
    axes = [np.linspace(a, b, m) for a, b, m in zip(lo, hi, n)]
    G, _R, E = np.meshgrid(*axes, indexing="ij")
    value = cfg.criterion.target(G, E) + offset
    return SafetyTable.from_config(cfg, *axes, value, horizon_s=horizon_s, scheme="test/target",
                                   solver_version="test", created="2026-01-01T00:00:00Z", controller=controller)
