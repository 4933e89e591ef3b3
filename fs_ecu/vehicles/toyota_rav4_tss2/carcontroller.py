"""ACC_CONTROL's content, cycle by cycle: when ACCEL_CMD may be non-zero, and what it is.

Why here and not in the core: these are the car's rules (panda's Toyota safety, the PCM's
states), not the controller's. The core's CarControl already carries the vehicle model's
acceleration, ``a = clip((v_cmd - v_ego)/tau, u_min, u_max)`` with the profile's tau and bounds,
so what goes on the bus is the closed loop the table certifies. This module only

* gates it: ACCEL_CMD is exactly 0 unless the car's cruise was engaged by the driver (panda's
  controls_allowed: set on the rising edge of CRUISE_ACTIVE, cleared when it drops, on a brake
  press and on our own cancel), CRUISE_STATE >= 8 (engaged, not standstill), gas released, brake
  not pressed, ACC not faulted, every input fresh and valid, and the core engaged under a guard
  state that actuates: :data:`GUARD_ACTUATION`, one row per :class:`GuardState` member with its
  reason (UNVERIFIED never; the core failing safe cancels, below);
* limits only its rise (4 m/s^3, openpilot's jerk limit); falls pass unlimited for the reason
  :mod:`fs_ecu.ecu.limiter` gives (a lower acceleration is never less safe);
* clamps to panda's [-3.5, 2.0] m/s^2 as a last line (the profile's [-3.0, 1.5] is inside);
* sets PERMIT_BRAKING with openpilot's hysteresis (1 below 0.2, 0 above 0.3 m/s^2) and
  RELEASE_STANDSTILL (0 while CRUISE_STATE is 7 and the request is <= 0);
* on a fault while the driver had handed over (inputs stale or invalid, ACC_FAULTED, the core
  failing safe, or a core that cannot engage: the interface's ``fault_reason``) sends CANCEL_REQ = 1
  with ACCEL_CMD 0 on every frame while the PCM's cruise stays active (openpilot's rule: cancel
  while the PCM is engaged and the controller is not): the PCM drops cruise, so the driver must
  engage again (a new rising edge of CRUISE_ACTIVE).

Every cycle with ACCEL_CMD 0 is counted by its first reason (:attr:`ToyotaAccel.zero_reasons`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.states import EcuState
from fs_ecu.model.actuator import rise_limited_request

__all__ = ["ToyotaAccel", "AccelLimits", "PANDA_ACCEL_MIN", "PANDA_ACCEL_MAX", "GUARD_ACTUATION",
           "ACTUATING_GUARD_STATES"]

#: opendbc safety/modes/toyota.h TOYOTA_LONG_LIMITS (min_accel -3500, max_accel 2000, in mm/s^2)
PANDA_ACCEL_MIN, PANDA_ACCEL_MAX = -3.5, 2.0
#: Per guard state: may ACCEL_CMD be non-zero (every car condition holding), and why.
#: docs/toyota_rav4.md has the same table. Every GuardState member is a row (checked below): a new guard state must
#: be classified here before this module imports.
GUARD_ACTUATION: Mapping[GuardState, tuple[bool, str]] = MappingProxyType({
    GuardState.NOMINAL: (True, "the FollowerStopper inside the safe set"),
    GuardState.OVERRIDE: (True, "the fallback's full braking"),
    GuardState.OUTSIDE_FS: (True, "outside the safe set, the FollowerStopper has the better worst case"
                                  ": ACCEL_CMD 0 is neither policy and, closing on a lead, worse "
                                  "than the FollowerStopper alone"),
    GuardState.NO_LEAD: (True, "no target, nothing to guard: the FollowerStopper's free-road command "
                               "(ordinary ACC)"),
    GuardState.DISABLED: (True, "no table, only under --allow-unverified: the user's explicit choice"),
    GuardState.UNVERIFIED: (False, "off the table's grid or inputs unusable: nothing is verified"),
})
if set(GUARD_ACTUATION) != set(GuardState):   # pragma: no cover - a new guard state must be classified
    raise RuntimeError(f"GUARD_ACTUATION lacks {sorted(set(GuardState) - set(GUARD_ACTUATION))}")
#: the actuating rows, as the per-cycle test reads them (one set lookup)
ACTUATING_GUARD_STATES = frozenset(g for g, (on, _why) in GUARD_ACTUATION.items() if on)
CRUISE_STATE_STANDSTILL, CRUISE_STATE_ENGAGED = 7, 8
_ACTIVE = EcuState.ACTIVE


@dataclass(frozen=True)
class AccelLimits:
    u_min: float = -3.0          # the profile's vehicle.u_min (m/s^2)
    u_max: float = 1.5           # the profile's vehicle.u_max
    rise_jerk: float = 4.0       # m/s^3, only rises are limited
    permit_on: float = 0.2       # PERMIT_BRAKING = 1 below this request
    permit_off: float = 0.3      # ... = 0 only above this

    def __post_init__(self) -> None:
        if not (PANDA_ACCEL_MIN <= self.u_min < 0 < self.u_max <= PANDA_ACCEL_MAX):
            raise ValueError(f"ACCEL_CMD bounds [{self.u_min}, {self.u_max}] must lie within panda's "
                             f"[{PANDA_ACCEL_MIN}, {PANDA_ACCEL_MAX}] m/s^2")


class ToyotaAccel:
    """Stateful per-cycle ACC_CONTROL decision; feed it :meth:`observe` then :meth:`command`."""

    def __init__(self, limits: AccelLimits) -> None:
        self.limits = limits
        self.allowed = False          # panda's controls_allowed, mirrored
        self._cruise_prev = False
        self._brake_prev = False
        self.accel = 0.0              # last ACCEL_CMD sent
        self.permit_braking = 1
        self.cancelling = False       # CANCEL_REQ from a fault until the PCM's cruise drops
        self.zero_reasons: Counter = Counter()
        self.faults: Counter = Counter()
        self.cancels = 0

    def observe(self, cruise_active: bool, brake_pressed: bool, moving: bool) -> None:
        """The car's cruise and brake as of now: panda's controls_allowed edges."""
        if cruise_active and not self._cruise_prev:
            self.allowed = True
        if not cruise_active:
            self.allowed = False
        if brake_pressed and (not self._brake_prev or moving):
            self.allowed = False
        if not cruise_active:
            self.cancelling = False
        self._cruise_prev, self._brake_prev = cruise_active, brake_pressed

    def command(self, cc: CarControl, now: float, dt: float, *, cruise_state: int, gas_released: bool,
                brake_pressed: bool, acc_faulted: bool, inputs_ok: bool, fault_reason: str | None
                ) -> tuple[float, int, int, int]:
        """(ACCEL_CMD, PERMIT_BRAKING, RELEASE_STANDSTILL, CANCEL_REQ) for this cycle."""
        lim = self.limits
        req = cc.accel_cmd
        if not (req == req):   # NaN: no request
            req = 0.0
        reason = None
        if self.allowed and fault_reason is not None:
            self.faults[fault_reason] += 1
            self.cancels += 1
            self.cancelling = True
            self.allowed = False
        if self.cancelling:
            reason = "cancel"
        elif not self.allowed:
            reason = "not_allowed"
        elif cruise_state < CRUISE_STATE_ENGAGED:
            reason = "cruise_state"
        elif not gas_released:
            reason = "gas"
        elif brake_pressed:
            reason = "brake"
        elif acc_faulted:
            reason = "acc_faulted"
        elif not inputs_ok:
            reason = "inputs"
        elif not cc.engaged or cc.state is not _ACTIVE:   # engaged is the core's ACTIVE; a CarControl built elsewhere must not actuate in FAIL_SAFE either
            reason = "not_engaged"
        elif cc.guard_state not in ACTUATING_GUARD_STATES:
            reason = "guard"
        if reason is not None:
            self.zero_reasons[reason] += 1
            a = 0.0
        else:
            # the vehicle model's request rule (the HIL's car and the analyses take it from there too)
            a = rise_limited_request(req, self.accel, lim.u_min, lim.u_max, lim.rise_jerk * (dt if dt > 0.0 else 0.0))
            if a < PANDA_ACCEL_MIN:
                a = PANDA_ACCEL_MIN
            elif a > PANDA_ACCEL_MAX:
                a = PANDA_ACCEL_MAX
        a = round(a, 3)               # ACCEL_CMD's 0.001 m/s^2 resolution: what we send is what we remember
        self.accel = a
        if a < lim.permit_on:
            self.permit_braking = 1
        elif a > lim.permit_off:
            self.permit_braking = 0
        release = 0 if (cruise_state == CRUISE_STATE_STANDSTILL and req <= 0.0) else 1
        cancel = 1 if self.cancelling else 0
        return a, self.permit_braking, release, cancel
