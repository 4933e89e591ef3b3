"""One progress protocol for offline_reach: ``progress(frac, label)``, drawn by tqdm.

Every long step (the solve, the tightening, the verification) reports through a
:data:`ProgressFn`: the fraction done in [0, 1] and a short label. It is a seam:
tests pass a plain function (which may raise KeyboardInterrupt to test Ctrl-C),
the CLIs pass a :class:`TqdmProgress`, a tqdm bar on stderr. Quiet runs pass
None. Why tqdm: one well-known bar (rate limiting, ETA, terminal width) instead
of a hand-written one per module.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterator

from tqdm import tqdm

__all__ = ["ProgressFn", "TqdmProgress", "progress_bar", "tee"]

#: progress callback: (fraction done in [0, 1], short label). May raise
#: KeyboardInterrupt to abort (used by tests of the atomic write).
ProgressFn = Callable[[float, str], None]

_UNITS = 1000   # the bar counts in thousandths: integer updates, exact at 100 %


class TqdmProgress:
    """A :data:`ProgressFn` drawing a tqdm bar (stderr by default); close it, or use it as a context."""

    def __init__(self, title: str, file: Any = None, mininterval: float = 0.25) -> None:
        self._bar = tqdm(total=_UNITS, desc=title, file=sys.stderr if file is None else file,
                         mininterval=mininterval, dynamic_ncols=True, leave=True,
                         bar_format="{desc} [{bar:30}] {percentage:5.1f}% {elapsed}<{remaining}{postfix}")

    def __call__(self, frac: float, label: str = "") -> None:
        n = int(round(min(max(frac, 0.0), 1.0) * _UNITS))
        if label:
            self._bar.set_postfix_str(label, refresh=False)
        if n > self._bar.n:
            self._bar.update(n - self._bar.n)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> "TqdmProgress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def progress_bar(title: str, quiet: bool = False) -> Iterator[ProgressFn | None]:
    """A tqdm bar named `title` for the duration of a `with` block; None when `quiet`."""
    if quiet:
        yield None
        return
    with TqdmProgress(title) as bar:
        yield bar


def tee(*fns: ProgressFn | None) -> ProgressFn | None:
    """One callback calling every given one in turn (None when none is given)."""
    live = [f for f in fns if f is not None]
    if not live:
        return None
    if len(live) == 1:
        return live[0]

    def both(frac: float, label: str) -> None:
        for f in live:
            f(frac, label)
    return both
