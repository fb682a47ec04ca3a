"""The badly scaled linear loops shared by the scaling and H-infinity tests (see ``test_certify_scaling``)."""

import numpy as np

from hai_analysis.certify import LinearLoop, classic_loops, random_loop

TAB = classic_loops()["tabuada2007"]


def time_scaled(loop: LinearLoop, s: float) -> LinearLoop:
    return LinearLoop(s * loop.A, s * loop.B, loop.K, loop.C, name=f"{loop.name}-t{s:g}")


def similar(loop: LinearLoop, t_diag) -> LinearLoop:
    T = np.diag(t_diag)
    Ti = np.diag(1.0 / np.asarray(t_diag, dtype=float))
    return LinearLoop(Ti @ loop.A @ T, Ti @ loop.B, loop.K, loop.C @ T, name=f"{loop.name}-similar")


STIFF = LinearLoop([[-1.0, 1e8], [0.0, -2.0]], [[0.0], [1.0]], [[0.0, -5.0]], name="stiff-1e8")
SMALL = {
    "stiff": STIFF,
    "tab-t1e8": time_scaled(TAB, 1e8),
    "tab-t1e-8": time_scaled(TAB, 1e-8),
    "tab-t0.1": time_scaled(TAB, 0.1),
    "tab-t0.2": time_scaled(TAB, 0.2),
    "tab-similar": similar(TAB, [1.0, 1e6]),
}
BIG = random_loop(np.random.default_rng(0), 30, 8, name="lqr-30")
