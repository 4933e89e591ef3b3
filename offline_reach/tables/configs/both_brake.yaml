# Accuracy reference: the both-brake game (free ego control, maximising) has a
# closed-form value (offline_reach/closed_form.py). Distance criterion, T = 4 s.
name: both_brake
profile: original_distance     # distance criterion; controller block unused by both_brake
system: both_brake
grid:
  gap: [0.0, 100.0, 61]
  rel_speed: [-20.0, 15.0, 61]
  ego_speed: [0.0, 35.0, 61]
horizon_s: 4.0
scheme: weno5_rk3
dissipation: local
cfl: 0.75
conv_tol: null
