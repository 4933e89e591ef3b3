# The guard's fallback on the Toyota RAV4 TSS2 behind its actuator (tau_a in [0.2, 0.6] s, dead time
# <= 0.1 s, the toyota_rav4_tss2_lag profile's vehicle.actuator): full braking at u_min requested through the
# lag. The 4-D fallback table of that loop; grid as toyota_rav4_tss2_lag.yaml.
name: toyota_rav4_tss2_lag_fallback
profile: toyota_rav4_tss2_lag
controller: fallback
system: closed_loop
grid:
  gap: [0.0, 160.0, 61]         # m; 2.67 m cells (a 4-D grid costs n_accel x more than the 3-D one)
  rel_speed: [-20.0, 15.0, 41]  # m/s; 0.875 m/s cells
  ego_speed: [0.0, 35.0, 41]    # m/s; 0.875 m/s cells
  ego_accel: [-3.0, 1.5, 11]    # m/s^2; the RAV4's [u_min, u_max], 0.45 m/s^2 cells
horizon_s: 10.0                 # s; as the 3-D tables
scheme: weno5_rk3
dissipation: local
cfl: 0.75                       # <= 0.8; hj_reachability default
conv_tol: 0.001                 # m/s; early stop (the fallback tube converges)
