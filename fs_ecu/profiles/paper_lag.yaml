# paper.yaml with the car's actuator in the model: the velocity law is the interface's request and
# the ego's actual acceleration follows it through a first-order lag behind a dead time
# (vehicle.actuator). Every other number is paper.yaml's (sources there). Its closed-loop hash is
# paper's (the actuator is recorded apart, fs_ecu/model/table.py): paper's 3-D table does not cover
# this interval and is refused for it; its table is the 4-D one of reach config paper_lagged.
name: paper_lag
description: modified FollowerStopper, time-headway criterion, corrected vehicle model behind a lagged, delayed actuator
controller:
  name: modified_followerstopper
  omega: [4.5, 5.25, 6.0]     # m, paper sec. II-B (the study's design values)
  alpha: [1.5, 1.0, 0.5]      # m/s^2, paper sec. II-B
  h: [0.4, 1.2, 1.8]          # s, paper eq. (10): h_1, h_2, h_3
  r: 30.0                     # m/s, paper sec. II-B ("r is 30 m/s")
vehicle:
  model: corrected            # lead speed clamped at 0, ego may pull away (README: vehicle model)
  tau: 1.0                    # s; the explicit velocity loop a = (v_cmd - v)/tau, gain 1/tau = 1.0 s^-1 (the study's on-car P controller, 0.8-1.0): the 0.1 s of the study's reachability code drives a 2 Hz stop-go limit cycle (docs/hil.md, "Drive quality")
  u_min: -5.3                 # m/s^2, the study's reachability code
  u_max: 3.5                  # m/s^2, the study's reachability code
  actuator:                   # the car's actual acceleration a follows the request through a' = (a_req(t - theta) - a)/tau_a (docs/fs_ecu.md, "Actuator"); a stays in [u_min, u_max]
    tau_lo: 0.2               # s; the lag interval's fast end: an assumed range, no public measurement of the study's RAV4 exists. openpilot plans with one lumped response delay for Toyota, 0.15 s (opendbc car/interfaces.py longitudinalActuatorDelay, "use .15s for now"; 0.05 s for TSS2 hybrids, car/toyota/interface.py); a lag below 0.2 s is outside this claim
    tau_hi: 0.6               # s; the slow end, 4x openpilot's 0.15 s and 2x the HIL's default RAV4 lag (0.3 s): a slow actuator is the dangerous one (braking builds up from the acceleration in flight)
    dead_time_max: 0.1        # s; an assumed bound on the pure delay between the request on the bus and the actuator's first response (the command's own hold and age are the certificate's, apart): two thirds of openpilot's lumped 0.15 s above
disturbance:
  d_min: -3.5                 # m/s^2, lead acceleration bounds of the study's reachability code
  d_max: 3.5
criterion:
  kind: headway               # l(z) = gap - h * ego_speed, paper eq. (9)
  h: 0.4                      # s, smallest time headway in the study's human driving data
ecu:
  cmd_rate_hz: 20             # CRUISE_CMD, DBC GenMsgCycleTime 50 ms
  status_rate_hz: 10          # ECU_STATUS, DBC GenMsgCycleTime 100 ms
  radar_period_s: 0.05        # RADAR_LEAD, 20 Hz
  ego_period_s: 0.02          # EGO_SPEED, 50 Hz
  stale_periods: 3            # fresh = a valid frame within 3 periods
  reengage_cycles: 10         # 0.5 s of valid inputs at 20 Hz before engaging
  max_accel: 2.0              # m/s^2 bound on SPEED_CMD rise (comfort; above the on-car 1.5 m/s^2 saturation)
  max_jerk: 5.0               # m/s^3 bound on the change of that rise
  failsafe_decel: 2.0         # m/s^2 ramp of SPEED_CMD when disengaged (within the on-car -3.0 m/s^2 saturation)
guard:
  table: default              # the 4-D table shipped for this profile (fs_ecu/tables/paper_lag.npz, reach config paper_lagged)
  margin: 0.0                 # m; NOMINAL needs V > margin
  hysteresis: 0.5             # m; leave OVERRIDE when V > margin + hysteresis
  fallback_table: default     # the fallback's own table, found among the shipped ones by its closed loop's hash
  fallback_hold_s: 0.05       # s; the fallback brakes at -vehicle.u_min through command periods up to this (20 Hz)
