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


# --------------------------------------------------------------- a small 4-D table (built once per session)
SMALL_4D_CONFIG = """name: small4d
profile: paper
grid:
  gap: [0.0, 160.0, 21]
  rel_speed: [-20.0, 15.0, 11]
  ego_speed: [0.0, 35.0, 11]
  ego_accel: [-5.3, 3.5, 7]
actuator: {tau_lo: 0.2, tau_hi: 0.6, dead_time_max: 0.1}
horizon_s: 4.0
"""


@pytest.fixture(scope="session")
def small_4d_table_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """paper's loop behind tau_a in [0.2, 0.6] s, dead time <= 0.1 s on a 21 x 11 x 11 x 7 grid, T = 4 s:
    built, tightened and verified (2,000 samples), not certified (seconds)."""
    from offline_reach.tables.build import BuildSettings, build_table
    folder: Path = tmp_path_factory.mktemp("small4d")
    (folder / "small4d.yaml").write_text(SMALL_4D_CONFIG)
    result = build_table(folder / "small4d.yaml", folder / "t4.npz",
                         BuildSettings(verify_samples=2000, samples_per_round=2000, certify=False), quiet=True)
    assert result.written and result.passed
    return folder / "t4.npz"
