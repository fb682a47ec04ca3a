"""Canonical hybrid systems with known answers for ``hai_analysis.simulate``.

Every test states its tolerance; tolerances follow from the default
``SimulationSettings`` (CVODES Adams, rtol 1e-12, atol 1e-14, event_tol 1e-12).
"""

from __future__ import annotations

import gc

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from hai_analysis._errors import ParameterError, SimulationError
from hai_analysis.simulate import (
    HybridSystem,
    JumpComponent,
    SimulationSettings,
    Simulator,
    TerminationCause,
    simulate,
)
from hai_analysis.simulate import _compiled

GRAVITY = 9.81
#: Jump times and sampled states must match the closed-form answers to this.
EXACT_TOL = 1e-8
#: The fixed-step RK4 fallback (h = max_step / rk_substeps = 2.5e-3) on the
#: ZOH loop (measured 1.2e-13; RK4 local error ~ h^5 ||A||^5 / 120).
RK_TOL = 1e-10


def _sym(n_x: int, n_p: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    return ca.SX.sym("t"), ca.SX.sym("x", n_x), ca.SX.sym("p", n_p)


def _fun(name: str, args: tuple[ca.SX, ...], expr: ca.SX) -> ca.Function:
    return ca.Function(name, list(args), [expr])


# --------------------------------------------------------------------------- models
def bouncing_ball(restitution: float = 0.8) -> HybridSystem:
    """h' = v, v' = -g on C = {h >= 0}; D = {h <= 0, v <= 0}, v+ = -e v."""
    t, x, p = _sym(2, 1)
    args = (t, x, p)
    return HybridSystem(
        "ball",
        ("h", "v"),
        _fun("f", args, ca.vertcat(x[1], -GRAVITY)),
        (JumpComponent("bounce", _fun("d", args, ca.fmin(-x[0], -x[1])), _fun("g", args, ca.vertcat(x[0], -p[0] * x[1]))),),
        param_names=("e",),
        param_values=np.array([restitution]),
        outputs=_fun("y", args, x[0] + 0.5 * x[1] ** 2 / GRAVITY),
        output_names=("apex",),
    )


def ball_jump_times(h0: float, e: float, n: int) -> np.ndarray:
    """Impact times of a ball dropped from rest at height h0."""
    t1 = np.sqrt(2 * h0 / GRAVITY)
    flights = 2 * t1 * e ** np.arange(1, n)
    return t1 + np.concatenate([[0.0], np.cumsum(flights)])


THERMO = {"a": 0.5, "ambient": 10.0, "gain": 10.0, "low": 18.0, "high": 22.0}


def thermostat() -> HybridSystem:
    """T' = -a (T - ambient) + gain q, hysteresis switching of q in [low, high]."""
    t, x, p = _sym(2, 5)
    args = (t, x, p)
    a, amb, gain, low, high = (p[i] for i in range(5))
    temp, q = x[0], x[1]
    margin = q * (high - temp) + (1 - q) * (temp - low)
    off = JumpComponent("off", _fun("d_off", args, ca.fmin(temp - high, q - 0.5)), _fun("g_off", args, ca.vertcat(temp, 0)))
    on = JumpComponent("on", _fun("d_on", args, ca.fmin(low - temp, 0.5 - q)), _fun("g_on", args, ca.vertcat(temp, 1)))
    return HybridSystem(
        "thermostat",
        ("T", "q"),
        _fun("f", args, ca.vertcat(-a * (temp - amb) + gain * q, 0)),
        (off, on),
        flow_margin=_fun("c", args, margin),
        param_names=tuple(THERMO),
        param_values=np.array(list(THERMO.values())),
    )


def thermostat_switch_times(n: int) -> np.ndarray:
    """Switching times from T = low with the heater on (closed form)."""
    a, amb, gain, low, high = THERMO.values()
    hot = amb + gain / a
    t_on = np.log((hot - low) / (hot - high)) / a
    t_off = np.log((high - amb) / (low - amb)) / a
    return np.cumsum([t_on if k % 2 == 0 else t_off for k in range(n)])


A_OPEN = np.array([[0.0, 1.0], [1.0, 0.0]])  # eigenvalues +-1: unstable open loop
B_IN = np.array([[0.0], [1.0]])
K_FB = np.array([[3.0, 3.0]])  # A - B K has eigenvalues -1, -2
PERIOD = 0.1


def zoh_loop(period: float = PERIOD) -> HybridSystem:
    """x' = A x + B u, u' = 0, tau' = 1; D = {tau >= T}: u+ = -K x, tau+ = 0."""
    t, x, p = _sym(4, 1)
    args = (t, x, p)
    xp, u, tau = x[0:2], x[2], x[3]
    flow = ca.vertcat(ca.mtimes(ca.DM(A_OPEN), xp) + ca.DM(B_IN) * u, 0, 1)
    sample = ca.vertcat(xp, -ca.mtimes(ca.DM(K_FB), xp), 0)
    return HybridSystem(
        "zoh",
        ("x1", "x2", "u", "tau"),
        _fun("f", args, flow),
        (JumpComponent("sampler", _fun("d", args, tau - p[0]), _fun("g", args, sample)),),
        flow_margin=_fun("c", args, p[0] - tau),
        param_names=("T",),
        param_values=np.array([period]),
    )


def zoh_exact(x0: np.ndarray, n: int, period: float = PERIOD) -> np.ndarray:
    """Plant states at the sampling instants k*T, k = 1..n, by exact discretisation."""
    n_x = A_OPEN.shape[0]
    big = np.zeros((n_x + 1, n_x + 1))
    big[:n_x, :n_x], big[:n_x, n_x:] = A_OPEN, B_IN
    phi = expm(big * period)
    ad, bd = phi[:n_x, :n_x], phi[:n_x, n_x:]
    xs, xk = [], np.array(x0, dtype=float)
    for _ in range(n):
        xk = ad @ xk + (bd @ (-K_FB @ xk)).ravel()
        xs.append(xk)
    return np.array(xs)


ZOH_X0 = np.array([1.0, -0.5])
ZOH_HORIZON = 3.05  # not a multiple of T: the last sample is not at the horizon


def zoh_initial() -> list[float]:
    return [*ZOH_X0, float(-(K_FB @ ZOH_X0)[0]), 0.0]


def twin_samplers(reset_other: bool = False) -> HybridSystem:
    """Two samplers with the same period (due at the same instants) and counters."""
    t, x, p = _sym(4, 1)
    args = (t, x, p)
    tau1, tau2, n1, n2 = (x[i] for i in range(4))
    g1 = ca.vertcat(0, 0 if reset_other else tau2, n1 + 1, n2)
    g2 = ca.vertcat(tau1, 0, n1, n2 + 1)
    return HybridSystem(
        "twins",
        ("tau1", "tau2", "n1", "n2"),
        _fun("f", args, ca.vertcat(1, 1, 0, 0)),
        (
            JumpComponent("first", _fun("d1", args, tau1 - p[0]), _fun("g1", args, g1)),
            JumpComponent("second", _fun("d2", args, tau2 - p[0]), _fun("g2", args, g2)),
        ),
        param_names=("T",),
        param_values=np.array([0.25]),
    )


def escape() -> HybridSystem:
    """x' = x^2: from x0 = 1 the solution 1/(1-t) escapes at t = 1."""
    t, x, p = _sym(1, 0)
    return HybridSystem("escape", ("x",), _fun("f", (t, x, p), x**2))


def fenced(limit: float = 1.0) -> HybridSystem:
    """x' = 1 on C = {x <= limit}; D = {x <= -5} is never reached from x0 >= 0."""
    t, x, p = _sym(1, 0)
    args = (t, x, p)
    never = JumpComponent("never", _fun("d", args, -5 - x), _fun("g", args, x))
    return HybridSystem("fenced", ("x",), _fun("f", args, ca.DM(1)), (never,), flow_margin=_fun("c", args, limit - x))


# ------------------------------------------------------------------------ accuracy
def test_bouncing_ball_jump_times_match_closed_form():
    traj = simulate(bouncing_ball(), [1.0, 0.0], (0.0, 3.5))
    assert traj.termination is TerminationCause.END_OF_HORIZON
    expected = ball_jump_times(1.0, 0.8, traj.n_jumps)
    assert traj.n_jumps == np.sum(expected <= 3.5) == 9
    np.testing.assert_allclose(traj.sample_t, expected, atol=EXACT_TOL, rtol=0)
    speed = GRAVITY * expected[0] * 0.8 ** np.arange(traj.n_jumps)
    np.testing.assert_allclose(traj.sample_x_before[:, 1], -speed, atol=EXACT_TOL)
    np.testing.assert_allclose(traj.sample_x_after[:, 1], 0.8 * speed, atol=EXACT_TOL)
    # the jump point is the right end of the bracket: inside D (h <= 0)
    assert np.all(traj.sample_x_before[:, 0] <= 0)
    assert np.all(traj.sample_x_before[:, 0] > -speed * 10 * SimulationSettings().event_tol - EXACT_TOL)
    # the apex output h + v^2/(2g) is constant on each flow: e^(2k) h0
    apex = traj.output("apex")
    np.testing.assert_allclose(apex, 0.8 ** (2 * traj.j), atol=1e-8)


def test_thermostat_switching_times_match_closed_form():
    traj = simulate(thermostat(), [THERMO["low"], 1.0], (0.0, 20.0))
    assert traj.termination is TerminationCause.END_OF_HORIZON
    expected = thermostat_switch_times(traj.n_jumps)
    assert traj.n_jumps >= 6 and expected[-1] <= 20.0
    np.testing.assert_allclose(traj.sample_t, expected, atol=EXACT_TOL, rtol=0)
    names = np.array(traj.component_names)[traj.sample_component]
    assert list(names[:4]) == ["off", "on", "off", "on"]
    np.testing.assert_allclose(traj.sample_x_before[0::2, 0], THERMO["high"], atol=EXACT_TOL)
    np.testing.assert_allclose(traj.sample_x_before[1::2, 0], THERMO["low"], atol=EXACT_TOL)


@pytest.mark.parametrize(("integrator", "tol"), [("cvodes", EXACT_TOL), ("rk", RK_TOL)])
def test_zoh_loop_matches_exact_discretisation(integrator, tol):
    settings = SimulationSettings(integrator=integrator)
    traj = simulate(zoh_loop(), zoh_initial(), (0.0, ZOH_HORIZON), settings=settings)
    assert traj.termination is TerminationCause.END_OF_HORIZON
    n = traj.n_jumps
    assert n == int(ZOH_HORIZON / PERIOD)
    np.testing.assert_allclose(traj.sample_t, PERIOD * np.arange(1, n + 1), atol=1e-9)
    exact = zoh_exact(ZOH_X0, n)
    np.testing.assert_allclose(traj.sample_x_before[:, :2], exact, atol=tol, rtol=0)
    # the loop is stable under this sampling: the state has contracted
    assert np.linalg.norm(exact[-1]) < 0.1 * np.linalg.norm(ZOH_X0)
    # timers are never below T at a jump, and reset to 0
    assert np.all(traj.sample_x_before[:, 3] >= PERIOD)
    assert np.all(traj.sample_x_after[:, 3] == 0)
    assert traj.periodic_sample_count(PERIOD) == n


# ----------------------------------------------------------------- jump semantics
def test_simultaneous_jumps_follow_jump_order():
    sys_ = twin_samplers()
    traj = simulate(sys_, [0, 0, 0, 0], (0.0, 1.1))
    assert traj.n_jumps == 8
    np.testing.assert_array_equal(traj.sample_component, [0, 1] * 4)
    # the pair shares one instant and j steps by two there
    np.testing.assert_array_equal(traj.sample_t[0::2], traj.sample_t[1::2])
    np.testing.assert_array_equal(traj.sample_j, np.arange(8))
    at_first = traj.t == traj.sample_t[0]
    np.testing.assert_array_equal(traj.j[at_first], [0, 1, 2])
    reverse = simulate(sys_.with_jump_order((1, 0)), [0, 0, 0, 0], (0.0, 1.1))
    np.testing.assert_array_equal(reverse.sample_component, [1, 0] * 4)
    np.testing.assert_array_equal(reverse.x[-1], traj.x[-1])


def test_guards_are_reevaluated_after_each_jump():
    # "first" also resets tau2, so "second" is no longer due after it
    traj = simulate(twin_samplers(reset_other=True), [0, 0, 0, 0], (0.0, 1.1))
    np.testing.assert_array_equal(traj.sample_component, [0, 0, 0, 0])
    assert traj.state("n2")[-1] == 0


def test_event_at_initial_time_jumps_at_once():
    traj = simulate(bouncing_ball(), [0.0, -2.0], (0.0, 0.1))
    assert traj.sample_t[0] == 0.0 and traj.sample_count() == 1
    np.testing.assert_array_equal(traj.t[:2], [0.0, 0.0])
    np.testing.assert_array_equal(traj.j[:2], [0, 1])
    np.testing.assert_allclose(traj.x[1], [0.0, 1.6])
    due = simulate(zoh_loop(), [*ZOH_X0, 0.0, PERIOD], (0.0, 0.05))
    assert due.sample_t.tolist() == [0.0]


def test_zeno_ball_stops_at_max_jumps_before_zeno_time():
    e, max_jumps = 0.5, 60
    traj = simulate(bouncing_ball(), [1.0, 0.0], (0.0, 5.0), params={"e": e},
                    settings=SimulationSettings(max_jumps=max_jumps))  # fmt: skip
    assert traj.termination is TerminationCause.MAX_JUMPS
    assert traj.n_jumps == max_jumps and traj.j[-1] == max_jumps
    t1 = np.sqrt(2 / GRAVITY)
    zeno_time = t1 + 2 * t1 * e / (1 - e)
    # near the Zeno time the speeds are ~1e-17 and each impact time is only
    # known to ~atol / speed, so the accumulated time is checked to 1e-5
    assert traj.t[-1] == pytest.approx(zeno_time, abs=1e-5)
    assert "max_jumps" in traj.message


# ------------------------------------------------------------------ ending early
def test_finite_escape_time_is_reported_not_hidden():
    for integrator in ("cvodes", "rk"):
        traj = simulate(escape(), [1.0], (0.0, 2.0), settings=SimulationSettings(integrator=integrator))
        assert traj.termination in (TerminationCause.NON_FINITE_STATE, TerminationCause.STEP_FAILURE)
        assert not traj.success and traj.t[-1] <= 1.0 + 1e-12
        early = traj.t <= 0.9
        np.testing.assert_allclose(traj.x[early, 0], 1 / (1 - traj.t[early]), rtol=1e-6)


def test_leaving_the_flow_set_is_located():
    traj = simulate(fenced(1.0), [0.0], (0.0, 3.0))
    assert traj.termination is TerminationCause.LEFT_FLOW_SET
    assert traj.t[-1] == pytest.approx(1.0, abs=10 * SimulationSettings().event_tol)
    assert traj.x[-1, 0] >= 1.0  # the right end of the bracket: outside C
    outside = simulate(fenced(1.0), [2.0], (0.0, 3.0))
    assert outside.termination is TerminationCause.LEFT_FLOW_SET and outside.t.tolist() == [0.0]


def test_throw_raises_with_cause_and_fix():
    with pytest.raises(SimulationError, match="LEFT_FLOW_SET.*C ∪ D covers"):
        simulate(fenced(1.0), [0.0], (0.0, 3.0), throw=True)
    with pytest.raises(SimulationError, match="MAX_JUMPS"):
        simulate(bouncing_ball(), [1.0, 0.0], 5.0, settings=SimulationSettings(max_jumps=3), throw=True)
    assert simulate(fenced(1.0), [0.0], (0.0, 0.5), throw=True).success


# ----------------------------------------------------------------------- the API
def test_params_override_by_name_or_vector():
    sys_ = bouncing_ball()
    by_name = simulate(sys_, [1.0, 0.0], 1.2, params={"e": 0.5})  # Zeno time 1.355
    by_vector = simulate(sys_, [1.0, 0.0], 1.2, params=[0.5])
    np.testing.assert_array_equal(by_name.params, [0.5])
    np.testing.assert_array_equal(by_name.x, by_vector.x)
    np.testing.assert_allclose(by_name.sample_t, ball_jump_times(1.0, 0.5, by_name.n_jumps), atol=EXACT_TOL)
    with pytest.raises(ParameterError, match="not a parameter"):
        simulate(sys_, [1.0, 0.0], 1.0, params={"g": 1.0})
    with pytest.raises(ParameterError, match="params must have 1"):
        simulate(sys_, [1.0, 0.0], 1.0, params=[0.5, 1.0])
    with pytest.raises(ParameterError, match="x0 must be 2"):
        simulate(sys_, [1.0], 1.0)
    with pytest.raises(ParameterError, match="t_span"):
        simulate(sys_, [1.0, 0.0], (1.0, 0.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"rtol": -1.0}, "rtol must be a finite number > 0"),
        ({"rtol": 1e-20}, "below double-precision"),
        ({"max_step": 0.0}, "max_step"),
        ({"event_tol": 0.1}, "smaller than max_step"),
        ({"chunk_steps": 0}, "chunk_steps must be >= 1"),
        ({"max_jumps": 2.5}, "max_jumps must be an integer"),
    ],
)
def test_settings_are_validated(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SimulationSettings(**kwargs)


def test_compiled_once_per_system_and_dropped_with_it():
    sys_ = bouncing_ball()
    settings = SimulationSettings()
    first = Simulator(sys_, settings)
    assert Simulator(sys_, settings)._c is first._c
    simulate(sys_, [1.0, 0.0], 0.1)
    assert len(_compiled._CACHE[id(sys_)]) == 1
    key = id(sys_)
    del sys_, first
    gc.collect()
    assert key not in _compiled._CACHE


def test_chunk_size_does_not_change_the_answer():
    ref = simulate(thermostat(), [THERMO["low"], 1.0], (0.0, 10.0))
    small = simulate(thermostat(), [THERMO["low"], 1.0], (0.0, 10.0), settings=SimulationSettings(chunk_steps=7))
    np.testing.assert_allclose(small.sample_t, ref.sample_t, atol=EXACT_TOL)


def test_pure_flow_without_guards_or_margin():
    t, x, p = _sym(1, 0)
    decay = HybridSystem("decay", ("x",), _fun("f", (t, x, p), -x))
    traj = simulate(decay, [1.0], (0.5, 2.5))
    assert traj.t[0] == 0.5 and traj.t[-1] == 2.5 and traj.n_jumps == 0
    np.testing.assert_allclose(traj.x[:, 0], np.exp(-(traj.t - 0.5)), rtol=1e-9)


def test_rounding_sliver_between_c_and_d_still_jumps():
    # C = {x <= 1}, D = {x >= 1 + 1e-13}: a gap far below event_tol * |x'| = 1e-12
    t, x, p = _sym(1, 0)
    args = (t, x, p)
    reset = JumpComponent("reset", _fun("d", args, x - (1 + 1e-13)), _fun("g", args, ca.DM(0)))
    saw = HybridSystem("saw", ("x",), _fun("f", args, ca.DM(1)), (reset,), flow_margin=_fun("c", args, 1 - x))
    traj = simulate(saw, [0.0], (0.0, 3.5))
    assert traj.success and traj.n_jumps == 3
    np.testing.assert_allclose(traj.sample_t, [1.0, 2.0, 3.0], atol=1e-10)


def test_undefined_guard_is_reported():
    # the guard sqrt(1 - x) is nan for x > 1: reported, never read as "no event"
    t, x, p = _sym(1, 0)
    args = (t, x, p)
    odd = JumpComponent("odd", _fun("d", args, ca.sqrt(1 - x) - 2), _fun("g", args, x))
    sys_ = HybridSystem("odd", ("x",), _fun("f", args, ca.DM(1)), (odd,))
    traj = simulate(sys_, [0.0], (0.0, 3.0))
    assert traj.termination is TerminationCause.NON_FINITE_STATE
    assert "guard" in traj.message and 1.0 - SimulationSettings().max_step <= traj.t[-1] <= 1.0
