"""Status table, margins, and forced non-certification."""

import cvxpy as cp
import cvxpy.settings as cps
import numpy as np
import pytest

from hai_analysis._errors import ParameterError
from hai_analysis.certify import (CVXPY_STATUS_TABLE, CertificateStatus, LinearLoop, certify_brl, certify_linear,
                                  classic_loops, exact_periodic_limit)
from hai_analysis.certify.core._status import margin_of, solve_problem

ALL_CVXPY_STATUSES = [cps.OPTIMAL, cps.OPTIMAL_INACCURATE, cps.INFEASIBLE, cps.INFEASIBLE_INACCURATE,
                      cps.UNBOUNDED, cps.UNBOUNDED_INACCURATE, cps.INFEASIBLE_OR_UNBOUNDED, cps.USER_LIMIT,
                      cps.SOLVER_ERROR]


def test_table_covers_every_cvxpy_status_and_inaccurate_never_certifies():
    assert set(CVXPY_STATUS_TABLE) == set(ALL_CVXPY_STATUSES)
    certifying = [k for k, v in CVXPY_STATUS_TABLE.items() if v is CertificateStatus.CERTIFIED]
    assert certifying == [cps.OPTIMAL]


def test_infeasible_problem_maps_to_not_certified():
    x = cp.Variable()
    out = solve_problem(cp.Problem(cp.Minimize(x), [x >= 1, x <= 0]), "toy")
    assert out.status is CertificateStatus.NOT_CERTIFIED and "toy" in out.reason


def test_margin_sign_convention():
    assert margin_of("m", np.diag([1.0, 2.0])).ok
    assert not margin_of("m", np.diag([1.0, -1e-12])).ok
    assert not margin_of("m", np.zeros((2, 2))).ok         # zero is not strictly positive


def test_brl_below_hinf_norm_is_not_certified():
    acl = np.array([[0.0, 1.0], [-1.0, -1.0]])
    bk = np.array([[0.0, 0.0], [1.0, -4.0]])
    res = certify_brl(acl, bk, acl, 7.0)          # norm is 7.256
    assert res.status is not CertificateStatus.CERTIFIED


def test_tight_above_exact_limit_not_certified():
    loop = classic_loops()["tabuada2007"]
    cert = certify_linear(loop, "tight", tau=1.05 * exact_periodic_limit(loop))
    assert cert.status is not CertificateStatus.CERTIFIED
    assert cert.tau_star is None and "tight" in cert.reason


def test_closed_form_requested_tau_above_bound_not_certified():
    cert = certify_linear(classic_loops()["tabuada2007"], "closed-form", tau=0.2)
    assert cert.status is CertificateStatus.NOT_CERTIFIED and "exceeds the bound" in cert.reason


def test_unstable_closed_loop_not_certified_with_reason():
    loop = LinearLoop([[1.0]], [[1.0]], [[0.5]])
    for method in ("closed-form", "tight"):
        cert = certify_linear(loop, method)
        assert cert.status is CertificateStatus.NOT_CERTIFIED and "Hurwitz" in cert.reason


def test_misuse_raises():
    loop = classic_loops()["tabuada2007"]
    with pytest.raises(ParameterError, match="method"):
        certify_linear(loop, "magic")
    with pytest.raises(ParameterError, match="tau"):
        certify_linear(loop, tau=-1.0)


def test_solve_problem_retries_inaccurate_and_failed_solves_with_other_settings(monkeypatch):
    """An inaccurate optimum and a raised SolverError are solved again with the next Clarabel settings; an
    infeasible_inaccurate answer is not (it is the usual answer of an infeasible bisection step); the
    reason lists every attempt and the time is their sum."""
    import hai_analysis.certify.core._status as mod
    from hai_analysis.certify.core._status import CVXPY_RETRY_SETTINGS, CertificateStatus, SolveOutcome, solve_problem

    def scripted(*answers):
        seen = []

        def fake(problem, block, settings):
            seen.append(settings)
            raw, status = answers[len(seen) - 1]
            return SolveOutcome(status, f"{block}: {raw}", raw, 1.0)
        return seen, fake

    seen, fake = scripted(("optimal_inaccurate", CertificateStatus.SOLVER_INACCURATE),
                          (None, CertificateStatus.SOLVER_ERROR), ("optimal", CertificateStatus.CERTIFIED))
    monkeypatch.setattr(mod, "_solve_once", fake)
    out = solve_problem(None, "blk")
    assert out.status is CertificateStatus.CERTIFIED and seen == list(CVXPY_RETRY_SETTINGS)
    assert out.solve_time == 3.0 and "optimal_inaccurate with Clarabel defaults" in out.reason
    assert "error with equilibrate_enable=False" in out.reason

    seen, fake = scripted(("infeasible_inaccurate", CertificateStatus.SOLVER_INACCURATE))
    monkeypatch.setattr(mod, "_solve_once", fake)
    out = solve_problem(None, "blk")
    assert out.status is CertificateStatus.SOLVER_INACCURATE and len(seen) == 1 and "attempts" not in out.reason

    answers = [("optimal_inaccurate", CertificateStatus.SOLVER_INACCURATE)] * len(CVXPY_RETRY_SETTINGS)
    seen, fake = scripted(*answers)
    monkeypatch.setattr(mod, "_solve_once", fake)
    out = solve_problem(None, "blk")
    assert out.status is CertificateStatus.SOLVER_INACCURATE and len(seen) == len(CVXPY_RETRY_SETTINGS)
