"""The compiled decision (fs_ecu.compiled): the same functions as the ECU's plain Python, the same answers.

The guard takes an accelerator only where an entry point gives one; with it the certified decision
behind the actuator and the 4-D table reads run compiled. Every answer must be the plain path's, to
the bit: on random states over and beyond each shipped 4-D table's grid, on its nodes, and over a
whole closed loop of the real ECU (every CarControl of a cycle-by-cycle run the same).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from fs_ecu.compiled import NumbaAccelerator, accelerator, available  # noqa: E402
from fs_ecu.ecu.controls import Controls  # noqa: E402
from fs_ecu.ecu.guard import Guard, fast_lookup  # noqa: E402
from fs_ecu.model.config import load_config  # noqa: E402
from fs_ecu.model.lag_certified_rule import LagDecisionData, lag_decide  # noqa: E402
from fs_ecu.model.table import SafetyTable, default_table_path  # noqa: E402
from fs_ecu.ecu.interface import CarState  # noqa: E402

LAGGED = ("paper_lag", "toyota_rav4_tss2_lag")
ACC = NumbaAccelerator()


def _states(table: SafetyTable, n: int, seed: int) -> np.ndarray:
    """Random (gap, rel, ego, accel) over the grid and 10 % beyond every face, plus NaN accels."""
    rng = np.random.default_rng(seed)
    cols = []
    for a in table.axes:
        span = float(a[-1] - a[0])
        cols.append(rng.uniform(float(a[0]) - 0.1 * span, float(a[-1]) + 0.1 * span, n))
    z = np.stack(cols, axis=1)
    z[::97, 3] = math.nan
    return z


@pytest.mark.parametrize("profile", LAGGED)
def test_the_compiled_4d_read_is_the_plain_one_to_the_bit(profile: str) -> None:
    table = SafetyTable.load(default_table_path(profile))
    plain, compiled = fast_lookup(table), fast_lookup(table, ACC)
    z = _states(table, 20_000, 3)
    nodes = np.stack(np.meshgrid(*(a[::5] for a in table.axes), indexing="ij"), axis=-1).reshape(-1, 4)
    for g, r, e, a in np.concatenate([z, nodes]):
        want, got = plain(g, r, e, a), compiled(g, r, e, a)
        assert (want == got) or (math.isnan(want) and math.isnan(got)), (g, r, e, a, want, got)
    assert plain(1e9, 0.0, 10.0, 0.0) == compiled(1e9, 0.0, 10.0, 0.0)        # beyond the clamped far edge


@pytest.mark.parametrize("profile", LAGGED)
def test_the_compiled_decision_is_lag_decide_on_every_state(profile: str) -> None:
    table = SafetyTable.load(default_table_path(profile))
    cert = table.certificate()
    data = cert.data
    assert isinstance(data, LagDecisionData) and len(LagDecisionData._fields) == 15 and data._fields[-1] == "f"
    decide = ACC.lag_decider(data)
    rng = np.random.default_rng(7)
    z = _states(table, 20_000, 5)
    v_fs = rng.uniform(-5.0, 40.0, len(z))
    v_fs[::13] = math.nan
    known = rng.random(len(z)) < 0.5
    seen = set()
    for (g, r, e, a), v, k in zip(z, v_fs, known):
        want = lag_decide(g, r, e, a, v, bool(k), data)
        assert decide(g, r, e, a, v, bool(k)) == want, (g, r, e, a, v, k)
        seen.add(want)
    assert seen == {0, 1, 2}, seen                        # FS, the fallback and outside, all met


@pytest.mark.parametrize("profile", LAGGED)
def test_a_closed_loop_with_the_compiled_guard_is_the_plain_loop(profile: str) -> None:
    """The real core, fed the same drive cycle by cycle, plain and compiled: every CarControl equal."""
    cfg = load_config(profile)
    table = SafetyTable.load(default_table_path(profile))
    runs = []
    for acc in (None, ACC):
        controls = Controls(cfg, table, accelerator=acc)
        assert controls.guard.decision == ("python" if acc is None else "compiled")
        out = []
        t = np.arange(0.0, 120.0, controls.cmd_period)
        gap = 30.0 + 22.0 * np.sin(t / 7.0)
        rel = 4.0 * np.sin(t / 2.3)
        ego = np.clip(14.0 + 8.0 * np.sin(t / 11.0), 0.0, None)
        for k, now in enumerate(t):
            acc_meas = 0.0 if k == 0 else float((ego[k] - ego[k - 1]) / controls.cmd_period)
            cs = CarState(float(ego[k]), True, float(gap[k]), float(rel[k]), True, True, True, True,
                          ego_accel=acc_meas)
            out.append(controls.step(cs, float(now)))
        runs.append(out)
    assert runs[0] == runs[1]
    states = {c.guard_state for c in runs[0]}
    assert len(states) >= 2, states                      # the loop met more than one guard state


def test_auto_is_the_accelerator_where_numba_is_installed_and_off_is_none() -> None:
    assert available()
    assert isinstance(accelerator("auto"), NumbaAccelerator) and isinstance(accelerator("on"), NumbaAccelerator)
    assert accelerator("off") is None
    with pytest.raises(ValueError, match="'auto', 'on' or 'off'"):
        accelerator("fast")


def test_a_3d_certificate_keeps_the_plain_decision() -> None:
    cfg = load_config("paper")
    guard = Guard(cfg, SafetyTable.load(default_table_path("paper")), accelerator=ACC)
    assert guard.decision == "python" and guard.certificate_use == "used"


@pytest.mark.parametrize("mode,said", [("on", "decision=compiled"), ("off", "decision=python")])
def test_fs_ecu_run_says_which_decision_runs(mode: str, said: str, capsys) -> None:
    from fs_ecu.cli import main as ecu_main
    rc = ecu_main(["run", "--interface", "virtual", "--channel", f"compiled-{mode}", "--config", "paper_lag",
                   "--duration", "0.3", "--compiled", mode])
    out = capsys.readouterr()
    assert rc == 0 and said in out.out + out.err


def test_compiled_on_without_numba_is_one_line_exit_2() -> None:
    import subprocess
    import sys
    import textwrap
    from pathlib import Path
    code = textwrap.dedent('''
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name == "numba" or name.startswith("numba."):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        from fs_ecu.cli import main
        sys.exit(main(["run", "--interface", "virtual", "--channel", "no-numba", "--config", "paper_lag",
                       "--duration", "0.2", "--compiled", "on"]))
    ''')
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=Path(__file__).resolve().parent.parent)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--compiled on" in lines[0] and "fs-ecu[reach]" in lines[0], lines


@pytest.mark.parametrize("profile", LAGGED)
def test_the_guard_runs_the_compiled_reads_and_decides_as_the_plain_guard(profile: str) -> None:
    """Two guards on one 4-D table, plain and compiled, fed the same states: the compiled one reads its
    tables and decides through the compiled functions, and every state, value and flag is the plain one's."""
    cfg = load_config(profile)
    table = SafetyTable.load(default_table_path(profile))
    plain, fast = Guard(cfg, table), Guard(cfg, table, accelerator=ACC)
    assert plain.decision == "python" and fast.decision == "compiled"
    assert fast._lookup.__module__ == fast._fallback_lookup.__module__ == "fs_ecu.compiled.guard"
    assert plain._lookup.__module__ == "fs_ecu.ecu.guard"
    rng = np.random.default_rng(11)
    z = _states(table, 6_000, 13)
    z[::17, 3] = 0.0                                     # a measured acceleration inside the axis
    v_nom = rng.uniform(-2.0, 40.0, len(z))
    v_nom[::11] = math.nan
    kinds = set()
    for (g, r, e, a), v in zip(z, v_nom):
        s1, s2 = plain.evaluate(g, r, e, True, a, v), fast.evaluate(g, r, e, True, a, v)
        got = (s2, fast.known, fast.outside_certified, fast.value, fast.fallback_value)
        want = (s1, plain.known, plain.outside_certified, plain.value, plain.fallback_value)
        assert all(x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)) for x, y in zip(got, want)), \
            (g, r, e, a, v, got, want)
        kinds.add((s1, plain.known))
    assert len(kinds) >= 4, kinds                          # NOMINAL / OVERRIDE, known or not, off the grid
