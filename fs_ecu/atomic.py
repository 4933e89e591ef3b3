"""Atomic file output: a reader sees the old file or the complete new one, never a part.

Used for every artefact a user may rely on (tables, C headers, JSON reports, figures): the
data goes to a temp file beside the target, is fsynced and renamed over it; any exception,
Ctrl-C included, removes the temp file and leaves the target untouched.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_output"]


@contextmanager
def atomic_output(path: str | Path, mode: str = "wb", encoding: str | None = None,
                  suffix: str = ".tmp") -> Iterator[IO]:
    """Yield an open temp file; on a clean exit it replaces `path` (mode 0644)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; these are ordinary user files
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
