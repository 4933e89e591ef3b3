"""The layers' import rules (docs/architecture.md), checked on the source and on a running ECU.

fs_ecu.model   the shared model: numpy, PyYAML, the standard library
fs_ecu.can     frames: + python-can, cantools, fs_ecu.model; opendbc (the `toyota` extra, imported on use)
fs_ecu.ecu     the runtime: + fs_ecu.can and the CLI plumbing; never fs_ecu.vehicles, fs_ecu.logs,
               offline_reach, hil, numba, matplotlib or scipy (a vehicle computer installs `fs-ecu`
               without extras)
fs_ecu.vehicles  one folder per vehicle: + fs_ecu.ecu (the typed boundary it implements); opendbc
               (imported on use); never fs_ecu.logs, offline_reach, hil, numba, matplotlib or scipy
hil.vehicles   each vehicle's emulated car: fs_ecu, hil, python-can, cantools, numpy
fs_ecu.logs    log tools: anything but offline_reach and hil
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STDLIB = set(sys.stdlib_module_names) | {"__future__"}
RULES = {
    "fs_ecu/model": {"numpy", "yaml", "fs_ecu.model"},
    "fs_ecu/can": {"can", "cantools", "fs_ecu.can", "fs_ecu.model", "opendbc"},
    "fs_ecu/ecu": {"can", "cantools", "numpy", "yaml", "fs_ecu.model", "fs_ecu.can", "fs_ecu.ecu",
                   "fs_ecu.cli_runner", "fs_ecu.cli_paths"},
    "fs_ecu/vehicles": {"can", "cantools", "numpy", "yaml", "fs_ecu.model", "fs_ecu.can", "fs_ecu.ecu",
                        "fs_ecu.vehicles", "opendbc"},
    "hil/vehicles": {"can", "cantools", "numpy", "fs_ecu", "hil"},
}
FORBIDDEN = {"fs_ecu/logs": {"offline_reach", "hil"}}


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module imported anywhere in the file (function-level imports included)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError(f"{path}:{node.lineno}: relative import (the layers import absolutely)")
            out.append((node.lineno, node.module or ""))
    return out


def _allowed(name: str, allowed: set[str]) -> bool:
    top = name.split(".")[0]
    return top in STDLIB or any(name == a or name.startswith(a + ".") for a in allowed)


@pytest.mark.parametrize("folder", sorted(RULES))
def test_layer_imports_only_what_it_may(folder) -> None:
    bad = [f"{p.relative_to(ROOT)}:{line}: {name}"
           for p in sorted((ROOT / folder).rglob("*.py")) for line, name in _imports(p)
           if not _allowed(name, RULES[folder])]
    assert not bad, bad


@pytest.mark.parametrize("folder", sorted(FORBIDDEN))
def test_layer_avoids_what_it_must_not_import(folder) -> None:
    bad = [f"{p.relative_to(ROOT)}:{line}: {name}"
           for p in sorted((ROOT / folder).rglob("*.py")) for line, name in _imports(p)
           if name.split(".")[0] in FORBIDDEN[folder]]
    assert not bad, bad


def test_fs_ecu_run_works_without_the_extras() -> None:
    """`fs-ecu run` with numba, matplotlib, scipy, the solver, the HIL and the log tools unimportable."""
    code = textwrap.dedent('''
        import sys
        BLOCK = ("numba", "matplotlib", "scipy", "offline_reach", "hil", "fs_ecu.logs")
        class Block:
            def find_spec(self, name, path=None, target=None):
                if any(name == b or name.startswith(b + ".") for b in BLOCK):
                    raise ImportError(f"blocked: {name}")
        sys.meta_path.insert(0, Block())
        from fs_ecu.run import register
        import argparse
        from fs_ecu.cli_runner import run_cli
        p = argparse.ArgumentParser(prog="fs-ecu")
        register(p.add_subparsers(dest="command"))
        rc = run_cli("fs-ecu", p, ["run", "--interface", "virtual", "--channel", "lean-run-bus", "--duration", "0.3"])
        loaded = sorted(m for m in sys.modules if any(m == b or m.startswith(b + ".") for b in BLOCK))
        print("rc", rc, "loaded", loaded)
        sys.exit(rc)
    ''')
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert "rc 0 loaded []" in res.stdout
