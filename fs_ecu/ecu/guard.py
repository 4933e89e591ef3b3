"""Runtime safety guard: the supervisor around the FollowerStopper, decided by HJ tables.

Two tables, each the worst case of one policy from the current state: V_fs of
the FollowerStopper (the profile's table) and V_fb of the fallback, full
braking at the vehicle's u_min (its own table). States (CRUISE_CMD.GUARD_STATE):

* NOMINAL    V_fs > margin (> margin + hysteresis after having been outside):
             the FollowerStopper's command goes out. The ECU (re-)engages only
             here, with V_fs > margin + hysteresis.
* OVERRIDE   outside the safe set, and the fallback's worst case is at least
             the FollowerStopper's (V_fb >= V_fs): the fallback goes out.
* OUTSIDE_FS outside the safe set, and the FollowerStopper's worst case is the
             better one (V_fs > V_fb): its command goes out. Either way the
             guarded loop does no worse than the FollowerStopper alone.
* UNVERIFIED the state is off the table grid, the inputs are not usable, or
             there is no table and engagement without one was not allowed:
             the ECU does not actuate.
* NO_LEAD    no radar target (LEAD_VALID = 0): nothing to guard.
* DISABLED   no table, run with --allow-unverified: the command is unchecked.

Why the fallback brakes at u_min: any speed command gives an acceleration
>= u_min, so full braking leaves the ego, for every lead behaviour, no faster
and no farther ahead than any other command would: gap and gap - h*v_ego are
at least as large at every instant (docs/fs_ecu.md, "The supervisor"). A
comfort deceleration loses that, and did: it crashed where the
FollowerStopper, commanding 0, would have braked harder.

Beyond a far edge of the grid (a farther lead, a lead pulling away faster) a
table is read at the edge when its build checked that this is sound
(``SafetyTable.edge_clamps``); other off-grid states are UNVERIFIED.

A table is accepted only if its params_sha256 matches the running closed loop
(controller, vehicle, disturbance, criterion): a table certifies one loop.

With a certificate in the table (``fs-reach certify --write``, docs/certify.md) the decision
comes from its invariant set W first, O(1) per cycle (:mod:`fs_ecu.model.certificate`):

* NOMINAL    every cell the true state may be in (the measurement moved by the input age and
             widened by the noise) allows the FollowerStopper, or one period of any command keeps
             that box in F;
* OVERRIDE   otherwise, while the state is known to be in the invariant I = W u F (every candidate
             cell is in W, the box lies in F, or it was in I at the previous, engaged cycle): the
             fallback keeps I. F is grid-free, so this holds off the HJ grid too (a closing speed
             beyond the grid's near rel edge is braked for, certified, not failed safe);
* else       outside I: the HJ rule above, and ``outside_certified`` (FAULT OUTSIDE_CERTIFIED);
             off the HJ grid, UNVERIFIED.

A certificate is used only when the running loop is covered by its assumptions (command period
= T; freshness limits, error bounds no larger; the fallback no higher:
:func:`fs_ecu.model.certificate.assumption_mismatches`). Otherwise it is set aside: the HJ rule
alone decides, as for an uncertified table, ``certificate_mismatches`` says why and the core sets
FAULT OUTSIDE_CERTIFIED on every cycle (the state is never known to be in W).

Engaging needs both: the certified NOMINAL and V > margin + hysteresis. ``known`` survives a
cycle only if the ECU was engaged in it (the core clears it otherwise): under the driver the state
may go anywhere. The HJ value stays the published GUARD_VALUE.
"""

from __future__ import annotations

import math
from enum import IntEnum
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from fs_ecu.model.certificate import DECIDE_FB, DECIDE_FS, Mismatch, assumption_mismatches
from fs_ecu.model.certified_rule import decide as _decide
from fs_ecu.model.lag_certificate import LagCertificate
from fs_ecu.model.lag_certified_rule import LagDecisionData
from fs_ecu.model.lag_certified_rule import lag_decide as _lag_decide
from fs_ecu.model.accel_error import accel_error_bound
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.uniform_lookup import as_python, lookup4_spec, lookup4_uniform, uniform_cell
from fs_ecu.model.table import (SafetyTable, TableError, blend_corners, default_table_path, find_shipped_table,
                                resolve_table)

__all__ = ["GuardState", "Guard", "DecisionAccelerator", "load_guard_table", "load_fallback_table", "fast_lookup", "TableError",
           "FROM_CONFIG"]

#: Guard(fallback_table=FROM_CONFIG): resolve the fallback table from config.guard.fallback_table.
FROM_CONFIG = "from-config"


class GuardState(IntEnum):
    NOMINAL = 0
    OVERRIDE = 1
    UNVERIFIED = 2
    NO_LEAD = 3
    DISABLED = 4
    OUTSIDE_FS = 5


# The members bound once (the enum itself, no second numbering): a class attribute lookup on an
# enum costs ~0.1 us (measured), and the guard and the core make about 15 of them per cycle.
_NOMINAL, _OVERRIDE, _UNVERIFIED, _NO_LEAD, _DISABLED, _OUTSIDE_FS = (
    GuardState.NOMINAL, GuardState.OVERRIDE, GuardState.UNVERIFIED, GuardState.NO_LEAD, GuardState.DISABLED,
    GuardState.OUTSIDE_FS)



def _resolve_path(text: str, relative_to: str | Path | None) -> Path:
    path = Path(text).expanduser()
    if not path.is_absolute() and relative_to is not None:
        candidate = Path(relative_to) / path
        if candidate.is_file():
            return candidate
    return resolve_table(path)   # a shipped table by name ('paper'), as every --table option takes


def load_guard_table(config: EcuConfig, spec: str | Path | None, *,
                     relative_to: str | Path | None = None) -> SafetyTable | None:
    """Resolve a table spec: 'default' | a path | None/'none'.

    'default' -> ``fs_ecu/tables/<config.name>.npz`` when shipped, else no
    table. A path -> load it (TableError if missing or corrupt). Either way a
    loaded table must match `config` (TableError naming the differing blocks, or an
    actuator interval that does not cover the profile's ``vehicle.actuator``).
    A relative path is tried against `relative_to` (the config file's folder)
    first, then the working directory.
    """
    if spec is None:
        return None
    text = str(spec)
    if text.lower() in ("none", "null", ""):
        return None
    if text == "default":
        path = default_table_path(config.name)
        if not path.is_file():
            return None
    else:
        path = _resolve_path(text, relative_to)
    table = SafetyTable.load(path)
    table.check_matches(config)
    return table


def load_fallback_table(config: EcuConfig, spec: str | Path | None, *,
                        relative_to: str | Path | None = None) -> SafetyTable | None:
    """The fallback's own table: 'default' (the shipped one of this loop, by hash) | a path | None."""
    if spec is None or str(spec).lower() in ("none", "null", ""):
        return None
    fallback_cfg = config.with_controller(config.fallback())
    if str(spec) == "default":
        path = find_shipped_table(fallback_cfg.params_sha256(), fallback_cfg.vehicle.actuator_interval)
        if path is None:
            return None
    else:
        path = _resolve_path(str(spec), relative_to)
    table = SafetyTable.load(path)
    table.check_matches(fallback_cfg)
    return table


def fast_lookup(table: SafetyTable, accelerator: "DecisionAccelerator | None" = None) -> Callable[..., float]:
    """A scalar V(gap, rel, ego, accel) equal to ``table.value_at``, faster on uniform axes.

    Solver grids are uniform, so the cell index is one multiplication instead
    of a bisection per axis; a one-step correction makes the index (and so the
    result) identical to the bisection's. Non-uniform tables use value_at.
    States beyond a clamped far edge (``table.edge_clamps``) are read at it.
    The fourth argument is the ego's measured acceleration: a 4-D table reads it
    (NaN, unknown, reads NaN: UNVERIFIED); a 3-D table ignores it.
    """
    axes = table.axes
    four_d = table.ndim == 4
    clamp_gap, clamp_rel = table.edge_clamps
    nan = math.nan
    for a in axes:
        d = np.diff(a)
        if not np.allclose(d, d.mean(), rtol=1e-9, atol=0.0):
            if four_d:
                return lambda gap, rel, ego, acc=nan: (nan if acc != acc
                                                       else table.value_at(*table.clamp_query(gap, rel), ego, acc))
            return lambda gap, rel, ego, acc=nan: table.value_at(*table.clamp_query(gap, rel), ego)
    if four_d:
        return _lookup4(table, accelerator)
    (g0, g1, gi, gp), (r0, r1, ri, rp), (e0, e1, ei, ep) = (
        (float(a[0]), float(a[-1]), (a.size - 1) / float(a[-1] - a[0]), tuple(float(x) for x in a)) for a in axes[:3])
    gn, rn, en = len(gp) - 2, len(rp) - 2, len(ep) - 2
    flat = table.value.astype(np.float64).ravel().tolist()
    s1 = len(ep)
    s0 = len(rp) * s1

    def lookup(gap: float, rel: float, ego: float, acc: float = nan) -> float:
        if clamp_gap and gap > g1:
            gap = g1
        if clamp_rel and rel > r1:
            rel = r1
        if not (g0 <= gap <= g1 and r0 <= rel <= r1 and e0 <= ego <= e1):  # also NaN
            return nan
        i = uniform_cell(gap, g0, gi, gn, gp)
        j = uniform_cell(rel, r0, ri, rn, rp)
        k = uniform_cell(ego, e0, ei, en, ep)
        return blend_corners(flat, i * s0 + j * s1 + k, s0, s1,
                             (gap - gp[i]) / (gp[i + 1] - gp[i]),
                             (rel - rp[j]) / (rp[j + 1] - rp[j]),
                             (ego - ep[k]) / (ep[k + 1] - ep[k]))

    return lookup


def _lookup4(table: SafetyTable, accelerator: "DecisionAccelerator | None") -> Callable[..., float]:
    """fast_lookup of a 4-D table: :func:`fs_ecu.model.uniform_lookup.lookup4_uniform` (value_at's result),
    compiled where an accelerator is given."""
    spec = lookup4_spec(table.axes, table.edge_clamps, table.value)
    if accelerator is not None:
        return accelerator.lookup4(spec)
    geo, ints, gp, rp, ep, ap, flat = as_python(spec)
    nan = math.nan

    def lookup(gap: float, rel: float, ego: float, acc: float = nan) -> float:
        return lookup4_uniform(gap, rel, ego, acc, geo, ints, gp, rp, ep, ap, flat)

    return lookup


class DecisionAccelerator(Protocol):
    """Compiles the guard's reads behind the actuator (:class:`fs_ecu.compiled.NumbaAccelerator`):
    ``lag_decider(data)`` is ``lag_decide`` with `data` bound, the same function compiled. The guard
    never imports one; the entry point that assembles the ECU passes it (None: plain Python)."""

    def lag_decider(self, data: LagDecisionData) -> Callable[[float, float, float, float, float, bool], int]: ...

    def lookup4(self, spec: tuple) -> Callable[..., float]:
        """:func:`fs_ecu.model.uniform_lookup.lookup4_uniform` with the table's `spec` bound, compiled."""
        ...


class Guard:
    """Per-cycle supervisor decision; plain floats on the hot path."""

    __slots__ = ("table", "fallback_table", "allow_unverified", "margin", "release", "state", "value",
                 "fallback_value", "_latched", "_lookup", "_fallback_lookup", "table_id", "has_table",
                 "certificate", "known", "outside_certified", "certificate_mismatches", "ego_accel",
                 "accel_error", "_lag_decider")

    def __init__(self, config: EcuConfig, table: SafetyTable | None, allow_unverified: bool = False,
                 fallback_table: SafetyTable | str | None = FROM_CONFIG, use_certificate: bool = True,
                 car_actuator: ActuatorParams | None = None, accelerator: DecisionAccelerator | None = None) -> None:
        if table is not None:
            table.check_matches(config)
        if isinstance(fallback_table, str):
            # only a guarded ECU compares the two policies; without a table there is nothing to compare with
            fallback_table = load_fallback_table(config, config.guard.fallback_table) if table is not None else None
        elif fallback_table is not None:
            fallback_table.check_matches(config.with_controller(config.fallback()))
        self.table = table
        self.fallback_table = fallback_table
        self.allow_unverified = bool(allow_unverified)
        self.margin = float(config.guard.margin)
        self.release = float(config.guard.margin + config.guard.hysteresis)
        self.state = _UNVERIFIED if table is not None or not allow_unverified else _DISABLED
        self.value = math.nan           # V_fs at the last evaluated state (NaN: unknown)
        self.fallback_value = math.nan  # V_fb there, when it was needed (outside the safe set)
        # Start latched: the first NOMINAL, like leaving OVERRIDE, needs V > margin + hysteresis.
        self._latched = True
        self._lookup = fast_lookup(table, accelerator) if table is not None else None
        self._fallback_lookup = fast_lookup(fallback_table, accelerator) if fallback_table is not None else None
        self.has_table = table is not None
        self.table_id = table.table_id if table is not None else 0
        # The certificate (None: today's HJ-only rule). known: the true state is in the invariant.
        cert = table.certificate() if table is not None and use_certificate else None
        # A certificate proven for another period, older inputs, smaller errors or a quicker car says
        # nothing about this loop: set it aside (HJ rule only) and keep why, for the start-up warning
        # and the bus. `car_actuator`: the car's actuator where it is known apart from the profile (HIL).
        self.certificate_mismatches: tuple[Mismatch, ...] = (
            tuple(assumption_mismatches(cert, config, car_actuator)) if cert is not None else ())
        self.certificate = None if self.certificate_mismatches else cert
        # Behind the actuator the decision takes an upper bound of the actual acceleration: the
        # speed slope (CarState.ego_accel) plus its error bound (fs_ecu.ecu.accel_estimate)
        self.accel_error = accel_error_bound(config) if isinstance(self.certificate, LagCertificate) else math.inf
        # the same decision compiled (fs_ecu.compiled), where the entry point that built this ECU gives one
        self._lag_decider = (accelerator.lag_decider(self.certificate.data)
                             if accelerator is not None and isinstance(self.certificate, LagCertificate) else None)
        self.known = False
        self.outside_certified = False
        self.ego_accel = math.nan       # the measured acceleration of the last evaluated state (4-D tables)

    @property
    def decision(self) -> str:
        """'compiled' where the certified decision runs through the accelerator, else 'python'."""
        return "compiled" if self._lag_decider is not None else "python"

    @property
    def certificate_use(self) -> str:
        """'used', 'set aside' (the table is certified, but not for the running loop) or 'none'."""
        if self.certificate is not None:
            return "used"
        return "set aside" if self.certificate_mismatches else "none"

    def evaluate(self, gap: float, rel_speed: float, ego_speed: float, lead_valid: bool,
                 ego_accel: float = math.nan, v_nominal: float = math.nan) -> GuardState:
        """Guard state for one valid input state; also sets ``self.value`` (NaN if unknown).

        `ego_accel`: the measured actual acceleration, read by a 4-D table (NaN: unknown, UNVERIFIED).
        `v_nominal`: the command NOMINAL would send (a certificate behind the actuator bounds its
        request by it; NaN: not known, any request)."""
        self.ego_accel = ego_accel
        if not lead_valid:
            self.value = math.inf
            self._latched = False
            self.known = self.outside_certified = False
            self.state = _NO_LEAD
            return _NO_LEAD
        lookup = self._lookup
        if lookup is None:
            self.value = math.nan
            self.state = _DISABLED if self.allow_unverified else _UNVERIFIED
            return self.state
        v = lookup(gap, rel_speed, ego_speed, ego_accel)
        self.value = v
        cert = self.certificate
        if cert is not None:
            # the certificate decides on I = W u F, off the HJ grid too (F is grid-free): a state the
            # proof keeps by the fallback is braked for, certified, not handed back as unverified
            if self._lag_decider is not None:
                d = self._lag_decider(gap, rel_speed, ego_speed, ego_accel + self.accel_error, v_nominal, self.known)
            elif isinstance(cert, LagCertificate):
                d = _lag_decide(gap, rel_speed, ego_speed, ego_accel + self.accel_error, v_nominal, self.known,
                                cert.data)
            else:
                d = _decide(gap, rel_speed, ego_speed, self.known, cert.data)
            if d == DECIDE_FS or d == DECIDE_FB:
                self.known = True
                self.outside_certified = False
                self._latched = not v > (self.release if self._latched else self.margin)   # NaN: latched
                self.state = _NOMINAL if d == DECIDE_FS else _OVERRIDE
                return self.state
            self.known = False
            self.outside_certified = True
        if v != v:  # off the grid
            self._latched = True
            self.known = self.outside_certified = False
            self.state = _UNVERIFIED
            return _UNVERIFIED
        return self._hj_rule(v, gap, rel_speed, ego_speed)

    def _hj_rule(self, v: float, gap: float, rel_speed: float, ego_speed: float) -> GuardState:
        """The HJ supervisor: NOMINAL inside the safe set (hysteresis), else the better worst case."""
        if v > (self.release if self._latched else self.margin):
            self._latched = False
            self.state = _NOMINAL
            return _NOMINAL
        self._latched = True
        # Outside the safe set: the policy with the better worst case from here. The fallback wins
        # ties and wherever its value is unknown (it is never worse along any lead trajectory).
        fb = self._fallback_lookup
        vf = fb(gap, rel_speed, ego_speed, self.ego_accel) if fb is not None else math.nan
        self.fallback_value = vf
        self.state = _OUTSIDE_FS if v > vf else _OVERRIDE   # NaN vf: False -> OVERRIDE
        return self.state

    def may_engage(self) -> bool:
        """(Re-)engagement: no lead, no table where allowed, or V_fs > margin + hysteresis (and, with a
        certificate, the certified NOMINAL: inside W)."""
        s = self.state
        return (s is _NO_LEAD or s is _DISABLED
                or (s is _NOMINAL and self.value > self.release and (self.known or self.certificate is None)))

    def unusable(self) -> GuardState:
        """Inputs stale or invalid: nothing can be verified."""
        self.value = math.nan
        self.known = self.outside_certified = False
        if self._lookup is None and self.allow_unverified:
            self.state = _DISABLED
        else:
            self._latched = self._lookup is not None or self._latched
            self.state = _UNVERIFIED
        return self.state
