"""panda's own safety code (the C in the pinned opendbc package) as the judge of a CAN log.

:class:`PandaSafety` is one panda in one safety mode: its RX and TX hooks, its 1 Hz tick and its
timer, driven from a log's timestamps; :func:`judge_log` feeds it a whole python-can log and counts
what panda would have blocked, which of the car's frames its RX checks reject, whether it saw a
relay malfunction, and how long controls were allowed. The C is compiled on first use
(:mod:`hil.panda_safety.build`): it needs cffi and a C compiler, and says so
(:class:`PandaSafetyUnavailable`) when either is missing. docs/panda_safety.md has the details.
"""

from hil.panda_safety.build import PandaSafetyUnavailable
from hil.panda_safety.judge import FrameVerdict, LogJudge, LogVerdict, bus_by_channel, judge_log, tx_ids, verdicts
from hil.panda_safety.safety import PandaSafety, PandaSafetyError, SafetyConfig, openpilot_safety, safety_mode_id

__all__ = ["FrameVerdict", "LogJudge", "LogVerdict", "PandaSafety", "PandaSafetyError", "PandaSafetyUnavailable",
           "SafetyConfig", "bus_by_channel", "judge_log", "openpilot_safety", "safety_mode_id", "tx_ids", "verdicts"]
