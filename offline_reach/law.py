"""The model's own law, compiled: what every room of offline_reach calls (a shared helper).

fs_ecu.model holds the one definition of the FollowerStopper (:func:`fs_ecu.model.controller.fs_law`),
of the guard's fallback (:func:`~fs_ecu.model.controller.fallback_law`) and of the command's rise
limit (:func:`fs_ecu.model.limiter.rise_limited`), and the car's actuator step
(:func:`fs_ecu.model.actuator.advance_actuator`, :func:`~fs_ecu.model.actuator.hold_at_standstill`):
pure functions of floats that the ECU and the HIL plant run as they stand. This module applies
``numba.njit`` to those very function objects (fs_ecu.model imports no numba, so the ECU installs
without it); the simulation kernels (:mod:`offline_reach.sim.kernels`),
the certificate's flow and its closed-loop check call the compiled ones, and :func:`command_array`
is the array form for the solver's grid dynamics and the numpy simulation engine (fs_ecu.model's
own array path applies the scalar law element by element, ~7x slower). There is no copy of the law
to keep in step.

Numba's cache knows only the file of the function it caches: a kernel in another file that calls
the law keeps its compiled copy when fs_ecu/model changes (numba documents this limitation).
:func:`law_jit` is ``njit(cache=True)`` with the law's source fingerprint (:data:`LAW_STAMP`) added
to the cache's freshness stamp, so such a kernel is recompiled when the law's source changes.
Every cached kernel that reaches the law, directly or through another kernel, is declared with it.
"""

from __future__ import annotations

import hashlib
import inspect
from typing import Any, Callable, TypeVar

import numpy as np
from numba import njit

from fs_ecu.model import actuator as _actuator
from fs_ecu.model import controller as _controller
from fs_ecu.model import limiter as _limiter
from fs_ecu.model.controller import FS_LAW_FIELDS, ControllerParams, FallbackParams, FollowerStopperParams, FsLaw

__all__ = ["fs_law", "fallback_law", "rise_limited", "advance_actuator", "hold_at_standstill", "law_from_array", "command_array", "law_jit", "LAW_STAMP",
           "LAW_FUNCTIONS", "LAW_SIZE"]

#: the model's functions this module compiles (the one-definition test walks these); the actuator's step
#: is part of the loop the kernels simulate, so its source is in the stamp too
LAW_FUNCTIONS = (_controller.fs_law, _controller.fallback_law, _limiter.rise_limited,
                 _actuator.advance_actuator, _actuator.hold_at_standstill)
#: floats in a law tuple (the packed certificate vector holds them in FS_LAW_FIELDS' order)
LAW_SIZE = len(FS_LAW_FIELDS)

#: sha256 of the law's source: part of the cache stamp of every kernel declared with law_jit
LAW_STAMP = hashlib.sha256("\n".join(inspect.getsource(obj) for obj in LAW_FUNCTIONS).encode()).hexdigest()

# error_model="numpy": numpy's division (no zero check, so the kernels' loops stay straight-line)
fs_law = njit(cache=True, error_model="numpy")(_controller.fs_law)
fallback_law = njit(cache=True, error_model="numpy")(_controller.fallback_law)
rise_limited = njit(cache=True, error_model="numpy")(_limiter.rise_limited)
advance_actuator = njit(cache=True, error_model="numpy")(_actuator.advance_actuator)
hold_at_standstill = njit(cache=True, error_model="numpy")(_actuator.hold_at_standstill)

F = TypeVar("F", bound=Callable[..., Any])


def law_jit(**options: Any) -> Callable[[F], F]:
    """``numba.njit(cache=True, **options)`` for a kernel that reaches the law: its cached code goes stale
    with the law's source too (the cache's source stamp becomes (its file's stamp, LAW_STAMP))."""
    def wrap(fn: F) -> F:
        disp = njit(cache=True, **options)(fn)
        cache_file = getattr(getattr(disp, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, LAW_STAMP)
        return disp   # a numba dispatcher, called like fn
    return wrap


@law_jit(error_model="numpy")
def law_from_array(p: np.ndarray, i: int) -> FsLaw:
    """The law tuple stored at p[i : i + LAW_SIZE] (offline_reach.certify.params.pack writes it)."""
    return (p[i], p[i + 1], p[i + 2], p[i + 3], p[i + 4], p[i + 5], p[i + 6], p[i + 7], p[i + 8], p[i + 9])


@law_jit(error_model="numpy")
def _fs_many(gap: np.ndarray, rel: np.ndarray, ego: np.ndarray, law: FsLaw, v: np.ndarray,
             region: np.ndarray) -> None:
    for i in range(gap.size):
        v[i], region[i] = fs_law(gap[i], rel[i], ego[i], law)


@law_jit(error_model="numpy")
def _fallback_many(ego: np.ndarray, offset: float, v: np.ndarray) -> None:
    for i in range(ego.size):
        v[i] = fallback_law(ego[i], offset)


def command_array(gap: Any, rel_speed: Any, ego_speed: Any, controller: ControllerParams
                  ) -> tuple[np.ndarray, np.ndarray]:
    """fs_ecu's controller_command on broadcast arrays, through the compiled law: (v_cmd, region int8).

    The same values as fs_ecu.model.controller.controller_command, bit for bit, without Python's
    per-element cost (the solver's grid, and the numpy engine every command period on all samples).
    """
    args = np.broadcast_arrays(np.asarray(gap, dtype=float), np.asarray(rel_speed, dtype=float),
                               np.asarray(ego_speed, dtype=float))
    shape = args[0].shape
    g, r, e = (np.ascontiguousarray(a).ravel() for a in args)
    v = np.empty(g.size)
    region = np.zeros(g.size, dtype=np.int8)
    if isinstance(controller, FallbackParams):
        _fallback_many(e, float(controller.offset), v)
    elif isinstance(controller, FollowerStopperParams):
        _fs_many(g, r, e, controller.law, v, region)
    else:
        raise TypeError(f"not a controller: {type(controller).__name__}")
    return v.reshape(shape), region.reshape(shape)
