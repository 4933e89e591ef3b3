"""Reliability benchmark of fs-ecu: fuzzing, fault injection, file cases and soak.

``python -m benchmarks.reliability [--fuzz-frames N] [--seed S] [--soak-hours H]
[--realtime-minutes M] [--quick]`` runs every case and prints one table (case,
inputs tried, invariant violations, reactions, frames lost); the latest output
is written to ``docs/reliability_latest.txt``. The same functions, with small
counts, are the CI tests ``tests/test_reliability_*.py``.

The invariants: no input crashes the controller; no
command outside [0, r] or non-finite; never ENGAGED=1 on stale, invalid or
unverified inputs; every fault visible in ECU_STATUS.FAULT and in the log;
nothing recorded lost. They are checked by an oracle (:mod:`.oracle`) that
re-derives input validity from the raw frames independently of the codec.
"""
