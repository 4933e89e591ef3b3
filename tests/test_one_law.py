"""One law, one limiter: a single definition of each, run by the ECU and compiled by offline_reach.

* On the source (AST): of every function in fs_ecu, offline_reach and hil, only fs_ecu.model's
  fs_law forms a switching gap (omega with 1/(2 alpha)) or interpolates between two of them, and
  only rise_limited grows a rise rate by the jerk (the detectors find the copies they replaced).
* The compiled functions (the law, the limiter, the actuator's step) are numba's compilation of those
  very function objects, and every
  cached kernel that reaches them is declared with law_jit (its cache goes stale with the law).
* Bit for bit on 10^5 states (region switches to the ulp, the v_rel* and v clips): the ECU's
  scalar path, the array path, the compiled law, the kernels' command and the certificate's
  fs_command; the ECU's CommandLimiter and the compiled rise_limited on random command sequences.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.ecu.limiter import CommandLimiter
from fs_ecu.model import controller, limiter
from fs_ecu.model.config import load_config
from fs_ecu.model.controller import FollowerStopperParams, follower_stopper
from law_helpers import straddling_states

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted(p for folder in ("fs_ecu", "offline_reach", "hil") for p in (ROOT / folder).rglob("*.py"))
OMEGA = re.compile(r"omega|^om\d?$|_OM\d")
ALPHA = re.compile(r"alpha|inv2a|^al\d?$|_AL\d")
GAP_X = re.compile(r"^x\d$")


def _ids(node: ast.AST) -> set[str]:
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name):
            out.add(n.id)
        elif isinstance(n, ast.Attribute):
            out.add(n.attr)
    return out


def _functions() -> list[tuple[str, ast.FunctionDef]]:
    out = []
    for path in SOURCES:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        out += [(f"{path.relative_to(ROOT)}:{fn.name}", fn) for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef)]
    return out


def _forms_switching_gap(fn: ast.FunctionDef) -> bool:
    """x_j = omega_j + v_rel*^2 / (2 alpha_j) + ...: one arithmetic expression reading an omega and an alpha."""
    for n in ast.walk(fn):
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Add):
            ids = _ids(n)
            if any(OMEGA.search(i) for i in ids) and any(ALPHA.search(i) for i in ids):
                return True
    return False


def _operand(node: ast.AST) -> str:
    """The name of a plain or indexed operand (x2, x2[m], law.x2), else ''."""
    while isinstance(node, ast.Subscript):
        node = node.value
    return node.id if isinstance(node, ast.Name) else (node.attr if isinstance(node, ast.Attribute) else "")


def _interpolates_regions(fn: ast.FunctionDef) -> bool:
    """(gap - x_j) / (x_k - x_j): a division by the width between two switching gaps."""
    return any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div) and isinstance(n.right, ast.BinOp)
               and isinstance(n.right.op, ast.Sub) and GAP_X.match(_operand(n.right.left))
               and GAP_X.match(_operand(n.right.right)) for n in ast.walk(fn))


def _grows_rate_by_jerk(fn: ast.FunctionDef) -> bool:
    """rate + max_jerk * dt: the rise limiter's step."""
    return any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Mult) and "max_jerk" in _ids(n)
               for n in ast.walk(fn))


@pytest.mark.parametrize("detector, only", [
    (_forms_switching_gap, "fs_ecu/model/controller.py:fs_law"),
    (_interpolates_regions, "fs_ecu/model/controller.py:fs_law"),
    (_grows_rate_by_jerk, "fs_ecu/model/limiter.py:rise_limited"),
])
def test_one_function_body_defines_it(detector, only) -> None:
    found = [name for name, fn in _functions() if detector(fn)]
    assert found == [only]


def test_the_detectors_find_a_copy() -> None:
    # the shapes the law and the limiter had where they were copied (a kernel's branch-free law, the loop's limiter)
    copy = ast.parse("def f(gap, rel, ego, om, inv2a, hh, r):\n"
                     "    x1 = om[0] + rel * rel * inv2a[0] + hh[0] * ego\n"
                     "    x2 = om[1] + rel * rel * inv2a[1] + hh[1] * ego\n"
                     "    return r * (gap - x1) / (x2 - x1)\n"
                     "def g(lim_rate, max_jerk, T):\n"
                     "    return lim_rate + max_jerk * T\n")
    f, g = (n for n in copy.body if isinstance(n, ast.FunctionDef))
    assert _forms_switching_gap(f) and _interpolates_regions(f) and _grows_rate_by_jerk(g)
    assert not _forms_switching_gap(g)


def test_the_compiled_functions_are_the_models_own() -> None:
    from offline_reach import law
    assert law.fs_law.py_func is controller.fs_law
    assert law.fallback_law.py_func is controller.fallback_law
    assert law.rise_limited.py_func is limiter.rise_limited
    from offline_reach.certify import flow, sim as certify_sim
    from offline_reach.sim import kernels
    assert kernels.fs_law is law.fs_law and kernels.fallback_law is law.fallback_law
    assert flow.fs_law is law.fs_law
    assert certify_sim.rise_limited is law.rise_limited and certify_sim.fallback_law is law.fallback_law
    from fs_ecu.model import actuator
    assert law.advance_actuator.py_func is actuator.advance_actuator
    assert law.hold_at_standstill.py_func is actuator.hold_at_standstill
    assert kernels.advance_actuator is law.advance_actuator and kernels.hold_at_standstill is law.hold_at_standstill


def _jit_decorator(fn: ast.FunctionDef) -> str | None:
    for d in fn.decorator_list:
        call = d.func if isinstance(d, ast.Call) else d
        name = call.id if isinstance(call, ast.Name) else getattr(call, "attr", None)
        if name in ("njit", "jit", "law_jit"):
            return name
    return None


def test_every_cached_kernel_that_reaches_the_law_is_declared_with_law_jit() -> None:
    kernels = {}
    for path in sorted((ROOT / "offline_reach").rglob("*.py")):
        if path == ROOT / "offline_reach" / "law.py":
            continue       # the compiled law itself: cached on the model's own files
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(fn, ast.FunctionDef) and _jit_decorator(fn):
                kernels[f"{path.relative_to(ROOT)}:{fn.name}"] = fn
    reach = {"fs_law", "fallback_law", "rise_limited", "advance_actuator", "hold_at_standstill", "law_from_array",
             "command_array"}
    while True:   # the names that reach the law, through any chain of calls
        more = {k.split(":")[1] for k, fn in kernels.items()
                if any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in reach
                       for n in ast.walk(fn))} - reach
        if not more:
            break
        reach |= more
    reaching = {k for k in kernels if k.split(":")[1] in reach}
    assert {"offline_reach/sim/kernels.py:min_target_kernel", "offline_reach/sim/kernels.py:lagged_min_target_kernel",
            "offline_reach/certify/flow.py:period_boxes",
            "offline_reach/certify/sim.py:closed_loop", "offline_reach/certify/game.py:transitions"} <= reaching
    bad = sorted(k for k in reaching if _jit_decorator(kernels[k]) != "law_jit")
    assert not bad, bad


def test_law_jit_puts_the_laws_fingerprint_in_the_cache_stamp() -> None:
    from offline_reach.sim import kernels
    from offline_reach.law import LAW_STAMP
    stamp = kernels.min_target_kernel._cache._cache_file._source_stamp
    assert stamp[1] == LAW_STAMP and len(LAW_STAMP) == 64


PARAMS = [FollowerStopperParams(), FollowerStopperParams.original(),
          FollowerStopperParams(h=(0.2, 0.9, 2.4), omega=(3.0, 6.0, 9.0), alpha=(2.0, 0.7, 0.7), r=25.0)]


@pytest.mark.parametrize("p", PARAMS, ids=["modified", "original", "other"])
def test_ecu_and_compiled_law_agree_bit_for_bit(p: FollowerStopperParams) -> None:
    from offline_reach.certify.flow import P_LAW, P_SIZE, fs_command
    from offline_reach.sim.kernels import _command, command_of
    from offline_reach.law import command_array
    gap, rel, ego = straddling_states(np.random.default_rng(23), 34_000, p)     # ~10^5 states
    ecu = [follower_stopper(g, r, e, p) for g, r, e in zip(gap.tolist(), rel.tolist(), ego.tolist())]
    v_ecu = np.array([v for v, _ in ecu])
    reg_ecu = np.array([k for _, k in ecu], dtype=np.int8)
    assert set(reg_ecu.tolist()) == {0, 1, 2, 3}
    v_c, reg_c = command_array(gap, rel, ego, p)
    assert np.array_equal(v_c, v_ecu) and np.array_equal(reg_c, reg_ecu)
    v_a, reg_a = follower_stopper(gap, rel, ego, p)
    assert np.array_equal(v_a, v_ecu) and np.array_equal(reg_a, reg_ecu)
    pv = np.zeros(P_SIZE)
    pv[P_LAW:P_LAW + len(p.law)] = p.law
    law, cmd = command_of(p)
    some = slice(0, None, 10)      # the compiled functions called one by one from Python: a tenth is enough
    for g, r, e, v in zip(gap[some], rel[some], ego[some], v_ecu[some]):
        assert fs_command(g, r, e, pv) == v and _command(g, r, e, law, cmd) == v


def test_fallback_ecu_and_compiled_agree_bit_for_bit() -> None:
    from offline_reach.law import command_array
    fb = load_config("paper").fallback()
    ego = np.concatenate([np.random.default_rng(2).uniform(0.0, 40.0, 10_000), [0.0, fb.offset, np.nextafter(fb.offset, 0)]])
    ecu = np.array([controller.fallback_brake(0.0, 0.0, e, fb)[0] for e in ego.tolist()])
    assert np.array_equal(command_array(np.zeros_like(ego), np.zeros_like(ego), ego, fb)[0], ecu)


def test_ecu_limiter_and_compiled_rise_limited_agree_bit_for_bit() -> None:
    from offline_reach.law import rise_limited
    rng = np.random.default_rng(11)
    ecu = CommandLimiter(r=30.0, max_accel=1.5, max_jerk=5.0, failsafe_decel=2.0)
    ecu.reset(10.0)
    value, rate = ecu.value, ecu.rate
    targets = np.where(rng.random(20_000) < 0.7, rng.uniform(0.0, 30.0, 20_000), 30.0)
    dts = rng.choice([0.05, 0.03, 0.0, 1e-4, 0.2], 20_000)
    for target, dt in zip(targets.tolist(), dts.tolist()):
        out = ecu.engaged(target, dt)
        value, rate = rise_limited(value, rate, target, dt, 1.5, 5.0)
        assert (out, ecu.rate) == (value, rate)
