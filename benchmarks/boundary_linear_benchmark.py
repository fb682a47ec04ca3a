"""Empirical stability boundary of the docs/certify.md, closed form linear benchmark and its conservatism ratios.

Run: python benchmarks/boundary_linear_benchmark.py
"""
from hai_analysis.library import classical_etc_loop
from hai_analysis.simulate import SimulationSettings
from hai_analysis.validate import empirical_boundary
A, B, K = [[0, 1], [-2, 3]], [[0], [1]], [[1, -4]]
for tau_star, name in ((0.16186, "closed form"), (0.3753, "tight")):
    r = empirical_boundary(classical_etc_loop(A, B, K, sigma=0.0), [[1, 0, 1, 0, 0], [0, 1, 0, 1, 0]],
                           tau_lo=0.05, tau_hi=1.0, tol=0.002, horizon=100.0, certified_tau=tau_star,
                           settings=SimulationSettings(max_step=0.05, event_tol=1e-9))
    print(name, r.tau, r.bracket, r.status, round(r.conservatism_ratio, 3))
