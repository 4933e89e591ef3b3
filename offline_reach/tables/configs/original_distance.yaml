# Original FollowerStopper, distance criterion (paper sec. IV).
name: original_distance
profile: original_distance
controller: fs
system: closed_loop
grid:
  gap: [0.0, 160.0, 101]        # m; 1.6 m cells; off-grid states are UNVERIFIED (guard disengages): cover distant leads
  rel_speed: [-20.0, 15.0, 71]  # m/s; 0.5 m/s cells
  ego_speed: [0.0, 35.0, 71]    # m/s; 0.5 m/s cells (data up to 31 m/s, r = 30 m/s)
horizon_s: 10.0                  # s; see docs/offline_reach_solver.md (Known limitations)
scheme: weno5_rk3
dissipation: local
cfl: 0.75                       # <= 0.8; hj_reachability default
conv_tol: 0.001                  # m/s; early stop; FS tubes never get there, the fallback tube does at ~15 s
