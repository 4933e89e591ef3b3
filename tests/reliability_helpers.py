"""Helpers for tests/test_reliability_*.py: make `benchmarks.reliability` importable.

The reliability cases live in ``benchmarks/reliability`` (one command for the full
report); the CI tests run the same functions with small counts. ``benchmarks``
is not an installed package, so the project root goes on sys.path here.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
