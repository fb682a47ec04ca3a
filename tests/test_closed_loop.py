"""Closed-loop assembly: flow, jump maps, sets, successive jumps, dwell time."""

import numpy as np
import pytest

from hai_analysis import ModelDimensionError
from hai_analysis.simulate import simulate
from hai_analysis.loop import check_dwell_time

from conftest import build_toy_loop


def vec(x):
    return np.asarray(x, dtype=float).ravel()


def test_flow_matches_the_block_equations(toy_loop):
    """z = [X, S, P, T, R, eta_p, eta_c] for the ZOH toy loop; defaults a=2, b=1, k=0.5, g=1.5."""
    z = np.array([0.3, 0.1, 0.7, 0.2, 0.4, 0.05, 0.01])
    f = toy_loop.evaluate("flow", 0.0, z)
    X, S, P, T, R = z[:5]
    assert np.allclose(f, [-2 * X + R, 0.0, S - P, 0.5 * (P - T), 0.0, 1.0, 1.0], atol=1e-15)
    assert toy_loop.evaluate("e_m", 0.0, z) == pytest.approx(S - X)
    assert toy_loop.evaluate("e_u", 0.0, z) == pytest.approx(R - 1.5 * T)


def test_jump_maps_reset_own_block_only(toy_loop):
    z = np.array([0.3, 0.1, 0.7, 0.2, 0.4, 0.5, 0.6])
    g1, g2 = toy_loop.evaluate("G1", 0.0, z), toy_loop.evaluate("G2", 0.0, z)
    assert np.allclose(g1, [0.3, 0.3, 0.7, 0.2, 0.4, 0.0, 0.6])   # S <- Ya = X, eta_p <- 0
    assert np.allclose(g2, [0.3, 0.1, 0.7, 0.2, 0.3, 0.5, 0.0])   # R <- Yc = 1.5 T, eta_c <- 0


def test_jump_and_flow_sets_are_time_regularised(toy_loop):
    p = toy_loop.param_values()
    guard = toy_loop.hybrid.jumps[0].guard
    big_error = np.array([0.1, 1.0, 0, 0, 0, 0.05, 0])   # V = 0.01 <= W = 8.1 but eta < tau
    assert float(guard(0, big_error, p)) < 0
    big_error[5] = 0.1                                     # eta = tau: in D (closed set)
    assert float(guard(0, big_error, p)) >= 0
    small_error = np.array([1.0, 1.01, 0, 0, 0, 5.0, 0])  # V = 1 > W = 0.001: not in D however long
    assert float(guard(0, small_error, p)) < 0
    assert np.all(vec(toy_loop.hybrid.flow_margin(0, small_error, p)) >= 0)


def test_initial_state_has_zero_errors(toy_loop):
    z0 = toy_loop.initial_state([1.0], [0.2], [0.3])
    assert toy_loop.evaluate("e_m", 0, z0) == pytest.approx(0.0)
    assert toy_loop.evaluate("e_u", 0, z0) == pytest.approx(0.0)
    with pytest.raises(ModelDimensionError, match="initial X has 2 entries"):
        toy_loop.initial_state([1.0, 2.0], [0.2], [0.3])


def test_both_samplers_due_give_two_successive_jumps():
    """With tau_p = tau_c and large errors both samplers are due at t = tau: two jumps at one t."""
    loop = build_toy_loop()
    z0 = loop.initial_state([1.0], [0.0], [0.0], S0=[0.0], R0=[1.0])  # e_m = -1, e_u = 1: both due at tau
    params = {"tau_p": 0.2, "tau_c": 0.2}
    for order, first in ((None, "plant"), ((1, 0), "commander")):
        system = loop.hybrid if order is None else loop.hybrid.with_jump_order(order)
        tr = simulate(system, z0, (0.0, 0.25), params=params)
        names = [tr.component_names[k] for k in tr.sample_component]
        assert tr.sample_t[0] == pytest.approx(0.2, abs=1e-9) and tr.sample_t[1] == pytest.approx(0.2, abs=1e-9)
        assert tr.sample_j[1] == tr.sample_j[0] + 1
        assert names[0] == first and set(names[:2]) == {"plant", "commander"}


@pytest.mark.parametrize("tau", [0.1, 1.0])
def test_paper_loop_dwell_time_and_timers(paper_loop, tau):
    """Timers are never below tau at a jump and j <= t / tau_a + 1 on every pair (docs/certify.md)."""
    from hai_analysis.library import mission_initial_state

    z0 = mission_initial_state(paper_loop, "C")
    tr = simulate(paper_loop.hybrid, z0, (0.0, 40.0), params={"tau_p": tau, "tau_c": tau})
    chk = check_dwell_time(tr, tau, tau)
    assert chk.holds, chk
    assert chk.initial_margin >= 0 and chk.worst_margin >= -1e-9
    assert chk.min_timer_at_jump["plant"] >= tau - 1e-9
    assert chk.min_timer_at_jump["commander"] >= tau - 1e-9
    assert tr.sample_count("plant") > 0 and tr.sample_count("commander") > 0


def test_dwell_check_detects_violation(toy_loop):
    """A check claiming a larger tau than the run used must fail with a witness."""
    z0 = toy_loop.initial_state([1.0], [0.0], [0.0])
    tr = simulate(toy_loop.hybrid, z0, (0.0, 2.0), params={"tau_p": 0.05, "tau_c": 0.05})
    chk = check_dwell_time(tr, 1.0, 1.0)
    assert not chk.holds and chk.min_timer_at_jump["plant"] < 1.0


def test_paper_pairwise_bound_fails_for_simultaneous_jumps():
    """Two jumps at one instant break the paper's j - i <= (t-s)/tau_a + 1, not the corrected + 2."""
    loop = build_toy_loop()
    z0 = loop.initial_state([1.0], [0.0], [0.0], S0=[0.0], R0=[1.0])
    tr = simulate(loop.hybrid, z0, (0.0, 0.25), params={"tau_p": 0.2, "tau_c": 0.2})
    chk = check_dwell_time(tr, 0.2, 0.2)
    assert chk.holds
    assert chk.paper_pairwise_margin == pytest.approx(-1.0, abs=1e-6)
