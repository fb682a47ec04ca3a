"""Shared fixtures: a small scalar HAI loop whose every map is known by hand."""

from __future__ import annotations

import casadi as ca
import matplotlib
import pytest

matplotlib.use("Agg")

from hai_analysis.blocks import (  # noqa: E402
    CommanderInterface,
    CommanderTrust,
    Parameter,
    ParameterSet,
    PerformanceEstimation,
    StatusInterface,
    SystemDynamics,
    TriggerRule,
    foh,
    zoh,
)
from hai_analysis.loop import assemble  # noqa: E402


def pytest_report_header(config):
    """Name the BLAS library and kernel of this run (numerical failures can depend on it: issue 21)."""
    import os

    import numpy  # noqa: F401  (loads the BLAS libraries threadpoolctl reports)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    libs = sorted({f"{i.get('internal_api')} {i.get('version')} kernel {i.get('architecture', '?')}"
                   for i in threadpool_info() if i.get("user_api") == "blas"})
    env = ", ".join(f"{k}={os.environ[k]}" for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ)
    return f"blas: {'; '.join(libs) or 'none found'} ({env or 'OPENBLAS_CORETYPE unset'})"


def build_toy_loop(commander_protocol: str = "zoh", with_time: bool = False):
    """Scalar loop: X' = -a X + b R (+ E_a(t)), Ya = X, ZOH status, Ys = S,
    P' = Ys - P, T' = k (P - T), Yc = g T, and ZOH or FOH into R."""
    ps = ParameterSet([Parameter("a", 2.0), Parameter("b", 1.0), Parameter("k", 0.5), Parameter("g", 1.5),
                       Parameter("tau_p", 0.1), Parameter("tau_c", 0.2), Parameter("w", 1.0)])
    t, X, R, E = ca.SX.sym("t"), ca.SX.sym("X"), ca.SX.sym("R"), ca.SX.sym("E")
    env = ca.sin(ps["w"] * t) if with_time else ca.SX(0)
    dyn = SystemDynamics.define(X, R, -ps["a"] * X + ps["b"] * R + E, X, E_a=E, env=env, t=t, params=ps,
                                state_names=["X"], output_names=["Ya"])
    S = ca.SX.sym("S")
    status = StatusInterface.define(zoh(1), S, S, params=ps, names=["S"], output_names=["Ys"])
    P, Ys, T = ca.SX.sym("P"), ca.SX.sym("Ys"), ca.SX.sym("T")
    perf = PerformanceEstimation.define(P, Ys, Ys - P, params=ps, names=["P"])
    P_in = ca.SX.sym("P_in")
    trust = CommanderTrust.define(T, P_in, Ys, ps["k"] * (P_in - T), ps["g"] * T, params=ps,
                                  kappa_names=("k", "g"), names=["T"], output_names=["Yc"])
    cmd = CommanderInterface(zoh(1) if commander_protocol == "zoh" else foh(1), names=("R",))
    plant_rule = TriggerRule(lambda s: s.X[0] ** 2, lambda e: 10 * e[0] ** 2, tau="tau_p", name="plant")
    cmd_rule = TriggerRule(lambda s: (s.P[0] ** 2 + s.T[0] ** 2), lambda e: 10 * e[0] ** 2, tau="tau_c",
                           name="commander")
    return assemble("toy", commander=cmd, dynamics=dyn, status=status, performance=perf, trust=trust,
                    plant_trigger=plant_rule, commander_trigger=cmd_rule, params=ps)


@pytest.fixture(scope="session")
def toy_loop():
    return build_toy_loop()


@pytest.fixture(scope="session")
def toy_loop_foh():
    return build_toy_loop("foh", with_time=True)


@pytest.fixture(scope="session")
def paper_loop():
    from hai_analysis.library import search_and_rescue

    return search_and_rescue()
