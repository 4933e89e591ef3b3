"""`fs-ecu` command line: builds the argparse parser from the subcommand modules, lazily.

Each module in :data:`SUBCOMMAND_MODULES` has ``register(subparsers)``, which adds its
subcommands and sets ``func`` (``args -> exit code``) on each. Why lazily: those modules
import python-can, numpy, the HIL...; :func:`main` imports only the module of the command
being run (``fs-ecu decode --help`` starts in a fraction of the time), and lists the others
by their one-line help. :func:`fs_ecu.cli_runner.run_cli` maps errors and Ctrl-C to one
line and an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from fs_ecu.cli_runner import add_version, run_cli

__all__ = ["build_parser", "main", "SUBCOMMAND_MODULES", "COMMANDS"]

# One line per subcommand module.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "fs_ecu.run",    # run: the ECU on a bus
    "hil.demo",          # demo: a scripted vehicle side against it
    "fs_ecu.logs.cli",   # decode, overlay
    "fs_ecu.logs.identify.cli",   # identify
    "fs_ecu.maneuvers_cli",       # maneuvers
)

# command -> (its module, its one-line help): what `fs-ecu --help` lists without importing the modules
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("fs_ecu.run", "run the ECU on a CAN bus until SIGINT/SIGTERM"),
    "demo": ("hil.demo", "scripted lead-braking run on the virtual bus, printing a trace"),
    "decode": ("fs_ecu.logs.cli", "decode CAN logs into gap / rel_speed / ego_speed time series"),
    "overlay": ("fs_ecu.logs.cli", "overlay driving data on the safe sets of safety tables"),
    "identify": ("fs_ecu.logs.identify.cli", "fit the car's actuator (lag, dead time) to a log of the maneuvers"),
    "maneuvers": ("fs_ecu.maneuvers_cli", "drive openpilot's longitudinal maneuvers on a real bus (cruise engaged)"),
}


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first argument that is not an option)."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with `argv`, only the module of the command in it is imported (others are listed)."""
    parser = argparse.ArgumentParser(
        prog="fs-ecu",
        description="Modified FollowerStopper car-following ECU on CAN with an HJ-reachability runtime guard.",
    )
    add_version(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    if argv is None:
        modules = list(SUBCOMMAND_MODULES)
    else:
        cmd = _command_of(argv)
        modules = [COMMANDS[cmd][0]] if cmd else []
    for name in SUBCOMMAND_MODULES:  # in this order, so `fs-ecu --help` lists the commands as always
        if name in modules:
            importlib.import_module(name).register(sub)
            continue
        for cmd, (module, help_text) in COMMANDS.items():
            if module == name:
                sub.add_parser(cmd, help=help_text, add_help=False)  # listed only; not the command being run
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    return run_cli("fs-ecu", build_parser(args), args)


if __name__ == "__main__":  # python -m fs_ecu.cli
    sys.exit(main())
