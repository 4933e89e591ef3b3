# The paper's open question: which FollowerStopper headways h = (h1, h2, h3) s keep the human-driving
# states safe, cost least in conservatism and drive most like a human? The paper picks (0.4, 1.2, 1.8).
# Coarse grid (41 x 29 x 29, same box as the shipped tables) and 20k verification samples per point:
# a design study, not a shipped table (`fs-reach build` makes those). 5 x 3 x 3 = 45 points, each
# certified; about 27 CPU-s each (a third the build, ~1 s the certificate, the rest the HIL replays
# of the two real drives): 45 points took 17 min on 2 workers at load ~4 on 2 shared cores
# (~10 min idle). Results: docs/sweeps.md.
#   fs-reach sweep headway -o out/sweep_headway --workers 2
name: headway
base: paper
grid: {gap: [0.0, 160.0, 41], rel_speed: [-20.0, 15.0, 29], ego_speed: [0.0, 35.0, 29]}
horizon_s: 10.0
build: {verify_samples: 20000, samples_per_round: 10000}
axes:
  controller.h.0: [0.2, 0.4, 0.6, 0.8, 1.0]
  controller.h.1: {offset_from: controller.h.0, values: [0.4, 0.8, 1.2]}
  controller.h.2: {offset_from: controller.h.1, values: [0.3, 0.6, 0.9]}
