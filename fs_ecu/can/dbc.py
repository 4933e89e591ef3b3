"""Loading the DBC files shipped with the package (``dbc/`` in the source tree, ``fs_ecu._dbc`` installed)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import cast

import cantools

__all__ = ["dbc_path", "load_dbc"]


def dbc_path(name: str = "fs_ecu.dbc") -> Path:
    """Path of a DBC shipped with the package (``dbc/`` in the source tree)."""
    try:
        candidate = Path(str(resources.files("fs_ecu._dbc") / name))
        if candidate.exists():
            return candidate
    except ModuleNotFoundError:
        pass
    candidate = Path(__file__).resolve().parents[2] / "dbc" / name
    if candidate.exists():
        return candidate
    raise FileNotFoundError(f"DBC {name!r} not found in the package or in ./dbc")


def load_dbc(path: str | Path | None = None) -> cantools.database.can.Database:
    db = cantools.database.load_file(str(path or dbc_path()), strict=True)
    # load_file returns a CAN or a diagnostics database by the file's format; a .dbc is CAN
    return cast(cantools.database.can.Database, db)
