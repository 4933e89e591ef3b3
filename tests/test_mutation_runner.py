"""The mutation runner's own logic (benchmarks/mutation): ids, the equivalents file, changed lines -> mutants.

mutmut itself is not run here (minutes per module); `python -m benchmarks.mutation` is the benchmark.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from benchmarks.mutation import run
from benchmarks.mutation.modules import MODULES, by_name

DIFF = """--- fs_ecu/can/crc.py
+++ fs_ecu/can/crc.py
@@ -1,5 +1,5 @@
 def frame_crc(frame_id, payload):
-    crc = table[0xFF ^ (frame_id & 0xFF)]
+    crc = table[0xFF ^ (frame_id & 0xFE)]
     return crc
"""


def test_a_mutant_id_ignores_its_number_and_indentation_but_not_its_change() -> None:
    a = run.mutant_id("fs_ecu.can.crc.x_frame_crc__mutmut_3", DIFF)
    assert a == run.mutant_id("fs_ecu.can.crc.x_frame_crc__mutmut_17", DIFF.replace("    crc", "  crc"))
    assert a != run.mutant_id("fs_ecu.can.crc.x_frame_crc__mutmut_3", DIFF.replace("0xFE", "0x7F"))
    assert a != run.mutant_id("fs_ecu.can.crc.x_crc8_sae_j1850__mutmut_3", DIFF)


def test_every_equivalent_entry_needs_a_reason(tmp_path: Path) -> None:
    good = tmp_path / "eq.yaml"
    good.write_text("- id: abc\n  module: crc\n  reason: the value is masked again below\n")
    assert run.load_equivalent(good)["abc"]["module"] == "crc"
    bad = tmp_path / "bad.yaml"
    bad.write_text("- id: abc\n  module: crc\n  reason: ''\n")
    with pytest.raises(ValueError, match="reason"):
        run.load_equivalent(bad)
    assert all(e["module"] in {m.name for m in MODULES} for e in run.load_equivalent().values())


def test_every_listed_module_has_its_files_and_tests() -> None:
    for m in MODULES:
        if run.module_files(m):                     # a module being moved is skipped with a note, not an error
            assert all((run.ROOT / t).is_file() for t in m.tests), m
    with pytest.raises(KeyError, match="unknown module"):
        by_name(["crc", "no_such"])


def test_changed_lines_name_the_functions_and_methods_mutmut_mangles(tmp_path: Path) -> None:
    src = run.ROOT / "fs_ecu" / "can" / "rx_state.py"
    text = src.read_text().splitlines()
    line_fresh = next(i for i, ln in enumerate(text, 1) if "def fresh" in ln) + 2
    pats = run.function_patterns(Path("fs_ecu/can/rx_state.py"), {line_fresh, 1})
    assert pats == ["fs_ecu.can.rx_state.xǁMessageStateǁfresh__mutmut_*"]
    crc = run.function_patterns(Path("fs_ecu/can/crc.py"), set(range(1, 200)))
    assert crc == [f"fs_ecu.can.crc.x_{f}__mutmut_*" for f in ("_make_table", "crc8_sae_j1850", "frame_crc")]


def test_changed_lines_come_from_git_diff(tmp_path: Path) -> None:
    def git(*args: str) -> None:
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    git("init", "-q")
    f = tmp_path / "m.py"
    f.write_text("a = 1\nb = 2\nc = 3\n")
    git("add", "m.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    f.write_text("a = 1\nb = 20\nc = 3\nd = 4\n")
    assert run.changed_lines("HEAD", [Path("m.py")], root=tmp_path) == {"m.py": {2, 4}}


def test_a_run_of_some_modules_replaces_only_their_rows_in_the_docs_table() -> None:
    from benchmarks.mutation.modules import by_name
    from benchmarks.mutation.run import ModuleResult, format_table, merged_table

    crc, guard = by_name(["crc", "guard"])
    old = format_table([ModuleResult(crc, [{"status": "killed"}] * 4 + [{"status": "survived"}]),
                        ModuleResult(guard, [{"status": "killed"}] * 9 + [{"status": "survived", "equivalent": "x"}])])
    new = merged_table([ModuleResult(guard, [{"status": "killed"}] * 3 + [{"status": "survived"}])], old)
    rows = {ln.split()[0]: ln.split() for ln in new.splitlines()[2:]}
    assert list(rows) == ["crc", "guard", "all"]                         # the modules' order, then the sum
    assert rows["crc"][1:5] == ["5", "4", "0", "1"] and rows["crc"][5] == "80.0"   # kept from the old table
    assert rows["guard"][1:5] == ["4", "3", "0", "1"] and rows["guard"][5] == "75.0"
    assert rows["all"][1:5] == ["9", "7", "0", "2"] and rows["all"][5] == "77.8"
