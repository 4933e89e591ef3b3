"""Expected wall time of the sampled closed-loop checks, said before they start.

Why: `fs-reach verify` and `build` run for minutes on a shipped table; a user who is told
up front can pick `--quick` or fewer samples instead of waiting blind. The rate is measured
on the project's reference machine (2 shared cores, 110,000 samples x 16 adversaries x 1,000
steps in about 20 s with the compiled simulator, offline_reach.sim.kernels; 240 s with numpy);
faster machines finish sooner.
"""

from __future__ import annotations

__all__ = ["expected_seconds", "describe", "expected_line", "LAGGED_SAMPLE_COST"]

SAMPLE_STEPS_PER_S = 110_000 * 1_000 / 20.0   # samples x simulation steps per second (all adversaries, compiled)
#: a sample of a 4-D table costs this many 3-D samples: 4 lag plays per lead adversary, each step
#: 1.25x the step without the actuator (9.3 against 7.5 CPU-ns per trajectory-step, measured)
LAGGED_SAMPLE_COST = 4 * 1.25


def expected_seconds(n_samples: int, horizon_s: float, dt: float) -> float:
    """Seconds to simulate `n_samples` states over `horizon_s` at step `dt` (reference machine)."""
    return n_samples * (horizon_s / dt) / SAMPLE_STEPS_PER_S


def describe(seconds: float) -> str:
    """'about 20 s' / 'about 4 min' / 'about 1.5 h'."""
    if seconds < 90:
        return f"about {max(1, round(seconds))} s"
    if seconds < 5400:
        return f"about {round(seconds / 60)} min"
    return f"about {seconds / 3600:.1f} h"


def expected_line(tag: str, horizon_s: float, verify_samples: int, tighten_samples: int = 0,
                  dt: float = 0.01, cost: float = 1.0) -> str | None:
    """The line said before the sampled checks start (None when there are none); `cost`: a sample's
    cost in 3-D samples (LAGGED_SAMPLE_COST for a 4-D table)."""
    parts = []
    if tighten_samples:
        secs = cost * expected_seconds(tighten_samples, horizon_s, dt)
        parts.append(f"tightening {tighten_samples:,} samples {describe(secs)}")
    if verify_samples:
        secs = cost * expected_seconds(verify_samples, horizon_s, dt)
        parts.append(f"verification {verify_samples:,} samples {describe(secs)}")
    if not parts:
        return None
    return (f"{tag} expected: {'; '.join(parts)} on a 2-core machine (plus the solve); --quick or fewer "
            f"--samples for a quick check")
