"""Empirical stability boundaries: the linear benchmark of docs/certify.md, closed form (known exact
periodic limit) as a HybridSystem and as the built-in ClosedLoop ``tabuada2007`` (samplers and
convergence from the loop and the registry, also through the CLI), the monotonicity report,
the commander block and the figure.

Speed: the linear loop is simulated on a coarse guard grid (its samples are timer-driven, so
``max_step = 0.05`` s loses no event) and the commander block on a reduced model.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.linalg import expm
from scipy.optimize import brentq

from hai_analysis import certify
from hai_analysis.cli import main
from hai_analysis.library import MODELS, SearchRescueConfig, classical_etc_loop, search_and_rescue, tabuada_loop
from hai_analysis.library._search_rescue_params import CONVERGENCE_TOL
from hai_analysis.simulate import SimulationSettings
from hai_analysis.validate import EQUILIBRIUM_TOL, empirical_boundary, equilibrium_convergence, model_convergence

A = np.array([[0.0, 1.0], [-2.0, 3.0]])
B = np.array([[0.0], [1.0]])
K = np.array([[1.0, -4.0]])
#: The closed-form emulation bound of docs/certify.md, closed form (s).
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
    with pytest.raises(ValueError, match="needs a ClosedLoop"):
        empirical_boundary(sys, X0S, sampler="commander", tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)
    with pytest.raises(ValueError, match="mission name needs a ClosedLoop and initial_state"):
        empirical_boundary(sys, ["A"], tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)
    with pytest.raises(ValueError, match="pattern"):
        empirical_boundary(sys, X0S, patterns=("plant-first",), tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)


@pytest.mark.slow
def test_commander_block_boundary_on_a_reduced_model():
    """Commander sampler of a 3-agent, 2-survivor loop (plant tau 0.1), both jump orders, mission C."""
    loop = search_and_rescue(SearchRescueConfig(n_agents=3, n_survivors=2))
    spec = MODELS["search_and_rescue"]
    params = loop.tau_overrides({"plant": 0.1})
    res = empirical_boundary(loop, ["C"], sampler="commander", tau_lo=0.5, tau_hi=20.0, tol=1.0,
                             horizon=40.0, params=params, grid_points=5, initial_state=spec.initial_state,
                             criterion=model_convergence(spec, loop, params),
                             settings=SimulationSettings(max_step=0.05, event_tol=1e-9))
    assert res.patterns == ("plant-first", "commander-first")
    assert res.tau_params == (loop.samplers["commander"].tau,)
    assert res.threshold == CONVERGENCE_TOL
    assert res.stable[0]  # converges at tau_c = 0.5
    assert res.bracket[0] < res.bracket[1] and res.tau >= 0.5
    assert res.to_pandas()["stable"].iloc[0]


# ---------------------------------------------------------------- the same loop as a built-in ClosedLoop
TABUADA_EXACT = certify.exact_periodic_limit(certify.LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]]))
#: Tabuada's ClosedLoop boundary must land this close to the exact periodic limit (s).
TABUADA_ACCURACY = 0.02


@pytest.fixture(scope="module")
def tabuada():
    loop = tabuada_loop()      # sigma = 0: periodic sampling at tau
    spec = MODELS["tabuada2007"]
    res = empirical_boundary(loop, ["unit_x1"], tau_lo=0.1, tau_hi=1.0, tol=0.004, horizon=LINEAR_HORIZON,
                             initial_state=spec.initial_state, criterion=model_convergence(spec, loop),
                             settings=COARSE, grid_points=6, certified_tau=CLOSED_FORM_TAU)
    return loop, spec, res


def test_tabuada_closed_loop_boundary_matches_exact_limit(tabuada):
    """Samplers from loop.samplers (one, tau parameter ``tau``), convergence from the generic default."""
    loop, spec, res = tabuada
    assert spec.convergence is None and loop.samplers.names == ("plant",)
    assert TABUADA_EXACT == pytest.approx(exact_periodic_limit(), abs=1e-6)
    assert res.tau_params == ("tau",) and res.patterns == ("nominal",)
    assert res.threshold == EQUILIBRIUM_TOL and res.metric.startswith("max |z - z*|")
    assert res.status.startswith("bracketed") and res.monotone
    assert abs(res.tau - TABUADA_EXACT) <= TABUADA_ACCURACY
    assert res.tau <= TABUADA_EXACT + 1e-9


def test_tabuada_default_criterion_and_sampler_errors(tabuada):
    loop, spec, _ = tabuada
    z0 = spec.initial_state(loop, "unit_x1", loop.param_values())
    check, tol, _ = equilibrium_convergence(loop, z_guess=z0)
    from hai_analysis.simulate import simulate

    ok_traj = simulate(loop.hybrid, z0, (0.0, 20.0), params={"tau": 0.2})
    good, metric = check(ok_traj, z0)
    assert good and metric <= tol and check.series(ok_traj)[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"no sampler 'commander'; its samplers are plant"):
        empirical_boundary(loop, ["unit_x1"], sampler="commander", tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0,
                           initial_state=spec.initial_state)
    with pytest.raises(ValueError, match="initial_state"):
        empirical_boundary(loop, ["unit_x1"], tau_lo=0.1, tau_hi=0.5, tol=0.01, horizon=1.0)


def test_cli_boundary_on_tabuada(tmp_path):
    out = tmp_path / "b"
    runner = CliRunner()
    res = runner.invoke(main, ["boundary", "--model", "tabuada2007", "--mission", "unit_x1", "--tau-lo", "0.1",
                               "--tau-hi", "1.0", "--tol", "0.05", "--horizon", "30", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["model"] == "tabuada2007" and data["tau_parameters"] == ["tau"]
    assert abs(data["tau"] - TABUADA_EXACT) <= 0.05 + TABUADA_ACCURACY
    assert (out / "boundary.csv").is_file() and (out / "boundary.png").is_file()
    bad = runner.invoke(main, ["boundary", "--model", "tabuada2007", "--mission", "UNIT_X1", "--out", str(out)])
    assert bad.exit_code == 2 and "unknown mission" in bad.output
    bad = runner.invoke(main, ["boundary", "--model", "tabuada2007", "--sampler", "commander", "--out", str(out)])
    assert bad.exit_code == 2 and "no sampler 'commander'" in bad.output
