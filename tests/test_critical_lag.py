"""`fs-reach critical-lag`: the certified share of drive states falls with the lag, the critical lag is
where it crosses the target, and bad input is one line, exit 2.

On a synthetic drive (written here): steady following at 2 s headway (well inside F behind a quick
actuator) and close following at 0.8 s (outside it behind a slow one).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from offline_reach.sweep.critical_lag import certified_share, critical_lag, drive_states
from offline_reach.cli import main as fs_reach_main
from offline_reach.data.fractions import load_drive


def _drive(path: Path, headways: list[float], speed: float = 20.0) -> Path:
    rows = ["t_s,ego_speed_mps,lead_gap_m,rel_speed_mps,ego_accel_mps2"]
    t = 0.0
    for h in headways:
        for _ in range(20):
            rows.append(f"{t:.3f},{speed:.4f},{h * speed:.2f},0.0000,0.0000")
            t += 1.0
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture()
def far_drive(tmp_path: Path) -> Path:
    return _drive(tmp_path / "far.csv", [2.5])


def test_the_share_falls_with_the_lag_and_the_critical_lag_is_where_it_crosses(tmp_path: Path) -> None:
    base = load_config("paper")
    states = drive_states([load_drive(_drive(tmp_path / "mixed.csv", [1.0, 1.4, 1.8, 2.4, 3.0]))])
    assert states.shape == (100, 4)
    shares = [certified_share(base, states, 0.2, t, 0.1, 0.4) for t in (0.1, 0.4, 0.8, 1.2)]
    assert shares == sorted(shares, reverse=True) and shares[0] > shares[-1]
    r = critical_lag(base, states, 0.4, 0.1, taus=(0.1, 0.4, 0.8, 1.2), target=shares[1])
    assert r.critical is not None and 0.4 <= r.critical < 0.8
    assert certified_share(base, states, 0.2, r.critical, 0.1, 0.4) >= shares[1]
    assert certified_share(base, states, 0.2, r.critical + 0.02, 0.1, 0.4) < shares[1]
    # knowing the acceleration (the recorded one plus the estimate's bound) never certifies less
    assert certified_share(base, states, 0.2, 0.4, 0.1, 0.4) >= certified_share(base, states, 0.2, 0.4, 0.1, 0.4,
                                                                                measured=False)


def test_a_larger_criterion_headway_certifies_no_more(tmp_path: Path) -> None:
    base = load_config("paper")
    states = drive_states([load_drive(_drive(tmp_path / "m.csv", [0.9, 1.3, 1.7]))])
    s = [certified_share(base, states, 0.2, 0.3, 0.1, h) for h in (0.2, 0.4, 0.8)]
    assert s[0] >= s[1] >= s[2]


def test_the_command_writes_its_table_and_figure(far_drive: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    out.mkdir()
    rc = fs_reach_main(["critical-lag", "paper", "--data", str(far_drive), "--h", "0.4", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "paper, criterion h 0.4 s, dead time 0.1 s: critical tau_hi" in text
    assert {p.name for p in out.iterdir()} == {"critical_lag.json", "critical_lag.md", "critical_lag.png"}
    assert "| paper | 0.4 s | 0.1 s |" in (out / "critical_lag.md").read_text()


@pytest.mark.parametrize("args, says", [
    (["paper", "--target", "1.5"], "--target must be a share"),
    (["paper", "--dead-time", "-1"], "--dead-time must be in [0, 2] s"),
    (["no_such_profile"], "cannot use profile"),
])
def test_bad_input_is_one_line_exit_2(args: list[str], says: str, far_drive: Path,
                                      capsys: pytest.CaptureFixture) -> None:
    assert fs_reach_main(["critical-lag", *args, "--data", str(far_drive)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_drives_without_a_moving_lead_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    stopped = _drive(tmp_path / "stopped.csv", [2.0], speed=0.0)
    assert fs_reach_main(["critical-lag", "paper", "--data", str(stopped)]) == 2
    assert "no moving state with a lead" in capsys.readouterr().err
    assert np.isfinite(drive_states([load_drive(stopped)], moving=0.0)).all()
