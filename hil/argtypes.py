"""Argument types shared by the HIL's command lines (fs-hil and each vehicle's own options)."""

from __future__ import annotations

import argparse

__all__ = ["time_interval"]


def time_interval(text: str) -> tuple[float, float]:
    """`T0:T1` in seconds, T0 < T1 (an excerpt, a dropout, a pedal press)."""
    try:
        a, b = text.split(":")
        lo, hi = float(a), float(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"expected T0 < T1, got {text!r}")
    return lo, hi
