"""`fs-ecu` command line: builds the argparse parser from the subcommand modules.

Each module in :data:`SUBCOMMAND_MODULES` has ``register(subparsers)``, which
adds its subcommands and sets ``func`` (``args -> exit code``) on each.
:func:`fs_ecu.cli_runner.run_cli` maps errors and Ctrl-C to one line and an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from fs_ecu import __version__
from fs_ecu.cli_runner import run_cli

__all__ = ["build_parser", "main", "SUBCOMMAND_MODULES"]

# One line per subcommand module.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "fs_ecu.ecu.run",    # run: the ECU on a bus
    "hil.demo",          # demo: a scripted vehicle side against it
    "fs_ecu.logs.cli",   # decode, overlay
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fs-ecu",
        description="Modified FollowerStopper car-following ECU on CAN with an HJ-reachability runtime guard.",
    )
    parser.add_argument("--version", action="version", version=f"fs-ecu {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("fs-ecu", build_parser(), argv)


if __name__ == "__main__":  # python -m fs_ecu.cli
    sys.exit(main())
