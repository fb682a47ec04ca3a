"""Offset/error coordinates: change of variables, chain-rule flow, jumps, operating points."""

import casadi as ca
import numpy as np
import pytest

from hai_analysis import ModelDefinitionError
from hai_analysis.library import mission_initial_state
from hai_analysis.loop import OperatingPoint, find_operating_point, offset_coordinates

CHAIN_RULE_TOL = 1e-10


def vec(x):
    return np.asarray(x, dtype=float).ravel()


def _chain_rule_gap(loop, oc, z, t):
    """max |flow_q(to_q(z)) - d/dt to_q(z(t))| with the derivative taken by CasADi AD of to_q."""
    p = loop.param_values()
    ts, zs = ca.SX.sym("t"), ca.SX.sym("z", loop.n_z)
    q_expr = oc.to_q(ts, zs, p)
    dq = ca.Function("dq", [ts, zs], [ca.jtimes(q_expr, zs, loop.functions["flow"](ts, zs, p)) + ca.jacobian(q_expr, ts)])
    q = oc.to_q(t, z, p)
    return float(np.max(np.abs(vec(dq(t, z)) - vec(oc.flow(t, q, p)))))


def test_paper_loop_chain_rule_and_round_trip(paper_loop):
    rng = np.random.default_rng(3)
    op = OperatingPoint(np.zeros(20), np.zeros(11), [0.9], [0.9], [1.35], label="test point")
    oc = offset_coordinates(paper_loop, op)
    p = paper_loop.param_values()
    for _ in range(5):
        z = mission_initial_state(paper_loop, "B") + 0.5 * rng.normal(size=paper_loop.n_z)
        t = float(rng.uniform(0, 40))
        assert np.allclose(vec(oc.from_q(t, oc.to_q(t, z, p), p)), z, atol=1e-12)
        assert _chain_rule_gap(paper_loop, oc, z, t) < CHAIN_RULE_TOL


def test_foh_loop_with_moving_manifold(toy_loop_foh):
    """FOH commander interface and a time-varying manifold X*(t): the chain rule includes dX*/dt."""
    loop = toy_loop_foh
    t_sym, p_sym = ca.SX.sym("t"), ca.SX.sym("p", len(loop.params))
    manifold = ca.Function("Xstar", [t_sym, p_sym], [0.3 * ca.sin(t_sym)])
    oc = offset_coordinates(loop, OperatingPoint(manifold, [0.0], [0.0], [0.0], [0.0], label="moving"))
    rng = np.random.default_rng(5)
    for _ in range(5):
        z = rng.normal(size=loop.n_z)
        assert _chain_rule_gap(loop, oc, z, float(rng.uniform(0, 5))) < CHAIN_RULE_TOL


def test_jumps_in_q_reset_error_and_timer(paper_loop):
    op = OperatingPoint(np.zeros(20), np.zeros(11), [0.9], [0.9], [1.35])
    oc = offset_coordinates(paper_loop, op)
    p = paper_loop.param_values()
    z = mission_initial_state(paper_loop, "A") + 0.2
    q = vec(oc.to_q(1.0, z, p))
    q1, q2 = vec(oc.G1(1.0, q, p)), vec(oc.G2(1.0, q, p))
    s = oc.slices
    assert np.allclose(q1[s["e_m"]], 0) and q1[s["eta_p"]][0] == 0
    assert np.allclose(q1[oc.commander_slice], q[oc.commander_slice])      # G1 leaves q_c alone
    assert np.allclose(q2[s["e_u"]], 0) and q2[s["eta_c"]][0] == 0
    assert np.allclose(q2[oc.plant_slice], q[oc.plant_slice])              # G2 leaves q_p alone


def test_find_operating_point(toy_loop):
    op = find_operating_point(toy_loop, toy_loop.initial_state([0.7], [0.4], [0.2]))
    assert np.allclose(np.concatenate([op.X, op.S, op.P, op.T, op.R]), 0, atol=1e-10)


def test_no_operating_point_for_a_moving_reference(paper_loop):
    with pytest.raises(ModelDefinitionError, match="X\\*\\(t\\)"):
        find_operating_point(paper_loop, mission_initial_state(paper_loop, "B"))
