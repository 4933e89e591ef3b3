"""The results of one drive replayed against several ECU columns, plus the human: what the report and plots read.

A module of its own so that :mod:`hil.plots` (which draws it) and :mod:`hil.report` (which builds it
and calls the plots) do not import each other.
"""

from __future__ import annotations

from typing import Any

from fs_ecu.logs.drive import Drive

from .harness import ReplayOptions, ReplayResult

__all__ = ["Comparison"]


class Comparison:
    """Results of one drive replayed against several ECU profiles, plus the human."""

    def __init__(self, drive: Drive, results: dict[str, ReplayResult], metrics: dict[str, dict[str, Any]],
                 options: ReplayOptions) -> None:
        self.drive = drive
        self.results = results
        self.metrics = metrics
        self.options = options

    def as_json(self) -> dict[str, Any]:
        return {
            "drive": {"name": self.drive.name, "source": self.drive.source, "duration_s": round(self.drive.duration, 3),
                      "samples": int(self.drive.t.size), "description": self.drive.description},
            "columns": self.metrics,
            "setup": {k: r.setup for k, r in self.results.items()},
            "frames": {k: r.frames for k, r in self.results.items()},
            "ecu_stats": {k: r.ecu_stats for k, r in self.results.items()},
            "events": {k: r.events for k, r in self.results.items()},
        }
