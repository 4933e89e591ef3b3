# The guard's fallback (full braking at the vehicle's u_min) behind the paper_lagged actuator: the 4-D fallback
# table of that loop (the HJ set of the guard's other policy; docs/certify.md compares W with both).
# The ego's actual acceleration is a state: a' = (a_req(t - theta) - a)/tau_a, any tau_a in the interval
# (the adversary's), any dead time up to dead_time_max (see docs/offline_reach_solver.md, the 4-D model).
name: paper_lagged_fallback
profile: paper
controller: fallback
system: closed_loop
grid:
  gap: [0.0, 160.0, 61]         # m; 2.67 m cells (coarser than the 3-D tables': a 4-D grid costs n_accel x more)
  rel_speed: [-20.0, 15.0, 41]  # m/s; 0.875 m/s cells
  ego_speed: [0.0, 35.0, 41]    # m/s; 0.875 m/s cells
  ego_accel: [-5.3, 3.5, 11]    # m/s^2; the vehicle's [u_min, u_max], 0.88 m/s^2 cells (21 points: 3.6x the solve time)
actuator:                       # the profile has no vehicle.actuator block: the interval of this study
  tau_lo: 0.2                   # s; a plausible powertrain/brake lag interval for a passenger car
  tau_hi: 0.6                   # s; (openpilot's per-car longitudinalActuatorDelay is of this order)
  dead_time_max: 0.1            # s; opendbc's Toyota PCM model aligns command and response by 0.15 s at 100 Hz
horizon_s: 10.0                 # s; as the 3-D tables
scheme: weno5_rk3
dissipation: local
cfl: 0.75                       # <= 0.8; hj_reachability default
conv_tol: 0.001                 # m/s; early stop (the fallback tube converges)
