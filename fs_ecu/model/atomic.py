"""Atomic file output: a reader sees the old file or the complete new one, never a part.

Used for every artefact a user may rely on (tables, C headers, JSON reports, figures): the
data goes to a temp file beside the target, is fsynced and renamed over it; any exception,
Ctrl-C included, removes the temp file and leaves the target untouched.
:func:`atomic_folder` does the same for a folder of outputs (a HIL report): it is built in a
temp folder and swapped in whole, so no reader sees new files beside stale ones.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_output", "atomic_folder"]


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
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.errno is not None and exc.filename is None:
            # a failed write (a full disk) names no file: name the target (same OSError subclass)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Hold back SIGINT and SIGTERM for a few system calls, so neither can land between two renames."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None:  # pragma: no cover - not on Linux
        yield
        return
    old = mask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, old)


@contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """Yield an empty temp folder beside `path`; on a clean exit it replaces `path` (mode 0755).

    Any exception (Ctrl-C included) removes the temp folder and leaves `path` as it was. The
    caller decides whether an existing `path` may be replaced (see fs_ecu.cli_paths).
    """
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o755)  # mkdtemp makes 0700
        old = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.old")
        with _sigint_blocked():
            had_old = path.exists()
            if had_old:
                os.rename(path, old)
            try:
                os.rename(tmp, path)
            except BaseException:
                if had_old:
                    os.rename(old, path)
                raise
        if had_old:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
