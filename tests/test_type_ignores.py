"""Every `# type: ignore` in the project names its error code and says why (docs/testing.md).

ruff (PGH003) refuses an ignore without a code and mypy (warn_unused_ignores) one that is no
longer needed; the reason after it is what neither tool checks.
"""

from __future__ import annotations

import re
from pathlib import Path

PROJECT = Path(__file__).resolve().parent.parent
FOLDERS = ("fs_ecu", "hil", "offline_reach", "benchmarks", "tests")
IGNORE = re.compile(r"#\s*type:\s*ignore")
WITH_REASON = re.compile(r"#\s*type:\s*ignore\[[a-z0-9, -]+\]\s+#\s*\S")


def _ignores_without_reason(text: str) -> list[int]:
    return [n for n, line in enumerate(text.splitlines(), 1)
            if IGNORE.search(line) and not WITH_REASON.search(line)]


def test_the_check_tells_a_reason_from_none() -> None:
    code = "x = f()  # type: ignore[arg-type]  # f is untyped\ny = g()  # type: ignore[arg-type]\nz = h()  # type: ignore\n"
    assert _ignores_without_reason(code) == [2, 3]


def test_every_type_ignore_carries_its_reason() -> None:
    bad = [f"{path.relative_to(PROJECT)}:{n}"
           for folder in FOLDERS for path in sorted((PROJECT / folder).rglob("*.py"))
           if path.name != Path(__file__).name
           for n in _ignores_without_reason(path.read_text(encoding="utf-8"))]
    assert not bad, "a type: ignore without `[code]  # reason`: " + ", ".join(bad)
