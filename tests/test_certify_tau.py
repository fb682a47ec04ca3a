"""Closed-form tau bound vs. the phi ODE, and the public check value."""

import math

import numpy as np
import pytest

from hai_analysis._errors import ParameterError
from hai_analysis.certify import closed_form_tau, hinf_norm, phi_ode_tau, bounded_real_gamma

CHECK_TOL = 1e-4
ACL = np.array([[0.0, 1.0], [-1.0, -1.0]])
BK = np.array([[0.0, 0.0], [1.0, -4.0]])


def test_check_value_gamma_L_T():
    gamma = hinf_norm(ACL, BK, ACL)
    L = np.linalg.norm(BK, 2)
    assert abs(L - 4.12311) < CHECK_TOL
    assert abs(gamma - 7.25616) < CHECK_TOL
    assert abs(closed_form_tau(gamma, L) - 0.16186) < CHECK_TOL


def test_lmi_gamma_matches_hamiltonian_bisection():
    g_lmi, out = bounded_real_gamma(ACL, BK, ACL)
    assert out.status.name == "CERTIFIED"
    assert abs(g_lmi - hinf_norm(ACL, BK, ACL)) < CHECK_TOL


def test_hinf_first_order_system():
    # G(s) = c b / (s + a): H-inf norm |c b| / a at w = 0
    assert abs(hinf_norm([[-2.0]], [[3.0]], [[5.0]]) - 7.5) < 1e-8


@pytest.mark.parametrize("lam", [0.0, 0.2, 0.6])
@pytest.mark.parametrize("gamma,L", [(7.0, 4.0), (4.0, 4.0), (2.0, 4.0), (3.0, 0.0)])
def test_closed_form_equals_ode(gamma, L, lam):
    assert closed_form_tau(gamma, L, lam) == pytest.approx(phi_ode_tau(gamma, L, lam), rel=1e-8)


def test_lambda_zero_special_forms():
    L = 2.0
    assert closed_form_tau(2.0, L) == pytest.approx(1 / L)
    r = math.sqrt(3.0)
    assert closed_form_tau(4.0, L) == pytest.approx(math.atan(r) / (L * r))
    r = math.sqrt(1 - 0.25)
    assert closed_form_tau(1.0, L) == pytest.approx(math.atanh(r) / (L * r))


def test_bound_decreases_in_gamma():
    taus = [closed_form_tau(g, 3.0) for g in (1.0, 2.0, 3.0, 5.0, 9.0)]
    assert all(a > b for a, b in zip(taus, taus[1:]))


def test_bad_arguments_raise():
    with pytest.raises(ParameterError, match="lam"):
        closed_form_tau(1.0, 1.0, 1.0)
    with pytest.raises(ParameterError, match="gamma"):
        closed_form_tau(-1.0, 1.0)
    with pytest.raises(ParameterError, match="Hurwitz"):
        hinf_norm([[1.0]], [[1.0]], [[1.0]])
