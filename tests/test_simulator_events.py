"""Event location on dense output against the re-integrating reference; timer gates; lazy outputs.

The reference locator (``event_location="reintegrate"``) is the simulator's
original algorithm; the dense locator must give the same arcs on the
paper's missions (sample times and states to :data:`AGREE_TOL`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hai_analysis._errors import ParameterError
from hai_analysis.library import HORIZON, mission_initial_state, search_and_rescue
from hai_analysis.simulate import HybridSystem, JumpComponent, SimulationSettings, Simulator, simulate
from hai_analysis.simulate._timers import timer_gates

#: Issue 9: event times and states of the two engines agree to this.  Measured
#: (both jump orders, M^A, M^B, M^C, tau = 0.1 and 1): 1.3e-10 in time and
#: 6e-10 in state, at a nearly grazing commander crossing (dpsi/dt ~ 1e-4)
#: where 1e-14 of psi moves the crossing by 1e-10.
AGREE_TOL = 1e-9
#: Both locators stop within event_tol = 1e-12 of the crossing; on a flow
#: with a closed-form crossing they agree with it to a few event_tol.
LOCATE_TOL = 5e-12
PAPER_TAUS = (0.1, 1.0)
DEFAULT_KP = 4.0


@pytest.fixture(scope="module")
def loop():
    return search_and_rescue()


def _mission(loop, mission, tau):
    params = {"tau_p": tau, "tau_c": tau, "k_p": DEFAULT_KP}
    return mission_initial_state(loop, mission, params=params), params


def assert_same_arcs(a, b, tol=AGREE_TOL):
    """Same sample sequence; sample times and states within ``tol`` (absolute, states relative to max(1, |x|))."""
    assert a.termination is b.termination
    assert np.array_equal(a.sample_component, b.sample_component)
    assert np.array_equal(a.sample_j, b.sample_j)
    assert np.max(np.abs(a.sample_t - b.sample_t), initial=0.0) <= tol
    for xa, xb in ((a.sample_x_before, b.sample_x_before), (a.sample_x_after, b.sample_x_after)):
        assert np.max(np.abs(xa - xb) / np.maximum(1.0, np.abs(xa)), initial=0.0) <= tol
    assert np.max(np.abs(a.x[-1] - b.x[-1]) / np.maximum(1.0, np.abs(a.x[-1]))) <= tol


@pytest.mark.parametrize("order", [(0, 1), (1, 0)], ids=["plant-first", "commander-first"])
@pytest.mark.parametrize("tau", PAPER_TAUS)
@pytest.mark.parametrize("mission", "ABC")
def test_dense_and_reintegrating_engines_agree_on_the_paper_missions(loop, mission, tau, order):
    system = loop.hybrid.with_jump_order(order)
    z0, params = _mission(loop, mission, tau)
    dense = simulate(system, z0, (0.0, HORIZON), params=params, throw=True)
    reference = simulate(system, z0, (0.0, HORIZON), params=params, throw=True,
                         settings=SimulationSettings(event_location="reintegrate"))
    assert dense.n_jumps > 0
    assert_same_arcs(dense, reference)


def _sampled_decay():
    """x' = -x + u/2 with u held; event-triggered sampling u+ = x when eta >= T and (x - u)^2 >= 1e-4."""
    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", 3), ca.SX.sym("p", 1)
    x, u, eta = z[0], z[1], z[2]
    error = (x - u) ** 2 - 1e-4
    fun = lambda name, e: ca.Function(name, [t, z, p], [e])  # noqa: E731
    return HybridSystem(
        "decay", ("x", "u", "eta"), fun("f", ca.vertcat(-x + u / 2, 0, 1)),
        (JumpComponent("sampler", fun("d", ca.fmin(eta - p[0], error)), fun("g", ca.vertcat(x, x, 0))),),
        flow_margin=fun("c", ca.fmax(p[0] - eta, -error)), param_names=("T",), param_values=np.array([0.3]),
        outputs=fun("y", 2 * x), output_names=("twice_x",),
    )


def test_both_locators_find_a_closed_form_crossing():
    """x' = -x from x = 1 crosses x = 0.3 at t* = ln(1/0.3) (the guard x <= 0.3)."""
    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", 1), ca.SX.sym("p", 0)
    fun = lambda name, e: ca.Function(name, [t, z, p], [e])  # noqa: E731
    system = HybridSystem("decay1", ("x",), fun("f", -z[0]),
                          (JumpComponent("low", fun("d", 0.3 - z[0]), fun("g", ca.vertcat(1.0))),))
    exact = np.log(1 / 0.3)
    for how in ("dense", "reintegrate"):
        traj = simulate(system, [1.0], 1.5, settings=SimulationSettings(event_location=how))
        assert traj.sample_t[0] == pytest.approx(exact, abs=LOCATE_TOL)
        assert traj.sample_x_before[0, 0] <= 0.3 + LOCATE_TOL   # psi >= 0 at the event point


def test_dense_locator_falls_back_where_newton_cannot_decide(monkeypatch):
    """psi = min(eta - T, 0): dpsi/dt = 0 past the crossing, so the reference iteration finishes the job."""
    from hai_analysis.simulate import _events

    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", 1), ca.SX.sym("p", 1)
    fun = lambda name, e: ca.Function(name, [t, z, p], [e])  # noqa: E731
    system = HybridSystem("flat", ("eta",), fun("f", ca.DM.ones(1)),
                          (JumpComponent("tick", fun("d", ca.fmin(z[0] - p[0], 0)), fun("g", ca.DM.zeros(1))),),
                          param_names=("T",), param_values=np.array([0.3]))
    calls = []
    reference = _events.locate_reintegrate
    monkeypatch.setattr(_events, "locate_reintegrate", lambda *a: calls.append(a) or reference(*a))
    dense = simulate(system, [0.0], 1.0)
    assert calls  # the fallback ran
    exact = 0.3 * np.arange(1, 4)
    assert np.allclose(dense.sample_t, exact, rtol=0, atol=LOCATE_TOL)
    assert np.all(dense.sample_x_before[:, 0] >= 0.3 - LOCATE_TOL)


def test_timer_gates_are_read_from_the_guards(loop):
    gates = timer_gates(loop.hybrid)
    names = loop.hybrid.state_names
    assert gates is not None
    assert {names[i] for i in gates.state} == {"eta_p", "eta_c"}
    assert {loop.hybrid.param_names[j] for j in gates.param} == {"tau_p", "tau_c"}
    # a guard without a timer term: no gates
    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", 1), ca.SX.sym("p", 0)
    fun = lambda name, e: ca.Function(name, [t, z, p], [e])  # noqa: E731
    plain = HybridSystem("plain", ("x",), fun("f", -z[0]), (JumpComponent("j", fun("d", -z[0]), fun("g", z)),))
    assert timer_gates(plain) is None


def test_gated_screen_matches_the_full_screen(monkeypatch):
    """The gates skip terms only where they are negative: the same arc as screening every term everywhere."""
    from hai_analysis.simulate._screen import Screener

    system = _sampled_decay()
    gated = simulate(system, [1.0, 0.0, 0.0], 3.0)
    gates = Simulator(system)._c.gates
    assert gates is not None
    monkeypatch.setattr(Screener, "open_groups", lambda self, xs, p: np.ones((xs.shape[0], gates.n_groups), bool))
    full = simulate(system, [1.0, 0.0, 0.0], 3.0)
    assert gated.n_jumps > 3
    assert np.array_equal(gated.sample_t, full.sample_t)
    assert np.array_equal(gated.x, full.x)


def test_outputs_are_evaluated_on_request_only():
    system = _sampled_decay()
    traj = simulate(system, [1.0, 0.0, 0.0], 2.0)
    assert "y" not in traj.__dict__
    late = traj.outputs_at(traj.t >= 1.0)                  # only these points
    column = traj.output("twice_x")                        # only this output
    assert "y" not in traj.__dict__
    assert np.allclose(column, 2 * traj.state("x"), rtol=0, atol=1e-15)
    assert traj.y.shape == (traj.t.size, 1) and "y" in traj.__dict__   # every output, kept
    assert np.array_equal(late, traj.y[traj.t >= 1.0])
    assert np.array_equal(column, traj.output("twice_x"))


def test_lazy_outputs_survive_pickling_and_saving(tmp_path):
    import pickle

    from hai_analysis.simulate import HybridTrajectory

    traj = simulate(_sampled_decay(), [1.0, 0.0, 0.0], 2.0)
    back = pickle.loads(pickle.dumps(traj))
    assert back.output_fn is None and np.array_equal(back.y, traj.y)
    loaded = HybridTrajectory.load(traj.save(tmp_path / "arc.npz"))
    assert np.array_equal(loaded.y, traj.y)


def test_unknown_event_location_is_refused():
    with pytest.raises(ParameterError, match="event_location must be one of 'dense', 'reintegrate'"):
        SimulationSettings(event_location="bisect")
