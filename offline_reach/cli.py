"""`fs-reach`: build, verify, show and export safety tables (argument parsing and printing only).

    fs-reach build CONFIG -o TABLE       solve (HJ) + tighten (soundness) + verify, atomic write
    fs-reach verify TABLE [--samples N] [--seed S] [--hold SECONDS] [--json OUT]
    fs-reach show TABLE -o fig.png [--data CSV ...]   (+ slices of W when the table is certified)
    fs-reach export TABLE --format c -o table.h
    fs-reach edges TABLE [-o OUT]        check the far-edge clamps, re-verify, write the record
    fs-reach data-fractions [TABLE ...] --data CSV ...
    fs-reach certify TABLE [--write] [-o OUT]   the sampled-data invariant set W (docs/certify.md)
    fs-reach sweep SPEC.yaml -o DIR [--workers N | --scheduler tcp://host:8786] [--data-dir DIR]

Exit status (fs_ecu.cli_runner): 0 success, 1 the table failed verification,
2 bad input (usage, missing or corrupt table/config/data file, an output that
cannot be written; all checked before any work), 130 interrupted (Ctrl-C; no
partial table is ever left behind: writes are temp file + rename), 143 SIGTERM
(handled as Ctrl-C). `verify`
and `build` say up front how long the sampled checks will take; `--quick`
makes them a smoke test of seconds. Each room of offline_reach registers its own
commands (ROOMS below); the build pipeline itself is offline_reach/tables/build.py; progress bars (tqdm, stderr) are silent with -q.
"""

from __future__ import annotations

import argparse
import sys
from importlib import import_module
from typing import Sequence

from fs_ecu.cli_runner import add_version, run_cli
from offline_reach.cli_common import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK

__all__ = ["main", "EXIT_OK", "EXIT_FAILED", "EXIT_INPUT", "EXIT_INTERRUPTED"]

# The rooms with commands, in the order of `fs-reach --help`; each has a cli.py with register(sub).
ROOMS = ("tables", "show", "data", "certify", "sweep")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fs-reach", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version(p)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for room in ROOMS:
        import_module(f"offline_reach.{room}.cli").register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("fs-reach", _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
