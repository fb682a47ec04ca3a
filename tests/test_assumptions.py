"""Assumption checker: evidence and witnesses, basic conditions vs literal convexity."""

import casadi as ca
import numpy as np

from hai_analysis.blocks import SystemDynamics
from hai_analysis.library import mission_initial_state
from hai_analysis.loop import CheckStatus, assemble, check_assumptions

from conftest import build_toy_loop


def _find(report, assumption, condition):
    (row,) = [r for r in report.results if r.assumption == assumption and r.condition == condition]
    return row


def test_paper_example_h_a_not_differentiable_where_agents_coincide(paper_loop):
    """sigma(|X_j - X_i|) has a kink at coincident agents (sigma'(0) != 0): every mission starts there."""
    pts = np.array([mission_initial_state(paper_loop, m) for m in "ABC"])
    rep = check_assumptions(paper_loop, pts)
    row = _find(rep, 2, "h_a continuously differentiable")
    assert row.status is CheckStatus.FAILS
    X = np.asarray(row.witness["X"]).reshape(-1, 2)
    assert np.min([np.linalg.norm(X[i] - X[j]) for i in range(len(X)) for j in range(i)]) == 0.0
    assert "sqrt" in row.evidence
    assert not rep.holds


def test_paper_example_literal_convexity_fails_with_witness(paper_loop):
    rep = check_assumptions(paper_loop, np.array([mission_initial_state(paper_loop, "B")]))
    row = _find(rep, 2, "h_a jointly convex")
    assert row.reading == "literal convexity" and row.status is CheckStatus.FAILS
    assert {"a", "b", "component"} <= set(row.witness)
    # the affine maps of the example pass the literal test
    assert _find(rep, 4, "f_p jointly convex").status is CheckStatus.HOLDS
    assert _find(rep, 0, "F (closed-loop flow) continuous").status is CheckStatus.HOLDS


def test_every_assumption_is_reported(paper_loop):
    rep = check_assumptions(paper_loop)
    assert {r.assumption for r in rep.results} == {0, 1, 2, 3, 4, 5, 6, 7}
    assert all(r.evidence for r in rep.results)
    assert "A7" in str(rep) and len(rep.to_pandas()) == len(rep.results)


def test_toy_loop_holds():
    rep = check_assumptions(build_toy_loop(), np.ones((1, 7)))
    assert rep.holds, str(rep)


def test_discontinuous_operations_are_flagged():
    """A relay controller (sign) and a quantised output (floor) break continuity."""
    loop = build_toy_loop()
    X, R = ca.SX.sym("X"), ca.SX.sym("R")
    relay = SystemDynamics.define(X, R, ca.sign(R - X), ca.floor(X), params=None,
                                  state_names=["X"], output_names=["Ya"])
    bad = assemble("relay", commander=loop.commander, dynamics=relay, status=loop.status,
                   performance=loop.performance, trust=loop.trust, plant_trigger=loop.plant_trigger,
                   commander_trigger=loop.commander_trigger, params=loop.params)
    rep = check_assumptions(bad)
    f_a = _find(rep, 2, "f_a continuous")
    assert f_a.status is CheckStatus.FAILS and "sign" in f_a.evidence
    assert "floor" in _find(rep, 2, "h_a continuous").evidence
    assert _find(rep, 0, "F (closed-loop flow) continuous").status is CheckStatus.FAILS
