# Modified FollowerStopper on the Toyota RAV4 TSS2 (tau 1.0 s, u in [-3.0, 1.5] m/s^2, the
# ACC_CONTROL law): the table of the toyota_rav4_tss2 profile. Grid and scheme as paper.yaml.
name: toyota_rav4_tss2
profile: toyota_rav4_tss2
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
conv_tol: 0.001                  # m/s; early stop
