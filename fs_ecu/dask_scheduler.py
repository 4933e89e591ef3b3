"""Connect to a dask.distributed scheduler (``--scheduler tcp://host:8786``) with one clear error.

Why one place: ``fs-ecu decode`` and ``fs-reach sweep`` both take a scheduler address;
distributed fails with its own exceptions (a traceback of dozens of lines). Here it is one :class:`SchedulerError`: bad input when the
address is not one (exit 2), a run-time failure when nothing answers there (exit 1).
"""

from __future__ import annotations

from typing import Any

from fs_ecu.model.errors import FsEcuError

__all__ = ["SchedulerError", "dask_client"]


class SchedulerError(FsEcuError, RuntimeError):
    """A dask scheduler that cannot be used; `bad_input` when the address is not one (a typo)."""

    def __init__(self, message: str, bad_input: bool) -> None:
        super().__init__(message)
        self.bad_input = bad_input


def dask_client(address: str, timeout: str = "30s") -> Any:
    """A dask.distributed Client of the scheduler at `address` (``tcp://host:8786``); SchedulerError if not."""
    try:
        from distributed import Client
    except ImportError:
        raise RuntimeError("--scheduler needs dask.distributed: pip install 'fs-ecu[fleet]'") from None
    try:
        return Client(address, timeout=timeout)
    except ValueError as exc:   # an address distributed cannot parse
        raise SchedulerError(f"--scheduler {address}: not a dask scheduler address ({exc})", True) from None
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"--scheduler {address}: cannot reach the dask scheduler ({exc})", False) from None
