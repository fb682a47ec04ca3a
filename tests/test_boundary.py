"""Empirical stability boundaries: the linear benchmark of PAPER-NOTES section 3 (known exact
periodic limit), the monotonicity report, the commander block and the figure.

Speed: the linear loop is simulated on a coarse guard grid (its samples are timer-driven, so
``max_step = 0.05`` s loses no event) and the commander block on a reduced model.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from hai_analysis.library import SearchRescueConfig, classical_etc_loop, search_and_rescue
from hai_analysis.simulate import SimulationSettings
from hai_analysis.validate import COMMANDER_TOL, empirical_boundary

A = np.array([[0.0, 1.0], [-2.0, 3.0]])
B = np.array([[0.0], [1.0]])
K = np.array([[1.0, -4.0]])
#: The closed-form emulation bound of PAPER-NOTES section 3 (s).
CLOSED_FORM_TAU = 0.16186
#: Horizon long enough for the decay criterion to resolve the boundary to BOUNDARY_ACCURACY.
LINEAR_HORIZON = 40.0
#: How close the empirical boundary must come to the exact periodic limit (s): the
#: bisection width plus the horizon bias of the decay criterion.
BOUNDARY_ACCURACY = 0.015
COARSE = SimulationSettings(max_step=0.05, event_tol=1e-9)
X0S = [[1.0, 0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0, 0.0]]


def exact_periodic_limit() -> float:
    """Largest period h with rho(e^{Ah} + int_0^h e^{As} ds B K) < 1 (ZOH, sampled state)."""
    def rho(h):
        M = expm(np.block([[A, B @ K], [np.zeros((2, 4))]]) * h)
        return max(abs(np.linalg.eigvals(M[:2, :2] + M[:2, 2:])))
    return brentq(lambda h: rho(h) - 1.0, 0.3, 0.8)


@pytest.fixture(scope="module")
def periodic_boundary():
    sys = classical_etc_loop(A, B, K, sigma=0.0)
    return empirical_boundary(sys, X0S[:1], tau_lo=0.1, tau_hi=1.0, tol=0.004, horizon=LINEAR_HORIZON,
                              certified_tau=CLOSED_FORM_TAU, settings=COARSE, grid_points=6)


def test_periodic_boundary_matches_exact_limit(periodic_boundary):
    exact = exact_periodic_limit()
    assert exact == pytest.approx(0.595, abs=5e-4)
    res = periodic_boundary
    assert res.status.startswith("bracketed") and res.monotone
    assert res.bracket[1] - res.bracket[0] <= 0.004
    assert abs(res.tau - exact) <= BOUNDARY_ACCURACY
    assert res.tau <= exact + 1e-9  # a finite horizon can only make the estimate lower
    assert res.tau > CLOSED_FORM_TAU
    assert res.conservatism_ratio == pytest.approx(res.tau / CLOSED_FORM_TAU) and res.conservatism_ratio > 3.5


def test_points_table_and_plot(periodic_boundary):
    import matplotlib.pyplot as plt

    df = periodic_boundary.to_pandas()
    assert list(df.columns) == ["tau", "stable", "worst_metric", "non_monotone"]
    assert df["tau"].is_monotonic_increasing and not df["non_monotone"].any()
    before = dict(plt.rcParams)
    art = periodic_boundary.plot()
    assert art["boundary"] is not None and art["certified"] is not None and art["non_monotone"] is None
    assert dict(plt.rcParams) == before
    plt.close("all")


def test_non_monotone_verdicts_are_reported():
    """A criterion that fails on (0.3, 0.5) only: bisection finds 0.3, and the stable points above are reported."""
    sys = classical_etc_loop(A, B, K, sigma=0.0)

    def check(traj, z0):
        tau = float(traj.params[0])
        ok = not (0.3 < tau < 0.5)
        return ok, 0.0 if ok else 1.0

    res = empirical_boundary(sys, X0S[:1], tau_lo=0.1, tau_hi=0.9, tol=0.01, horizon=0.2,
                             criterion=(check, 0.5, "synthetic"), grid_points=9, settings=COARSE)
    assert res.tau == pytest.approx(0.3, abs=0.01)
    assert not res.monotone and np.all(res.non_monotone >= 0.5)
    assert "NOT monotone" in res.status


def test_bad_arguments():
    sys = classical_etc_loop(A, B, K)
    with pytest.raises(ValueError, match="tau_lo < tau_hi"):
        empirical_boundary(sys, X0S, tau_lo=1.0, tau_hi=0.5, tol=0.01, horizon=1.0)
    with pytest.raises(ValueError, match="sampler"):
        empirical_boundary(sys, X0S, sampler="human", tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)
    with pytest.raises(ValueError, match="no parameter tau_c"):
        empirical_boundary(sys, X0S, sampler="commander", tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)
    with pytest.raises(ValueError, match="pattern"):
        empirical_boundary(sys, X0S, patterns=("plant-first",), tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)


@pytest.mark.slow
def test_commander_block_boundary_on_a_reduced_model():
    """Commander sampler of a 3-agent, 2-survivor loop (tau_p = 0.1), both jump orders, mission C."""
    loop = search_and_rescue(SearchRescueConfig(n_agents=3, n_survivors=2))
    res = empirical_boundary(loop, ["C"], sampler="commander", tau_lo=0.5, tau_hi=20.0, tol=1.0,
                             horizon=40.0, params={"tau_p": 0.1}, grid_points=5,
                             settings=SimulationSettings(max_step=0.05, event_tol=1e-9))
    assert res.patterns == ("plant-first", "commander-first")
    assert res.threshold == COMMANDER_TOL
    assert res.stable[0]  # converges at tau_c = 0.5
    assert res.bracket[0] < res.bracket[1] and res.tau >= 0.5
    assert res.to_pandas()["stable"].iloc[0]
