"""The HJ level-set solver, in hj_reachability's layout: grid, dynamics, Hamiltonian, upwind
derivatives, dissipation and time integration each in a module of its own, combined by
``settings.SolverSettings`` (schemes are values) and run by ``solve.solve``; ``kernels`` holds the
fused numba stage kernel. Depends only on numpy, numba and fs_ecu.model (the dynamics' law)."""
