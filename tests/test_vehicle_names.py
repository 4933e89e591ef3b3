"""A vehicle's name lives in its folders and the registry only: the rest of the code knows none.

The code outside ``fs_ecu/vehicles/<name>/`` and ``hil/vehicles/<name>/`` reaches a vehicle by a
name it is given (``--vehicle``, a profile, ``ReplayOptions.vehicle``), through ``fs_ecu.vehicles``
(the registry: the folders' names) and ``hil.vehicles``. Checked here on every identifier and
string of the code (imports, names, attributes, arguments, string constants); docstrings and
comments may name the car they describe, as the docs do.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from fs_ecu.vehicles import get_vehicle, vehicle_names
from hil.vehicles import hil_vehicle

ROOT = Path(__file__).resolve().parent.parent
NAMES = re.compile(r"toyota|rav4|tss2", re.IGNORECASE)
#: the packages whose code is checked (tests, benchmarks, docs and data files may name a vehicle)
PACKAGES = ("fs_ecu", "hil", "offline_reach")
#: where vehicle names belong
OWN = ("fs_ecu/vehicles/", "hil/vehicles/")


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def vehicle_names_in(source: str) -> list[tuple[int, str]]:
    """(line, text) of every identifier or string (docstrings aside) that names a vehicle."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    hits = []
    for node in ast.walk(tree):
        texts: list[str] = []
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            texts = [node.value]
        elif isinstance(node, ast.Name):
            texts = [node.id]
        elif isinstance(node, ast.Attribute):
            texts = [node.attr]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            texts = [node.name]
        elif isinstance(node, ast.arg):
            texts = [node.arg]
        elif isinstance(node, ast.keyword) and node.arg:
            texts = [node.arg]
        elif isinstance(node, ast.alias):
            texts = [node.name, node.asname or ""]
        elif isinstance(node, ast.ImportFrom):
            texts = [node.module or ""]
        hits += [(getattr(node, "lineno", 0), t) for t in texts if NAMES.search(t)]
    return hits


def test_the_checker_sees_identifiers_and_strings_not_docstrings_or_comments() -> None:
    src = '"""A RAV4."""\n# a toyota\nx = "toyota_rav4_tss2"\nfrom a.toyota import b\ndef f(tss2=1):\n    """TSS2."""\n'
    assert sorted(t for _l, t in vehicle_names_in(src)) == ["a.toyota", "toyota_rav4_tss2", "tss2"]


def test_no_vehicle_name_outside_the_vehicles_folders() -> None:
    bad = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(OWN):
                continue
            bad += [f"{rel}:{line}: {text!r}" for line, text in vehicle_names_in(path.read_text(encoding="utf-8"))]
    assert not bad, bad


def test_every_vehicle_folder_registers_itself_and_has_a_hil_side() -> None:
    names = vehicle_names()
    assert "fs_ecu" in names and len(names) >= 2
    for name in names:
        assert get_vehicle(name).name == name
        side = hil_vehicle(name)
        assert callable(side.make_loop) and isinstance(side.DEFAULT_ORIGINAL, str)
    hil_folders = sorted(p.name for p in (ROOT / "hil" / "vehicles").iterdir() if (p / "__init__.py").is_file())
    assert hil_folders == list(names)
