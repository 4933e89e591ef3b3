"""Runs mutmut in this process with a configuration given on the command line.

mutmut 3 reads its settings from the ``pyproject.toml`` of the working directory; one project-wide
section cannot say "mutate this module against these tests". This driver replaces mutmut's
configuration reader with the JSON it is given, so each module runs with its own source file,
test selection and mutants folder, and the project's pyproject.toml stays untouched.

    python -m benchmarks.mutation.driver CONFIG_JSON run [MUTANT_PATTERN ...]
    python -m benchmarks.mutation.driver CONFIG_JSON collect OUT_JSON
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def _install_config(settings: dict[str, Any]) -> None:
    from mutmut import configuration

    def reader() -> Any:
        return lambda key, default: settings.get(key, default)

    configuration._config_reader = reader  # the one hook mutmut reads its settings through
    configuration.reset_config()


def _collect(mutants_dir: Path, out: Path) -> None:
    """Every mutant's status, and the diff of each one that did not die."""
    from mutmut.mutation.diff_apply import get_diff_for_mutant
    from mutmut.stats import status_by_exit_code

    rows = []
    for meta in sorted(mutants_dir.rglob("*.py.meta")):
        data = json.loads(meta.read_text(encoding="utf-8"))
        source = meta.with_suffix("").relative_to(mutants_dir)  # mutmut reads it under mutants_dir
        for name, code in sorted(data.get("exit_code_by_key", {}).items()):
            status = status_by_exit_code.get(code, "not checked") if code is not None else "not checked"
            row = {"name": name, "status": status}
            if status != "killed":
                row["diff"] = get_diff_for_mutant(name, path=source)
            rows.append(row)
    out.write_text(json.dumps(rows, indent=1), encoding="utf-8")


def main(argv: list[str]) -> int:
    settings = json.loads(argv[0])
    _install_config(settings)
    if argv[1] == "collect":
        _collect(Path(settings["mutants_dir"]), Path(argv[2]))
        return 0
    from mutmut.__main__ import cli

    cli.main(argv[1:], standalone_mode=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
