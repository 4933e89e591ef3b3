"""Vehicle layouts from the pinned opendbc package (comma.ai, MIT), loaded through cantools.

Why not a DBC of our own: opendbc is the layout openpilot drives these cars with, maintained
against real cars; a hand-copied layout drifts silently. opendbc 0.3.1 builds some DBCs
(``*_generated``, e.g. a powertrain's) in memory with ``generate_all()``; others (e.g. a radar's)
ship as files. A vehicle names the ones it reads in its ``values.py`` (``fs_ecu/vehicles/<name>/``).
cantools reads them with ``strict=False`` (opendbc has overlapping mux-free signals cantools'
strict mode refuses). The vehicles' layout tests pin every layout the ECU uses, so an opendbc
update that moves a bit fails the suite.

opendbc is an optional dependency (an extra of pyproject.toml): the fs_ecu vehicle and the lean
ECU install do not need it.
"""

from __future__ import annotations

import functools
from importlib import metadata, resources
from pathlib import Path
from typing import cast

import cantools

from fs_ecu.model.errors import FsEcuError

__all__ = ["OPENDBC_VERSION", "OpendbcMissing", "opendbc_text", "load_opendbc", "merged_database"]

#: the version whose layouts the tests pin (pyproject.toml's extra that installs opendbc)
OPENDBC_VERSION = "0.3.1"


class OpendbcMissing(FsEcuError, ImportError):
    """opendbc is not installed (or not the pinned version's layout source)."""


def installed_version() -> str | None:
    try:
        return metadata.version("opendbc")
    except metadata.PackageNotFoundError:
        return None


def _missing(exc: Exception) -> str:
    return f"these layouts need opendbc=={OPENDBC_VERSION} (pip install opendbc=={OPENDBC_VERSION}): {exc}"


@functools.lru_cache(maxsize=None)
def _generated() -> dict[str, str]:
    try:
        from opendbc.dbc.generator.generator import generate_all
    except ImportError as exc:
        raise OpendbcMissing(_missing(exc)) from None
    return generate_all()


@functools.lru_cache(maxsize=None)
def opendbc_text(name: str) -> str:
    """The DBC text of opendbc's `name`: a generated one (``*_generated``) or a shipped file."""
    if name.endswith("_generated"):
        texts = _generated()
        if name not in texts:
            raise KeyError(f"opendbc generates no {name!r}")
        return texts[name]
    try:
        folder = Path(str(resources.files("opendbc") / "dbc"))
    except ModuleNotFoundError as exc:
        raise OpendbcMissing(_missing(exc)) from None
    return (folder / f"{name}.dbc").read_text(encoding="utf-8")


@functools.lru_cache(maxsize=None)
def load_opendbc(name: str) -> cantools.database.can.Database:
    """cantools database of one opendbc DBC (cached: the layouts never change at run time)."""
    db = cantools.database.load_string(opendbc_text(name), database_format="dbc", strict=False)
    return cast(cantools.database.can.Database, db)   # database_format="dbc": always the CAN kind


@functools.lru_cache(maxsize=None)
def merged_database(*names: str) -> cantools.database.can.Database:
    """One database with the messages of several opendbc DBCs (later names win on an ID clash)."""
    db = cantools.database.can.Database(strict=False)
    by_id: dict[int, cantools.database.can.Message] = {}
    for name in names:
        for msg in load_opendbc(name).messages:
            by_id[msg.frame_id] = msg
    db.messages.extend(by_id.values())
    db.refresh()
    return db
