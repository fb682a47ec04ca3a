"""Benchmark of the hybrid simulator: CVODES vs fixed-step RK on a ZOH loop.

The loop is ``x' = A x + B K xhat`` with ``xhat`` sampled every ``tau``
(:func:`hai_analysis.library.classical_etc_loop` with ``sigma = 0``), whose
states at the sampling instants are known exactly from ``scipy.linalg.expm``.
For each integrator setting it prints the largest error at the samples, the
compile time and the best-of-``REPEATS`` wall time of one simulation, and the
ratios to the default setting measured in the same run.  A second table
times the paper's search-and-rescue loop (mission A) and the agreement of the
final states across settings.

Run::

    /tmp/venv/bin/python benchmarks/bench_simulator.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.linalg import expm

from hai_analysis.library import HORIZON, classical_etc_loop, mission_initial_state, search_and_rescue
from hai_analysis.simulate import SimulationSettings, Simulator

A = np.array([[0.0, 1.0], [1.0, 0.0]])  # unstable open loop (eigenvalues +-1)
B = np.array([[0.0], [1.0]])
K = np.array([[-3.0, -3.0]])  # A + B K has eigenvalues -1, -2
TAU = 0.1
T_END = 10.05  # 100 samples; not a multiple of tau
X0 = np.array([1.0, -0.5])
REPEATS = 5

#: The loop's flow is affine, so ``flow_solver="auto"`` would take the exact path: every integrator row
#: forces integration; the exact path is its own row.
SETTINGS = {
    "cvodes adams (default integrator)": SimulationSettings(flow_solver="integrate"),
    "cvodes bdf": SimulationSettings(multistep="bdf", flow_solver="integrate"),
    "cvodes adams rtol=1e-10": SimulationSettings(rtol=1e-10, atol=1e-12, flow_solver="integrate"),
    "rk4, 4 steps / grid interval": SimulationSettings(integrator="rk", flow_solver="integrate"),
    "rk4, 1 step / grid interval": SimulationSettings(integrator="rk", rk_substeps=1, flow_solver="integrate"),
    "cvodes adams, chunk_steps=10": SimulationSettings(chunk_steps=10, flow_solver="integrate"),
    "exact (flow_solver=auto, default)": SimulationSettings(),
}


def exact_samples(n: int) -> np.ndarray:
    """Plant states just before samples 1..n (exact discretisation)."""
    big = np.zeros((3, 3))
    big[:2, :2], big[:2, 2:] = A, B
    phi = expm(big * TAU)
    closed = phi[:2, :2] + phi[:2, 2:] @ K
    xs, x = [], X0.copy()
    for _ in range(n):
        x = closed @ x
        xs.append(x)
    return np.array(xs)


def best_time(run) -> tuple[float, object]:
    """Best wall time of REPEATS calls (after one warm-up call) and the last result."""
    result = run()
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return min(times), result


def zoh_table() -> None:
    system = classical_etc_loop(A, B, K, tau=TAU)
    z0 = np.concatenate([X0, X0, [0.0]])
    rows = []
    for label, settings in SETTINGS.items():
        start = time.perf_counter()
        sim = Simulator(system, settings)
        compile_s = time.perf_counter() - start
        wall, traj = best_time(lambda: sim.run(z0, (0.0, T_END)))
        err = np.max(np.abs(traj.sample_x_before[:, :2] - exact_samples(traj.n_jumps)))
        rows.append((label, traj.n_jumps, err, compile_s, wall))
    ref_err, ref_wall = rows[0][2], rows[0][4]
    print(f"ZOH loop, tau={TAU}, horizon {T_END} s, best of {REPEATS}")
    print(f"{'setting':32s} {'jumps':>5s} {'max err':>9s} {'err/ref':>8s} {'compile':>8s} {'wall':>8s} {'wall/ref':>8s} {'per jump':>9s}")
    for label, n, err, comp, wall in rows:
        print(f"{label:32s} {n:5d} {err:9.2e} {err / ref_err:8.2g} {comp * 1e3:6.1f}ms {wall * 1e3:6.1f}ms "
              f"{wall / ref_wall:8.2f} {wall / n * 1e6:7.0f}us")  # fmt: skip


def search_rescue_table() -> None:
    loop = search_and_rescue()
    x0 = mission_initial_state(loop, "A")
    rows = []
    for label in ("cvodes adams (default integrator)", "cvodes bdf", "rk4, 4 steps / grid interval"):
        sim = Simulator(loop.hybrid, SETTINGS[label])
        wall, traj = best_time(lambda: sim.run(x0, (0.0, HORIZON)))
        rows.append((label, traj, wall))
    ref = rows[0][1].x[-1]
    print(f"\nsearch and rescue, mission A, horizon {HORIZON} s, best of {REPEATS}")
    print(f"{'setting':32s} {'plant':>5s} {'cmdr':>5s} {'wall':>8s} {'wall/ref':>8s} {'|x_end - ref|':>13s}")
    for label, traj, wall in rows:
        print(f"{label:32s} {traj.sample_count('plant'):5d} {traj.sample_count('commander'):5d} "
              f"{wall * 1e3:6.1f}ms {wall / rows[0][2]:8.2f} {np.max(np.abs(traj.x[-1] - ref)):13.2e}")  # fmt: skip


if __name__ == "__main__":
    zoh_table()
    search_rescue_table()
