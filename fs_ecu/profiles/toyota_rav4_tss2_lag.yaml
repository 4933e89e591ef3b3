# toyota_rav4_tss2.yaml with the car's actuator in the model: ACCEL_CMD (the law, rise-limited and
# held by the interface) is the request, and the RAV4's actual acceleration follows it through a
# first-order lag behind a dead time (vehicle.actuator). Every other number is toyota_rav4_tss2.yaml's
# (sources there). Its closed-loop hash is that profile's (the actuator is recorded apart,
# fs_ecu/model/table.py): the shipped 3-D table does not cover this interval and is refused for it;
# its table is the 4-D one of reach config toyota_rav4_tss2_lag.
name: toyota_rav4_tss2_lag
description: modified FollowerStopper on a Toyota RAV4 TSS2 via ACC_CONTROL, time-headway criterion, lagged and delayed actuator
controller:
  name: modified_followerstopper
  omega: [4.5, 5.25, 6.0]     # m, paper sec. II-B (the study's design values)
  alpha: [1.5, 1.0, 0.5]      # m/s^2, paper sec. II-B
  h: [0.4, 1.2, 1.8]          # s, paper eq. (10): h_1, h_2, h_3
  r: 30.0                     # m/s, paper sec. II-B ("r is 30 m/s")
vehicle:
  model: corrected            # lead speed clamped at 0, ego may pull away (README: vehicle model)
  tau: 1.0                    # s; the study's on-car velocity P controller, gain 1/tau = 1.0 s^-1 (paper.yaml, docs/hil.md "Drive quality")
  u_min: -3.0                 # m/s^2; the study's velocity-controller saturation on the RAV4; inside panda's ACCEL_CMD floor -3.5 (opendbc safety/modes/toyota.h, TOYOTA_LONG_LIMITS)
  u_max: 1.5                  # m/s^2; the same saturation; inside panda's ceiling 2.0 (toyota.h)
  actuator:                   # the car's actual acceleration a follows the request through a' = (a_req(t - theta) - a)/tau_a (docs/fs_ecu.md, "Actuator"); a stays in [u_min, u_max]
    tau_lo: 0.2               # s; the lag interval's fast end: an assumed range, no public measurement of the RAV4 TSS2's exists. openpilot plans with one lumped response delay for Toyota, 0.15 s (opendbc car/interfaces.py longitudinalActuatorDelay, "use .15s for now"; 0.05 s for TSS2 hybrids, car/toyota/interface.py); a lag below 0.2 s is outside this claim
    tau_hi: 0.6               # s; the slow end, 4x openpilot's 0.15 s and 2x the HIL's default RAV4 lag (0.3 s): a slow actuator is the dangerous one (braking builds up from the acceleration in flight)
    dead_time_max: 0.1        # s; an assumed bound on the pure delay between the request on the bus and the actuator's first response (the command's own hold and age are the certificate's, apart): two thirds of openpilot's lumped 0.15 s above
disturbance:
  d_min: -3.5                 # m/s^2, lead acceleration bounds of the study's reachability code
  d_max: 3.5
criterion:
  kind: headway               # l(z) = gap - h * ego_speed, paper eq. (9)
  h: 0.4                      # s, smallest time headway in the study's human driving data
ecu:
  cmd_rate_hz: 33.333333333333336   # = 100/3, 1/it is exactly 0.03 in binary floating point: ACC_CONTROL every 30 ms, as openpilot sends it (opendbc car/toyota/carcontroller.py: every 3rd 100 Hz frame)
  status_rate_hz: 10          # no ECU_STATUS on this car; kept for the fs_ecu log view
  radar_period_s: 0.05        # radar TRACK_A/B, 20 Hz (opendbc toyota_tss2_adas.dbc; the 2017 candump)
  ego_period_s: 0.02          # SPEED 0x0B4, 50 Hz nominal; the 2017 TSS-P candump in ../shared/data shows 41.5 Hz (median 24 ms, largest gap 39 ms), inside the 60 ms limit below
  stale_periods: 3            # fresh = a valid frame within 3 periods: SPEED 60 ms, TRACK_A 150 ms, the certificate's input ages
  gap_resolution_m: 0.04      # TRACK_A LONG_DIST step (opendbc toyota_tss2_adas.dbc): the certificate's gap error bound
  rel_speed_resolution_mps: 0.025   # TRACK_A REL_SPEED step (same DBC): its rel-speed error bound
  ego_speed_resolution_mps: 0.002777777777777778   # SPEED step 0.01 km/h (opendbc toyota_nodsu_pt): its ego error bound
  reengage_cycles: 17         # 0.5 s of valid inputs at 33.3 Hz before engaging (as paper's 10 at 20 Hz)
  max_accel: 2.0              # m/s^2 bound on the v_cmd rise (paper.yaml; ACCEL_CMD is then limited to rise at 4 m/s^3)
  max_jerk: 5.0               # m/s^3 bound on the change of that rise (paper.yaml)
  failsafe_decel: 2.0         # m/s^2 ramp of v_cmd when disengaged (ACCEL_CMD is 0 then, the car's own cruise decides)
guard:
  table: default              # fs_ecu/tables/toyota_rav4_tss2_lag.npz (4-D, reach config toyota_rav4_tss2_lag)
  margin: 0.0                 # m; NOMINAL needs V > margin
  hysteresis: 0.5             # m; leave OVERRIDE when V > margin + hysteresis
  fallback_table: default     # the shipped fallback table of this loop whose actuator interval covers this one (found by hash)
  fallback_hold_s: 0.03       # s; the ACC_CONTROL period: the fallback brakes at -u_min = 3.0 m/s^2 through it
