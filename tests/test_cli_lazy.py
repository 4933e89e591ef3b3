"""`fs-ecu` builds its parser without importing the subcommands it does not run."""

from __future__ import annotations

import subprocess
import sys

from fs_ecu.cli import COMMANDS, build_parser

CODE = """
import sys
from fs_ecu.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
heavy = sorted(m for m in ("numpy", "can", "cantools", "hil", "fs_ecu.run", "fs_ecu.logs.decode") if m in sys.modules)
print("HEAVY", heavy)
"""


def _heavy(*argv: str) -> tuple[list[str], str]:
    out = subprocess.run([sys.executable, "-c", CODE, *argv], capture_output=True, text=True, check=True).stdout
    return eval(out.rsplit("HEAVY", 1)[1]), out


def test_decode_help_imports_nothing_heavy():
    heavy, out = _heavy("decode", "--help")
    assert heavy == [] and "--format {csv,npz,parquet}" in out


def test_top_level_help_lists_every_command_without_importing_them():
    heavy, out = _heavy("--help")
    assert heavy == [] and all(cmd in out for cmd in COMMANDS)


def test_the_full_parser_still_has_every_command():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)
