"""Shared pytest fixtures. Part-specific helpers live in tests/<part>_helpers.py."""

from __future__ import annotations

from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = PROJECT_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real driving data beside the project (../shared/data); skip when absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real driving data not found at {SHARED_DATA} (it is not part of the project)")
    return SHARED_DATA


# --------------------------------------------------------------- socketcan (hil/vcan)
# Tests marked `socketcan` need a real SocketCAN vcan0. They run under the runner
# (`python -m hil.vcan -- python -m pytest -m socketcan`, docs/socketcan.md), which brings
# vcan0 up on the host or in a VM and sets FS_ECU_VCAN_REQUIRED=1: there a missing vcan0 is
# an error, never a silent skip. Elsewhere they are skipped with the reason.
def _vcan0_up() -> bool:
    try:
        return bool(int((Path("/sys/class/net/vcan0") / "flags").read_text(), 16) & 0x1)
    except (OSError, ValueError):
        return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    socketcan = [item for item in items if item.get_closest_marker("socketcan")]
    if not socketcan or _vcan0_up():
        return
    import os

    if os.environ.get("FS_ECU_VCAN_REQUIRED") == "1":
        raise pytest.UsageError("FS_ECU_VCAN_REQUIRED=1 (set by python -m hil.vcan) but no vcan0 is up: "
                                "the socketcan tests would not run")
    skip = pytest.mark.skip(reason="no SocketCAN vcan0 up (this host's kernel may lack CAN): run them with "
                                   "`python -m hil.vcan -- python -m pytest -m socketcan` (docs/socketcan.md)")
    for item in socketcan:
        item.add_marker(skip)
