"""The layers' import rules (docs/architecture.md), checked on the source and on a running ECU.

fs_ecu.model   the shared model: numpy, PyYAML, the standard library
fs_ecu.can     frames: + python-can, cantools, fs_ecu.model; opendbc (the `toyota` extra, imported on use)
fs_ecu.ecu     the runtime: + fs_ecu.can and the CLI plumbing; never fs_ecu.vehicles, fs_ecu.logs,
               offline_reach, hil, numba, matplotlib or scipy (a vehicle computer installs `fs-ecu`
               without extras)
fs_ecu.compiled  fs_ecu.model's per-cycle functions compiled with numba (optional); the entry points that
               assemble an ECU pass it to the guard, which never imports it
fs_ecu.vehicles  one folder per vehicle: + fs_ecu.ecu (the typed boundary it implements); opendbc
               (imported on use); never fs_ecu.logs, offline_reach, hil, numba, matplotlib or scipy
hil.vehicles   each vehicle's emulated car: fs_ecu, hil, python-can, cantools, numpy
fs_ecu.logs    log tools: anything but offline_reach and hil

offline_reach is rooms whose folders are its layers (solver < sim < data < certify < tables < sweep;
show beside them): each room imports only the rooms below it, the shared helpers at the top level
and its own third-party libraries; only data/ reads drive logs (fs_ecu.logs), only sweep/ the HIL.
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
    "fs_ecu/compiled": {"numpy", "numba", "fs_ecu.model", "fs_ecu.compiled"},
}
FORBIDDEN = {"fs_ecu/logs": {"offline_reach", "hil"}}

# offline_reach's rooms: what each may import besides the standard library and its own folder.
REACH_HELPERS = {"offline_reach.progress", "offline_reach.eta", "offline_reach.cli_common", "offline_reach.law"}
REACH_BASE = {"numpy", "fs_ecu.model"} | REACH_HELPERS
REACH_ROOMS = {
    "solver": {"numba"},
    "sim": {"numba", "offline_reach.solver"},
    "data": {"offline_reach.sim", "fs_ecu.logs", "fs_ecu.cli_paths"},
    "certify": {"numba", "scipy", "offline_reach.sim", "offline_reach.data", "fs_ecu.cli_paths", "fs_ecu.compiled"},
    "tables": {"scipy", "offline_reach.solver", "offline_reach.sim", "offline_reach.certify", "fs_ecu.cli_paths"},
    "show": {"matplotlib", "mpl_toolkits", "fs_ecu.plots", "offline_reach.data", "fs_ecu.cli_paths"},
    "sweep": {"numba", "matplotlib", "distributed", "tqdm", "fs_ecu.plots", "fs_ecu.dask_scheduler", "hil", "offline_reach.data",
              "offline_reach.certify", "offline_reach.tables"},
}
# The top level of offline_reach: the package, the fs-reach dispatcher and the shared helpers.
REACH_TOP = {"__init__.py", "cli.py", "progress.py", "eta.py", "cli_common.py", "law.py"}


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


@pytest.mark.parametrize("room", sorted(REACH_ROOMS))
def test_offline_reach_room_imports_only_the_rooms_below(room) -> None:
    allowed = REACH_BASE | REACH_ROOMS[room] | {f"offline_reach.{room}"}
    bad = [f"{p.relative_to(ROOT)}:{line}: {name}"
           for p in sorted((ROOT / "offline_reach" / room).rglob("*.py")) for line, name in _imports(p)
           if not _allowed(name, allowed)]
    assert not bad, bad


def test_offline_reach_top_level_is_rooms_and_helpers() -> None:
    top = ROOT / "offline_reach"
    files = {p.name for p in top.iterdir() if p.is_file() and p.suffix == ".py"}
    rooms = {p.name for p in top.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert files == REACH_TOP, sorted(files ^ REACH_TOP)
    assert rooms == set(REACH_ROOMS), sorted(rooms ^ set(REACH_ROOMS))
    for room in REACH_ROOMS:   # every room but solver and sim registers its fs-reach commands itself
        assert (top / room / "cli.py").is_file() or room in ("solver", "sim"), room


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
