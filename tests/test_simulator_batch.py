"""The batch engine: a batch gives the arcs its members give alone."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hai_analysis._errors import ParameterError, SimulationError
from hai_analysis.library import HORIZON, mission_initial_state, search_and_rescue
from hai_analysis.simulate import (HybridSystem, JumpComponent, SimulationSettings, Simulator, TerminationCause,
                                   simulate_batch)

#: Issue 9: a batch member and the same mission alone agree to this (they
#: evaluate the same compiled code on the same inputs, so in fact exactly).
BATCH_TOL = 1e-9
DEFAULT_KP = 4.0


def assert_same_arc(a, b, tol=BATCH_TOL):
    assert a.termination is b.termination
    assert np.array_equal(a.sample_component, b.sample_component)
    assert np.max(np.abs(a.sample_t - b.sample_t), initial=0.0) <= tol
    assert np.max(np.abs(a.sample_x_after - b.sample_x_after), initial=0.0) <= tol
    assert a.t.shape == b.t.shape and np.max(np.abs(a.x - b.x)) <= tol


@pytest.fixture(scope="module")
def paper():
    loop = search_and_rescue()
    x0s, params = [], []
    for mission in "ABC":
        for tau in (0.1, 1.0):
            p = {"tau_p": tau, "tau_c": tau, "k_p": DEFAULT_KP}
            x0s.append(mission_initial_state(loop, mission, params=p))
            params.append(p)
    return loop, x0s, params


def test_a_batch_of_the_paper_missions_gives_each_member_its_own_arc(paper):
    loop, x0s, params = paper
    sim = Simulator(loop.hybrid)
    batch = sim.run_batch(x0s, HORIZON, params=params)
    for x0, p, member in zip(x0s, params, batch):
        assert_same_arc(member, sim.run(x0, HORIZON, params=p))
        assert member.n_jumps > 0


def test_threads_do_not_change_the_arcs(paper):
    loop, x0s, params = paper
    serial = simulate_batch(loop.hybrid, x0s[:2], 5.0, params=params[:2], threads=1)
    threaded = simulate_batch(loop.hybrid, x0s[:2], 5.0, params=params[:2], threads=2)
    for a, b in zip(serial, threaded):
        assert_same_arc(a, b, tol=0.0)


def _escape_system() -> HybridSystem:
    """x' = x^2 (finite escape at 1/x0) with a reset x+ = x/2 at x >= r."""
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("p", 1)
    fun = lambda name, e: ca.Function(name, [t, x, p], [e])  # noqa: E731
    return HybridSystem("escape", ("x",), fun("f", x[0] ** 2),
                        (JumpComponent("reset", fun("d", x[0] - p[0]), fun("g", x / 2)),),
                        param_names=("r",), param_values=np.array([1e300]))


#: A small CVODES step budget makes the escaping member fail fast.
ESCAPE_SETTINGS = SimulationSettings(max_num_steps=2000)


def test_parameter_forms_and_a_failing_member():
    """One member escapes (no reset), the others are reset; each ends as it does alone."""
    system = _escape_system()
    sim = Simulator(system, ESCAPE_SETTINGS)
    x0s = [[0.5], [0.5], [0.2]]
    params = [{"r": 1.0}, None, np.array([0.4])]
    batch = sim.run_batch(x0s, 3.0, params=params)
    alone = [sim.run(x0, 3.0, params=p) for x0, p in zip(x0s, params)]
    for a, b in zip(batch, alone):
        assert_same_arc(a, b)
    assert batch[0].success and batch[0].n_jumps > 0
    assert batch[1].termination in (TerminationCause.STEP_FAILURE, TerminationCause.NON_FINITE_STATE)
    shared = sim.run_batch(x0s, 1.0, params={"r": 1.0})
    as_rows = sim.run_batch(x0s, 1.0, params=np.array([[1.0]] * 3))
    for a, b in zip(shared, as_rows):
        assert_same_arc(a, b, tol=0.0)


def test_batch_errors():
    sim = Simulator(_escape_system(), ESCAPE_SETTINGS)
    assert sim.run_batch([], 1.0) == []
    with pytest.raises(ParameterError, match="one entry per mission"):
        sim.run_batch([[0.1], [0.2]], 1.0, params=[None])
    with pytest.raises(ParameterError, match="threads must be >= 1"):
        sim.run_batch([[0.1]], 1.0, threads=0)
    with pytest.raises(SimulationError, match="ended early"):
        sim.run_batch([[0.1], [0.5]], 3.0, throw=True)
