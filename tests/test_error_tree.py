"""One exception tree: every error the project raises on purpose derives from FsEcuError.

Walks every module of the project's packages, so a new error class that forgets the base
fails here (a CLI or a report could otherwise not tell where a problem is without parsing text).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

from fs_ecu.model.errors import FsEcuError

PACKAGES = ("fs_ecu", "offline_reach", "hil")


def _modules():
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        yield pkg
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{name}."):
            if info.name.endswith("__main__") or ".vcan.guest" in info.name:
                continue
            yield importlib.import_module(info.name)


def _project_exceptions():
    seen = {}
    for mod in _modules():
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__.split(".")[0] in PACKAGES:
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return seen


def test_every_project_error_derives_from_the_one_base() -> None:
    found = _project_exceptions()
    assert len(found) >= 15, sorted(found)
    # KeyboardInterrupt's subclasses (Ctrl-C, SIGTERM) are how a command is stopped, not errors: they
    # must stay outside the error tree so that no `except FsEcuError` swallows a stop
    stops = {name for name, cls in found.items() if issubclass(cls, KeyboardInterrupt)}
    assert stops == {"fs_ecu.cli_runner.Interrupted", "fs_ecu.cli_runner.Terminated"}, sorted(stops)
    assert not any(issubclass(found[n], FsEcuError) for n in stops)
    stray = sorted(name for name, cls in found.items() if not issubclass(cls, FsEcuError) and name not in stops)
    assert not stray, stray


@pytest.mark.parametrize("exc", [
    ("fs_ecu.model.config", "ConfigError", ("f.yaml", "guard.margin", "must be a number")),
    ("fs_ecu.logs.formats", "LogFormatError", ("drive.csv", "no data rows", 3)),
])
def test_the_base_carries_source_key_and_reason(exc) -> None:
    mod, name, args = exc
    err = getattr(importlib.import_module(mod), name)(*args)
    assert err.source == args[0] and err.reason in str(err) and isinstance(err, FsEcuError)
