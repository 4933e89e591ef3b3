"""Our DBC's car side: the generic replay loop (:class:`hil.vehicle_side.FsVehicleSide`), no options of its own."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["make_loop", "add_replay_arguments", "replay_options", "DEFAULT_ORIGINAL"]

#: fs-hil replay's comparison column (docs/hil.md says why this one)
DEFAULT_ORIGINAL = "original_distance"


def make_loop(base: type) -> type:
    return base


def add_replay_arguments(group: Any) -> list[str]:
    return []


def replay_options(args: argparse.Namespace) -> dict[str, Any]:
    return {}
