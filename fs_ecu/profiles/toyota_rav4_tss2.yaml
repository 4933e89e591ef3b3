# The study's car: a 2019-2021 Toyota RAV4 (TSS2) commanded through ACC_CONTROL (0x343) behind a
# comma.ai panda in Toyota safety mode (docs/toyota_rav4.md). The controller, disturbance and
# criterion are paper.yaml's (sources there); the vehicle block is the law this interface puts on
# the bus, ACCEL_CMD = clip((v_cmd - v_ego)/tau, u_min, u_max), so the table certifies exactly it.
name: toyota_rav4_tss2
description: modified FollowerStopper on a Toyota RAV4 TSS2 via ACC_CONTROL (panda Toyota safety), time-headway criterion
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
  table: default              # fs_ecu/tables/toyota_rav4_tss2.npz
  margin: 0.0                 # m; NOMINAL needs V > margin
  hysteresis: 0.5             # m; leave OVERRIDE when V > margin + hysteresis
  fallback_table: default     # fs_ecu/tables/toyota_rav4_tss2_fallback.npz, found by its closed loop's hash
  fallback_hold_s: 0.03       # s; the ACC_CONTROL period: the fallback brakes at -u_min = 3.0 m/s^2 through it
