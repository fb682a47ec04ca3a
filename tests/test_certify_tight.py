"""Tight method: grid soundness argument and its built-in periodic bound."""

import numpy as np
import pytest

from hai_analysis.certify import classic_loops, exact_periodic_limit, tight_feasible
from hai_analysis.certify._tight import tight_margins

LOOP = classic_loops()["zhang2001"]


@pytest.fixture(scope="module")
def sol():
    s = tight_feasible(LOOP, 1.0)
    assert s.status.name == "CERTIFIED", s.reason
    return s


def test_flow_lmi_holds_between_grid_points(sol):
    # the affine-in-eta argument: check 11 interior points of every segment directly
    F = LOOP.flow_matrix()
    P, N, tau = sol.P, len(sol.P) - 1, sol.tau
    h = tau / N
    for k in range(N):
        dP = (P[k + 1] - P[k]) / h
        for th in np.linspace(0, 1, 11):
            Pe = (1 - th) * P[k] + th * P[k + 1]
            Q = dP + F.T @ Pe + Pe @ F
            assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[-1] < 0
            assert np.linalg.eigvalsh(Pe)[0] > 0


def test_lyapunov_decreases_on_a_simulated_aperiodic_run(sol):
    # U = xi' P(eta) xi must not increase along flows or at samples with intervals in (0, tau]
    from scipy.linalg import expm
    F, J = LOOP.flow_matrix(), LOOP.jump_matrix()
    P, N, tau = sol.P, len(sol.P) - 1, sol.tau
    def U(xi, eta):
        s = min(eta / tau * N, N - 1e-12)
        k = int(s)
        Pe = (1 - (s - k)) * P[k] + (s - k) * P[k + 1]
        return xi @ Pe @ xi
    rng = np.random.default_rng(0)
    xi = np.array([1.0, -0.5, 0.0, 0.0])
    last = U(xi, 0.0)
    for _ in range(30):
        interval = rng.uniform(0.05, 1.0) * tau
        for eta in np.linspace(0, interval, 8)[1:]:
            val = U(expm(F * eta) @ xi, eta)
            assert val <= last * (1 + 1e-9)
            last = val
        xi = J @ expm(F * interval) @ xi
        val = U(xi, 0.0)
        assert val <= last * (1 + 1e-9)
        last = val


def test_margins_recomputed_match_claims(sol):
    ms = tight_margins(LOOP, sol.P, sol.tau)
    assert all(m.ok for m in ms) and len(ms) == (len(sol.P)) + 2 * (len(sol.P) - 1) + (len(sol.P) - 1)


def test_infeasible_above_periodic_limit():
    assert tight_feasible(LOOP, 1.02 * exact_periodic_limit(LOOP)).status.name != "CERTIFIED"
