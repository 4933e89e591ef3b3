"""What every fs-reach command shares: exit codes, the user-error type, table loading, messages."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from fs_ecu.cli_runner import NOTHING_CHANGED, Interrupted, Terminated, UsageError
from fs_ecu.model.atomic import atomic_output
from fs_ecu.model.table import SafetyTable, TableError, resolve_table

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_INPUT", "EXIT_INTERRUPTED", "InputError", "Interrupted", "Terminated", "NOTHING_CHANGED", "load_table", "say",
           "say_expected", "write_json", "QUICK_VERIFY_SAMPLES", "QUICK_TIGHTEN_SAMPLES"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

# --quick: a smoke test of seconds, not a certification (the shipped tables use the defaults)
QUICK_VERIFY_SAMPLES = 3_000
QUICK_TIGHTEN_SAMPLES = 3_000


class InputError(UsageError):
    """Bad input the user can fix; printed without a traceback, exit status 2."""


def write_json(path: str | Path, data: Any) -> None:
    with atomic_output(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, sort_keys=True, allow_nan=True)
        fh.write("\n")


def load_table(spec: str) -> SafetyTable:
    """A table by path, or a shipped one by name ('paper', 'original_distance', ...)."""
    try:
        return SafetyTable.load(resolve_table(spec))
    except TableError as exc:
        raise InputError(f"cannot use table: {exc}") from None


def say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def say_expected(tag: str, horizon_s: float, samples: int, dt: float = 0.01, ndim: int = 3) -> None:
    """The expected time of the sampled checks, before they start (they dominate on small grids)."""
    from offline_reach.eta import LAGGED_SAMPLE_COST, expected_line
    line = expected_line(tag, horizon_s, samples, 0, dt, cost=LAGGED_SAMPLE_COST if ndim == 4 else 1.0)
    if line:
        say(line)
