"""The guard's per-cycle decision compiled with numba from fs_ecu.model's own functions (optional).

The ECU's runtime (:mod:`fs_ecu.ecu`) is plain Python and imports no numba: a vehicle computer
installs ``fs-ecu`` without extras. Where numba is installed (the ``reach`` extra), the same
functions the offline certificate compiles can run the ECU's certified decision too: the function
that decides on the bus stays the one :mod:`offline_reach.certify` analyses, compiled instead of
interpreted, decision for decision the same (``tests/test_compiled_guard.py``). The entry points
that assemble an ECU (``fs-ecu run`` / ``demo``, the HIL's in-process ECU, the benchmarks) pass
:func:`accelerator` to it; the guard takes it as an optional argument and never imports it.
"""

from __future__ import annotations

import importlib.util
from typing import Any

__all__ = ["available", "accelerator", "NumbaAccelerator"]


def available() -> bool:
    """numba is installed (the ``reach`` extra) and importable."""
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):   # an import hook that refuses it, a broken install
        return False


def accelerator(mode: str = "auto") -> Any:
    """The numba accelerator for :class:`fs_ecu.ecu.guard.Guard` ('auto': where numba is installed,
    else None; 'off': None; 'on': it, or ImportError naming the extra)."""
    if mode not in ("auto", "on", "off"):
        raise ValueError(f"compiled decision: 'auto', 'on' or 'off', got {mode!r}")
    if mode == "off":
        return None
    if not available():
        if mode == "auto":
            return None
        raise ImportError("the compiled decision needs numba: pip install 'fs-ecu[reach]'")
    return NumbaAccelerator()


class NumbaAccelerator:
    """What :class:`fs_ecu.ecu.guard.Guard` takes as ``accelerator``: compiled deciders for its
    certificates behind the actuator and 4-D tables. numba is imported at the first one (a 3-D
    table never needs it)."""

    def lag_decider(self, data: Any) -> Any:
        """``lag_decide`` with `data` bound, compiled (:func:`fs_ecu.compiled.guard.lag_decider`)."""
        from fs_ecu.compiled.guard import lag_decider
        return lag_decider(data)

    def lookup4(self, spec: tuple) -> Any:
        """A 4-D table's value, compiled (:func:`fs_ecu.compiled.guard.lookup4`)."""
        from fs_ecu.compiled.guard import lookup4
        return lookup4(spec)
