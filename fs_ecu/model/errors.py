"""The root of the project's errors: what went wrong where, as data (source, key, reason).

Why one base: a caller (a CLI, a report) can say where a problem is without parsing message
text, and one ``except FsEcuError`` catches every error the project raises on purpose, the
way python-can's ``CanError`` tree does. ``str(exc)`` stays the one-line message.
"""

from __future__ import annotations

__all__ = ["FsEcuError"]


class FsEcuError(Exception):
    """`source`: the file, message or component; `key`: the setting or signal; `reason`: why."""

    def __init__(self, reason: str, *, source: str = "", key: str = "", message: str | None = None) -> None:
        self.source, self.key, self.reason = source, key, reason
        if message is None:
            message = ": ".join([p for p in (source, key) if p] + [reason])
        super().__init__(message)
