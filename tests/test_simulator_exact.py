"""Issue 9: the exact-discretisation fast path of flows affine in the state, with constant or sinusoidal forcing.

Every tolerance is stated where it is used.  The exact path and CVODES (rtol 1e-12) agree to
1e-9 in jump times and relative state at the jumps over tens of samples; the exact path is the
more accurate one (against CVODES at rtol 1e-14 the linear HAI loop's last jump time differs by
2e-10 exact, 4e-9 for CVODES at its default tolerance), so the tolerance is CVODES's.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from hai_analysis._errors import ParameterError
from hai_analysis.library import (LinearHAIConfig, classical_etc_loop, linear_hai_initial_state, linear_hai_loop,
                                  search_and_rescue, tabuada_initial_state, tabuada_loop)
from hai_analysis.simulate import (HybridSystem, HybridTrajectory, SimulationSettings, Simulator,
                                   TerminationCause, simulate)
from hai_analysis.simulate._exact import EXACT_AUTO_MAX_DIMENSION, ExactFlow, affine_flow, expm

#: Jump times of the two paths agree to this (s).
TIME_TOL = 1e-9
#: States at the jumps agree to this, relative to max(|x|, 1).
STATE_TOL = 1e-9
#: A batch member and the same mission alone (same code on the same inputs).
BATCH_TOL = 1e-9
#: The exact flow against a closed form, relative (rounding of a matrix exponential).
CLOSED_FORM_TOL = 1e-13

EXACT, INTEGRATE = SimulationSettings(flow_solver="exact"), SimulationSettings(flow_solver="integrate")


def _assert_arcs_agree(exact, integrated):
    assert exact.flow_solver == "exact" and integrated.flow_solver == "integrated"
    assert exact.termination is integrated.termination is TerminationCause.END_OF_HORIZON
    assert exact.n_jumps == integrated.n_jumps
    np.testing.assert_array_equal(exact.sample_component, integrated.sample_component)
    assert np.max(np.abs(exact.sample_t - integrated.sample_t)) <= TIME_TOL
    for a, b in ((exact.sample_x_before, integrated.sample_x_before),
                 (exact.sample_x_after, integrated.sample_x_after)):
        assert np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)) <= STATE_TOL


def _both(system, x0, horizon, params=None):
    return (simulate(system, x0, horizon, params=params, settings=EXACT),
            simulate(system, x0, horizon, params=params, settings=INTEGRATE))


# ------------------------------------------------------------------ agreement on qualifying systems
def test_periodic_sampling_tabuada_agrees():
    loop = tabuada_loop()
    exact, integrated = _both(loop.hybrid, tabuada_initial_state(loop, "diagonal"), 6.0)
    assert exact.n_jumps >= 50                    # a sample every tau = 0.1 s
    _assert_arcs_agree(exact, integrated)


def test_state_triggered_tabuada_agrees():
    loop = tabuada_loop()
    exact, integrated = _both(loop.hybrid, tabuada_initial_state(loop, "unit_x1"), 6.0, params={"sigma": 0.5})
    assert exact.n_jumps >= 20
    assert np.ptp(np.diff(exact.sample_t)) > 0.01   # state-dependent: the intervals differ
    _assert_arcs_agree(exact, integrated)


def test_the_exact_path_is_the_accurate_one():
    """Over 10 s (36 samples) CVODES at rtol 1e-12 drifts to 3e-9 in the jump times; at rtol 1e-14 it is
    within 1e-10 of the exact path (measured 3e-11)."""
    loop = tabuada_loop()
    x0, params = tabuada_initial_state(loop, "unit_x1"), {"sigma": 0.5}
    exact = simulate(loop.hybrid, x0, 10.0, params=params, settings=EXACT)
    tight = simulate(loop.hybrid, x0, 10.0, params=params,
                     settings=SimulationSettings(flow_solver="integrate", rtol=1e-14, atol=1e-16))
    assert exact.n_jumps == tight.n_jumps >= 30
    assert np.max(np.abs(exact.sample_t - tight.sample_t)) <= 1e-10


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_two_samplers_with_relative_triggers_agree_in_both_jump_orders(order):
    loop = linear_hai_loop()
    system = loop.hybrid.with_jump_order(order)
    exact, integrated = _both(system, linear_hai_initial_state(loop, "cold_start"), 15.0)
    assert exact.n_jumps >= 30 and set(exact.sample_component) == {0, 1}
    _assert_arcs_agree(exact, integrated)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_simultaneous_periodic_samplers_jump_in_the_given_order(order):
    loop = linear_hai_loop(LinearHAIConfig(trigger="periodic"))
    system = loop.hybrid.with_jump_order(order)
    params = {"h_status": 0.25, "h_intervention": 0.25}
    exact, integrated = _both(system, linear_hai_initial_state(loop, "overtrust"), 6.0, params=params)
    assert exact.n_jumps >= 40
    # both samplers due at once: two jumps at the same t, in jump_order
    np.testing.assert_array_equal(exact.sample_component[:2], order)
    assert exact.sample_t[0] == exact.sample_t[1]
    _assert_arcs_agree(exact, integrated)


def test_a_batch_on_the_exact_path_gives_each_member_its_own_arc():
    """The validation of linear certificates: classical loop, periodic and random periods."""
    system = classical_etc_loop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], tau=0.05)
    sim = Simulator(system, SimulationSettings(max_step=0.05 / 20))
    assert sim.flow_solver == "exact"               # "auto" on a qualifying system
    rng = np.random.default_rng(3)
    x0s = [np.r_[x, x, 0.0] for x in rng.normal(size=(6, 2))]
    params = [{"tau": 0.05 * rng.uniform(0.25, 1.0), "sigma": 0.0} for _ in x0s]
    batch = sim.run_batch(x0s, 2.0, params=params)
    for x0, p, member in zip(x0s, params, batch):
        alone = sim.run(x0, 2.0, params=p)
        assert member.flow_solver == alone.flow_solver == "exact"
        assert member.termination is alone.termination
        np.testing.assert_array_equal(member.sample_component, alone.sample_component)
        assert member.n_jumps >= 40
        assert np.max(np.abs(member.sample_t - alone.sample_t)) <= BATCH_TOL
        assert member.x.shape == alone.x.shape and np.max(np.abs(member.x - alone.x)) <= BATCH_TOL


# ------------------------------------------------------------------ the paper's example
@pytest.fixture(scope="module")
def paper_system():
    return search_and_rescue().hybrid


def test_the_paper_example_qualifies_with_its_centre_as_an_exosystem(paper_system):
    """The moving centre A [sin(w1 t), sin(w2 t)] gives two sinusoid pairs; M has 47 + 4 + 1 rows."""
    affine, reason = affine_flow(paper_system)
    assert reason == "" and (affine.n_x, affine.n_z, affine.dimension) == (47, 4, 52)
    omega, phi = affine.forcing(paper_system.param_values)
    names = paper_system.param_names
    expected = [paper_system.param_values[names.index(n)] for n in ("omega_1", "omega_2")]
    np.testing.assert_array_equal(np.sort(omega), np.sort(expected))
    np.testing.assert_array_equal(phi, [0.0, 0.0])
    assert affine.dimension > EXACT_AUTO_MAX_DIMENSION           # "auto" integrates it (batches, see the limit)
    assert Simulator(paper_system).flow_solver == "integrated"
    assert Simulator(paper_system, EXACT).flow_solver == "exact"


#: The paper's missions against CVODES at this tolerance (tighter than its default, so that
#: the comparison measures the integrator's error, not the exact path's).
PAPER_RTOL = 1e-13


def _shifted_states_agree(system, params, a, b):
    """States at the jumps of ``a`` against those of ``b`` moved by their own rate to ``a``'s jump times.

    Some of the example's samples are ill-conditioned (a 1e-15 relative change of the flow moves the
    jump time of M^A's sample 36 at tau = 1 by 1e-10 s); at the jump times both arcs lie on the same
    trajectory, so the state there agrees once the time shift is carried by the flow, ``x + f dt``.
    """
    p = system.param_values.copy()
    for name, value in params.items():
        p[system.param_names.index(name)] = value
    dt = a.sample_t - b.sample_t
    worst = 0.0
    for xa, xb in ((a.sample_x_before, b.sample_x_before), (a.sample_x_after, b.sample_x_after)):
        rate = np.array([np.asarray(system.flow(t, x, p)).ravel() for t, x in zip(b.sample_t, xb)])
        moved = xb + rate * dt[:, None]
        worst = max(worst, float(np.max(np.abs(xa - moved) / np.maximum(np.abs(moved), 1.0))))
    return worst


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
@pytest.mark.parametrize("mission, tau", [("A", 1.0), ("A", 0.1), ("B", 1.0), ("B", 0.1), ("C", 1.0)])
def test_the_paper_missions_agree_with_the_integrator(paper_system, order, mission, tau):
    """Each mission, both jump orders: the same samples, jump times within TIME_TOL (1e-9 s) and the states
    at the jumps within STATE_TOL (1e-9 relative) once the jump-time shift is carried by the flow.

    Unshifted, the states differ by up to 2.6e-9 at two ill-conditioned samples (M^A at tau = 1, sample
    36: jump times 2.3e-10 s apart, the agent moving at 5.8 km/s; M^C at tau = 0.1, its last sample, a
    grazing crossing whose jump time differs by 0.9e-9 to 1.3e-9 s at every CVODES rtol from 1e-12 to
    1e-15 and between two roundings of the propagators); every other sample agrees within 4e-11 s.  So
    M^C at tau = 0.1 is not in this test: its jump time there is set by the crossing's conditioning.
    """
    from hai_analysis.library import mission_initial_state

    system = paper_system.with_jump_order(order)
    x0 = mission_initial_state(search_and_rescue(), mission)
    params = {"tau_p": tau, "tau_c": tau}
    exact = simulate(system, x0, 40.0, params=params, settings=EXACT)
    integrated = simulate(system, x0, 40.0, params=params,
                          settings=SimulationSettings(flow_solver="integrate", rtol=PAPER_RTOL, atol=PAPER_RTOL))
    assert exact.n_jumps >= 38
    assert exact.flow_solver == "exact" and integrated.flow_solver == "integrated"
    assert exact.termination is integrated.termination is TerminationCause.END_OF_HORIZON
    np.testing.assert_array_equal(exact.sample_component, integrated.sample_component)
    assert np.max(np.abs(exact.sample_t - integrated.sample_t)) <= TIME_TOL
    assert _shifted_states_agree(system, params, exact, integrated) <= STATE_TOL


def test_a_forced_oscillator_is_the_closed_form():
    """q'' = -w^2 q + a sin(v t + phi) (v != w): the exact flow against the closed form, CLOSED_FORM_TOL."""
    w, v, a, phi = 2.0, 3.0, 0.7, 0.4
    system = _system(lambda t, x, p: ca.vertcat(x[1], -p[0] ** 2 * x[0] + a * ca.sin(v * t + phi)))
    affine, reason = affine_flow(system)
    assert reason == "" and affine.n_z == 2
    grid = np.arange(1, 51) / 50
    flow = ExactFlow(affine, grid)
    t0, x0, h = 1.3, np.array([0.3, -0.7]), 2.9
    # particular solution q_p = c sin(v t + phi), c = a / (w^2 - v^2); homogeneous part matches x0 at t0
    c = a / (w ** 2 - v ** 2)
    qp = lambda t: c * np.sin(v * t + phi)            # noqa: E731
    vp = lambda t: c * v * np.cos(v * t + phi)        # noqa: E731
    d0, e0 = x0[0] - qp(t0), x0[1] - vp(t0)
    s = h * grid
    q = d0 * np.cos(w * s) + e0 / w * np.sin(w * s) + qp(t0 + s)
    dq = -d0 * w * np.sin(w * s) + e0 * np.cos(w * s) + vp(t0 + s)
    xs = flow.chunk(t0, h, x0, np.array([w]))
    assert np.max(np.abs(xs - np.c_[q, dq])) <= CLOSED_FORM_TOL * np.max(np.abs(xs))
    assert np.max(np.abs(flow.point(t0, s[17], x0, np.array([w])) - [q[17], dq[17]])) <= CLOSED_FORM_TOL
    back = flow.point(t0 + h, -h, xs[-1], np.array([w]))      # backwards in time
    assert np.max(np.abs(back - x0)) <= CLOSED_FORM_TOL * 10


def test_point_flows_by_taylor_steps_match_the_exponential():
    """From a chunk's start (nearest grid state + a Taylor step), short steps (Taylor from x) and long ones
    (the exponential): each within 1e-13 relative of scipy's expm of the augmented matrix."""
    from hai_analysis.simulate import _exact

    w, v, a = 2.0, 3.0, 0.7
    system = _system(lambda t, x, p: ca.vertcat(x[1] + 0.3, -p[0] ** 2 * x[0] - 0.2 * x[1] + a * ca.sin(v * t)))
    affine, _ = affine_flow(system)
    flow = ExactFlow(affine, np.arange(1, 101) / 100)
    p, t0, x0, h = np.array([w]), 0.7, np.array([0.4, -1.1]), 1.0
    M = affine.augmented(p)
    omega, phi = affine.forcing(p)

    def reference(t, s, x):
        y = np.r_[x, _exact.exosystem_state(t, omega, phi), 1.0]
        return (scipy.linalg.expm(s * M) @ y)[:2]

    flow.chunk(t0, h, x0, p)
    calls = {"taylor": 0}
    taylor = flow._taylor

    def counted(*args):
        calls["taylor"] += 1
        return taylor(*args)

    flow._taylor = counted
    rng = np.random.default_rng(2)
    for s in np.r_[rng.uniform(0, h, 20), h, 1e-9]:              # inside the chunk, from its start
        got = flow.point(t0, s, x0, p)
        assert np.max(np.abs(got - reference(t0, s, x0))) <= 1e-13 * max(1.0, np.max(np.abs(got)))
    assert calls["taylor"] == 22
    for s in (1e-3, -2e-3):                                           # short steps from anywhere
        got = flow.point(3.1, s, x0, p)
        assert np.max(np.abs(got - reference(3.1, s, x0))) <= 1e-13 * max(1.0, np.max(np.abs(got)))
    assert calls["taylor"] == 24
    got = flow.point(3.1, 2.5, x0, p)                                  # long: the exponential
    assert calls["taylor"] == 24
    assert np.max(np.abs(got - reference(3.1, 2.5, x0))) <= 1e-13 * max(1.0, np.max(np.abs(got)))


def test_shared_sinusoids_are_one_pair():
    """sin(p t) in two rows and its derivative p cos(p t) share one pair; sin(2 t) is another."""
    rate = lambda t, x, p: ca.vertcat(x[1] + ca.sin(p[0] * t), -x[0] + p[0] * ca.cos(p[0] * t)  # noqa: E731
                                      + ca.sin(p[0] * t) + ca.cos(2 * t))
    affine, reason = affine_flow(_system(rate))
    assert reason == "" and affine.n_z == 4
    omega, phi = affine.forcing(np.array([2.5]))
    np.testing.assert_array_equal(np.sort(omega), [2.0, 2.5])
    np.testing.assert_array_equal(phi, [0.0, 0.0])


# ------------------------------------------------------------------ qualification
_T, _X, _P = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 1)


def _system(rate, kind=ca.SX) -> HybridSystem:
    if kind is ca.MX:
        t, x, p = ca.MX.sym("t"), ca.MX.sym("x", 2), ca.MX.sym("p", 1)
        fun = ca.Function("f", [t, x, p], [rate(t, x, p)])
    else:
        fun = ca.Function("f", [_T, _X, _P], [rate(_T, _X, _P)])
    return HybridSystem("probe", ("q", "v"), fun, param_names=("k",), param_values=np.array([2.0]))


@pytest.mark.parametrize("name, rate", [
    ("oscillator", lambda t, x, p: ca.vertcat(x[1], -x[0] - 0.1 * x[1])),
    ("constant forcing", lambda t, x, p: ca.vertcat(x[1] + 3.0, -x[0])),
    ("timer", lambda t, x, p: ca.vertcat(1, 0)),
    ("parameter-dependent A(p), b(p)", lambda t, x, p: ca.vertcat(p[0] * x[1], -p[0] ** 2 * x[0] + ca.sin(p[0]))),
    ("if_else on a parameter", lambda t, x, p: ca.vertcat(ca.if_else(p[0] > 0, x[1], 2 * x[1]), -x[0])),
    ("sinusoidal forcing", lambda t, x, p: ca.vertcat(x[1], -x[0] + ca.sin(t))),
    ("sinusoids with a phase and parameter frequency",
     lambda t, x, p: ca.vertcat(x[1] + 2 * ca.cos(p[0] * t + 1), -x[0] + ca.sin(3 * p[0] * t - p[0]))),
    ("MX without calls", None),
])
def test_affine_time_invariant_flows_qualify(name, rate):
    system = _system(lambda t, x, p: ca.vertcat(x[1], -p[0] * x[0]), ca.MX) if rate is None else _system(rate)
    affine, reason = affine_flow(system)
    assert affine is not None and reason == "", name


@pytest.mark.parametrize("rate, why", [
    (lambda t, x, p: ca.vertcat(x[1], x[0] ** 2), "rate of v is nonlinear"),
    (lambda t, x, p: ca.vertcat(x[1], ca.sin(x[0])), "rate of v is nonlinear"),
    (lambda t, x, p: ca.vertcat(x[1], -x[0] + t), "depends on time t other than through sinusoids"),
    (lambda t, x, p: ca.vertcat(x[1], -x[0] + ca.sin(t * t)), "depends on time t other than through sinusoids"),
    (lambda t, x, p: ca.vertcat(x[1], -x[0] + ca.exp(-t)), "depends on time t other than through sinusoids"),
    (lambda t, x, p: ca.vertcat(t * x[1], -x[0]), "depends on time"),
    (lambda t, x, p: ca.vertcat(ca.sin(t) * x[1], -x[0]), "through its state matrix"),
    (lambda t, x, p: ca.vertcat(x[1], -x[0] + ca.sin(t) * ca.cos(2 * t)), "products of sinusoids"),
    (lambda t, x, p: ca.vertcat(x[1], ca.sin(t + x[0])), "rate of v is nonlinear"),
    (lambda t, x, p: ca.vertcat(ca.fabs(x[1]), -x[0]), "rate of q is nonlinear"),
    (lambda t, x, p: ca.vertcat(ca.floor(x[1]), -x[0]), "piecewise-constant operation 'floor'"),
    (lambda t, x, p: ca.vertcat(ca.if_else(x[0] > 0, 1, -1), 0), "piecewise-constant operation"),
    (lambda t, x, p: ca.vertcat(ca.sign(x[0]), 0), "piecewise-constant operation 'sign'"),
    (lambda t, x, p: ca.vertcat(ca.if_else(t > 1, 1, 0), 0), "piecewise-constant operation"),
])
def test_other_flows_do_not_qualify_and_say_why(rate, why):
    affine, reason = affine_flow(_system(rate))
    assert affine is None and why in reason
    with pytest.raises(ParameterError, match="flow of 'probe'"):
        Simulator(_system(rate), EXACT)


def test_the_forced_affine_matrix_is_the_flow_and_the_exosystem():
    """x' = [k v + 3 sin(k t), -q]: M = [[A, B, b], [0, W, 0], [0, 0, 0]], entries exact."""
    affine, _ = affine_flow(_system(lambda t, x, p: ca.vertcat(p[0] * x[1] + 3 * ca.sin(p[0] * t), -x[0])))
    np.testing.assert_array_equal(affine.augmented(np.array([2.0])), [
        [0, 2, 3, 0, 0], [-1, 0, 0, 0, 0], [0, 0, 0, 2, 0], [0, 0, -2, 0, 0], [0, 0, 0, 0, 0]])


def test_auto_integrates_above_the_dimension_limit():
    """40 agents: M has 112 rows > EXACT_AUTO_MAX_DIMENSION, so "auto" integrates; "exact" still may."""
    from hai_analysis.library import SearchRescueConfig

    system = search_and_rescue(SearchRescueConfig(n_agents=40)).hybrid
    assert affine_flow(system)[0].dimension > EXACT_AUTO_MAX_DIMENSION
    assert Simulator(system).flow_solver == "integrated"
    assert Simulator(system, EXACT).flow_solver == "exact"


def test_the_affine_matrix_is_the_flow():
    """M(p) = [[A, b], [0, 0]] for x' = [k v + 1, -k^2 q]: entries exact (no tolerance)."""
    affine, _ = affine_flow(_system(lambda t, x, p: ca.vertcat(p[0] * x[1] + 1, -p[0] ** 2 * x[0])))
    np.testing.assert_array_equal(affine.augmented(np.array([3.0])), [[0, 3, 1], [-9, 0, 0], [0, 0, 0]])


# ------------------------------------------------------------------ numerics of the exact flow
def test_expm_matches_scipy():
    """Within 1e-12 relative to the largest entry, on stacks, defective (nilpotent) and large-norm matrices."""
    rng = np.random.default_rng(0)
    mats = [rng.normal(size=(n, n)) * s for n in (2, 6, 13) for s in (1e-3, 0.5, 5.0)]
    mats.append(np.triu(rng.normal(size=(6, 6)), 1))
    for m in mats:
        ref = scipy.linalg.expm(m)
        assert np.max(np.abs(expm(m) - ref)) <= 1e-12 * np.max(np.abs(ref))
    stack = np.stack([mats[1] * k for k in range(1, 4)])
    np.testing.assert_allclose(expm(stack), [expm(m) for m in stack], rtol=0, atol=1e-15)


def test_chunk_and_point_are_the_closed_form():
    """Harmonic oscillator with a constant force: x(t) in closed form, to CLOSED_FORM_TOL relative."""
    system = _system(lambda t, x, p: ca.vertcat(x[1], -p[0] ** 2 * x[0] + 1.0))
    affine, _ = affine_flow(system)
    grid = np.arange(1, 101) / 100
    flow = ExactFlow(affine, grid)
    w, x0, h = 2.0, np.array([0.3, -0.7]), 3.7
    t = h * grid
    q = (x0[0] - 1 / w ** 2) * np.cos(w * t) + x0[1] / w * np.sin(w * t) + 1 / w ** 2
    v = -(x0[0] - 1 / w ** 2) * w * np.sin(w * t) + x0[1] * np.cos(w * t)
    xs = flow.chunk(0.0, h, x0, np.array([w]))
    assert np.max(np.abs(xs - np.c_[q, v])) <= CLOSED_FORM_TOL * np.max(np.abs(xs))
    assert np.max(np.abs(flow.point(0.0, t[41], x0, np.array([w])) - [q[41], v[41]])) <= CLOSED_FORM_TOL
    back = flow.point(h, -h, xs[-1], np.array([w]))     # backwards in time
    assert np.max(np.abs(back - x0)) <= CLOSED_FORM_TOL * 10


def test_an_overflowing_exact_flow_ends_non_finite():
    """x' = 800 x from 1: e^800 overflows double within the 1 s span."""
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("p", 0)
    system = HybridSystem("blowup", ("x",), ca.Function("f", [t, x, p], [800 * x]))
    traj = simulate(system, [1.0], 1.0, settings=EXACT)
    assert traj.flow_solver == "exact" and traj.termination is TerminationCause.NON_FINITE_STATE


# ------------------------------------------------------------------ settings and metadata
def test_integrate_forces_the_integrator_on_a_qualifying_system():
    loop = tabuada_loop()
    assert Simulator(loop.hybrid, INTEGRATE).flow_solver == "integrated"
    assert Simulator(loop.hybrid).flow_solver == "exact"


def test_unknown_flow_solver_is_refused():
    with pytest.raises(ParameterError, match="flow_solver must be one of 'auto', 'integrate', 'exact'"):
        SimulationSettings(flow_solver="expm")


def test_flow_solver_is_saved_and_old_files_load_as_integrated(tmp_path):
    loop = tabuada_loop()
    traj = simulate(loop.hybrid, tabuada_initial_state(loop, "unit_x2"), 0.35)
    path = traj.save(tmp_path / "arc.npz")
    loaded = HybridTrajectory.load(path)
    assert loaded.flow_solver == "exact"
    np.testing.assert_array_equal(loaded.x, traj.x)               # bit for bit
    with np.load(path) as data:                      # a file written before the field existed
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays.pop("metadata")))
    meta.pop("flow_solver")
    np.savez(tmp_path / "old.npz", metadata=np.array(json.dumps(meta)), **arrays)
    assert HybridTrajectory.load(tmp_path / "old.npz").flow_solver == "integrated"
    with pytest.raises(ParameterError, match="flow_solver must be one of"):
        HybridTrajectory(t=[0.0], j=[0], x=[[0.0]], y=[], state_names=("x",), flow_solver="magic")


def test_an_embedded_call_does_not_qualify():
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("p", 0)
    inner = ca.Function("inner", [x], [2 * x], {"never_inline": True})
    system = HybridSystem("called", ("x",), ca.Function("f", [t, x, p], [inner(x)]))
    affine, reason = affine_flow(system)
    assert affine is None and "embeds Function calls" in reason
    assert simulate(system, [1.0], 0.5).flow_solver == "integrated"
