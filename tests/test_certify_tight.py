"""Tight method: grid soundness argument and its built-in periodic bound."""

import numpy as np
import pytest

from hai_analysis.certify import classic_loops, exact_periodic_limit, tight_feasible
from hai_analysis._errors import ParameterError
from hai_analysis.certify.linear._tight import tight_margins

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


# --- the direct Clarabel assembly (_tight_sdp.py) ----------------------------------------------------

def _sym(rng, d):
    M = rng.normal(size=(d, d))
    return M + M.T


@pytest.mark.parametrize("timer", ["elapsed", "remaining"])
def test_assembled_cones_are_the_stated_lmis(timer):
    # b - A x, cone by cone, must be svec of the LMI matrices written out in numpy (random P, any tau_n)
    from hai_analysis.certify.linear._tight_sdp import TightSDP, svec_index
    rng = np.random.default_rng(1)
    d, n, N, mu, tau_n, s = 4, 2, 3, 1e-3, 0.7, 5.0
    F = rng.normal(size=(d, d))
    J = np.diag([1.0, 1.0, 0.0, 0.0])
    sdp = TightSDP(F, J, n, N, timer, mu)
    P = [_sym(rng, d) for _ in range(N + 1)]
    P[0][:n, n:] = P[0][n:, :n] = 0.0
    x = np.zeros(sdp.layout.n_vars)
    for k, m in enumerate(sdp.layout.maps):
        x[m[m >= 0]] = P[k].reshape(-1, order="F")[m >= 0]
    x[sdp.layout.s_index] = s
    assert all(np.array_equal(Pk, Qk) for Pk, Qk in zip(sdp.layout.unpack(x), P))
    data = sdp._line.at(tau_n)
    slack = data.b - data.A @ x
    I4 = np.eye(d)
    sign = 1.0 if timer == "elapsed" else -1.0
    want = [P[k] - I4 for k in range(N + 1)]
    for k in range(N):
        for Q in (P[k], P[k + 1]):
            want.append(-(sign * N * (P[k + 1] - P[k]) + tau_n * (F.T @ Q + Q @ F)) - tau_n * I4)
    for k in range(1, N + 1):
        m = mu * k / N
        want.append((1 - m) * P[k] - J.T @ P[0] @ J if timer == "elapsed" else P[0] - J.T @ P[k] @ J - m * P[k])
    want += [s * I4 - P[k] for k in range(N + 1)]
    pos = 0
    for M in want:
        e = M.shape[0]
        idx = svec_index(e)
        ref = np.array([M[i, j] * (1.0 if i == j else np.sqrt(2.0)) for j in range(e) for i in range(j + 1)])
        assert np.allclose(slack[pos:pos + ref.size], ref, rtol=1e-12, atol=1e-12)
        assert idx[0, e - 1] == e * (e - 1) // 2        # Clarabel's order: upper triangle by columns
        pos += ref.size
    assert pos == slack.size


def test_reduction_drops_the_undriven_error_directions():
    # state feedback with one input: e has 2 components, BK e has rank 1, so one e direction is never read
    from hai_analysis.certify.linear._tight import _TightProblem
    prob = _TightProblem(LOOP, 12, "elapsed")
    assert prob.keep == 3 and prob.Z.shape == (4, 4)
    assert np.allclose(prob.Z.T @ prob.Z, np.eye(4), atol=1e-14)


def test_inaccurate_reduced_solve_retries_unreduced_and_never_certifies(monkeypatch):
    import hai_analysis.certify.core._clarabel as mod
    from hai_analysis.certify.core._clarabel import RETRY_SETTINGS

    class Fake:
        calls = []

        def __init__(self, *a):
            Fake.calls.append(len(a[3]))                # rows of b

        def solve(self):
            class S:
                status, solve_time, x = "AlmostSolved", 0.0, None
            return S()

    monkeypatch.setattr(mod.clarabel, "DefaultSolver", Fake)
    s = tight_feasible(LOOP, 0.5)
    assert s.status.name == "SOLVER_INACCURATE" and s.P is None and "unreduced" in s.reason
    k = len(RETRY_SETTINGS)              # each formulation with every Clarabel setting of the retry list
    assert len(Fake.calls) == 2 * k and len(set(Fake.calls[:k])) == 1 and Fake.calls[k] > Fake.calls[0]
    assert "Clarabel attempts" in s.reason and "equilibrate_enable=False" in s.reason


def test_a_retry_that_solves_is_used_and_rechecked(monkeypatch):
    """Defaults end 'AlmostSolved'; the retry without equilibration solves: the tight method certifies, with
    the margins recomputed as always (the retry changes the solver's path, never the claim)."""
    import clarabel
    import hai_analysis.certify.core._clarabel as mod

    seen, real = [], clarabel.DefaultSolver

    class Flaky:
        def __init__(self, P, q, A, b, cones, settings):
            seen.append(settings.equilibrate_enable)
            self.inner = real(P, q, A, b, cones, settings)

        def solve(self):
            sol = self.inner.solve()
            if seen[-1]:
                class S:
                    status, solve_time, x = "AlmostSolved", sol.solve_time, sol.x
                return S()
            return sol

    monkeypatch.setattr(mod.clarabel, "DefaultSolver", Flaky)
    s = tight_feasible(LOOP, 0.3)
    assert s.status.name == "CERTIFIED" and seen[:2] == [True, False]
    assert all(m.ok for m in s.margins) and len(s.margins) > 0


def test_solver_exception_is_solver_error(monkeypatch):
    import hai_analysis.certify.core._clarabel as mod

    def boom(*_a):
        raise ValueError("bad cone")

    monkeypatch.setattr(mod.clarabel, "DefaultSolver", boom)
    s = tight_feasible(LOOP, 0.5)
    assert s.status.name == "SOLVER_ERROR" and "bad cone" in s.reason and s.P is None


def test_a_loop_too_large_for_the_tight_sdp_is_refused_before_work():
    """40 states and 8 inputs: a reduced SDP of 48 rows, above TIGHT_MAX_ROWS (40), refused with the limit
    named and the closed form suggested, not run for hours."""
    from hai_analysis.certify import certify_linear, random_loop
    from hai_analysis.certify.linear._tight import TIGHT_MAX_ROWS, reduced_rows

    huge = random_loop(np.random.default_rng(1), 40, 8, name="lqr-40")
    assert reduced_rows(huge) == 48 > TIGHT_MAX_ROWS
    with pytest.raises(ParameterError, match=f"48 rows .*limit of {TIGHT_MAX_ROWS}.*closed-form"):
        certify_linear(huge, method="tight")


def test_grid_defaults_by_size_and_large_grids_are_refused():
    """Up to 24 rows the full grid of 12 segments; above, 2 by default and at most 4 (refused before work)."""
    from hai_analysis.certify import random_loop
    from hai_analysis.certify.linear._tight import (TIGHT_GRID_SEGMENTS, TIGHT_LARGE_MAX_SEGMENTS, TIGHT_LARGE_SEGMENTS,
                                             default_segments, reduced_rows, resolve_segments)

    assert default_segments(24) == TIGHT_GRID_SEGMENTS == 12 and default_segments(25) == TIGHT_LARGE_SEGMENTS == 2
    assert resolve_segments(LOOP, None, "elapsed") == (12, reduced_rows(LOOP)) and reduced_rows(LOOP) <= 24
    big = random_loop(np.random.default_rng(0), 30, 8, name="lqr-30")
    assert reduced_rows(big) == 38 and resolve_segments(big, None, "elapsed") == (2, 38)
    with pytest.raises(ParameterError, match=f"at most {TIGHT_LARGE_MAX_SEGMENTS} segments.*got 12"):
        tight_feasible(big, 0.01, segments=12)

def test_an_unreduced_loop_is_mapped_back_from_the_rotated_coordinates():
    """``random-000`` (3 states, 3 inputs, ``BK`` of full rank): nothing is dropped by the reduction, but the
    SDP is still solved in the coordinates ``e = V a`` of the SVD.  Its solution once went back unrotated,
    every recomputed flow margin was about -50 and the loop was not certified at any tau; rotated back it is
    certified at 0.72 of the periodic limit (0.7207 with 9 bisection steps)."""
    from hai_analysis.certify import linear_corpus
    from hai_analysis.certify.linear._tight import _TightProblem

    loop = next(lp for lp in linear_corpus(4) if lp.name == "random-000")
    prob = _TightProblem(loop, 12, "elapsed")
    assert prob.keep == prob.Z.shape[0] == 6 and not np.allclose(prob.Z, np.eye(6), atol=1e-3)
    lim = exact_periodic_limit(loop)
    sol = tight_feasible(loop, 0.72 * lim)
    assert sol.status.name == "CERTIFIED", sol.reason
    assert all(m.ok for m in sol.margins) and len(sol.margins) == 49


def test_the_cli_warns_before_a_coarse_grid_solve(capsys):
    """Above 24 reduced rows the CLI says, before the solve, that the tight method takes minutes; not for small
    loops, not with --quiet or --json, not when the tight method is not run."""
    from hai_analysis.cli._certify import _large_loop_note
    from hai_analysis.certify import random_loop

    big = random_loop(np.random.default_rng(0), 30, 8, name="lqr-30")
    _large_loop_note(big, ("closed-form", "tight"), False, False)
    err = capsys.readouterr().err
    assert "lqr-30 has 38 rows (above 24)" in err and "2 segments" in err
    for args in ((big, ("tight",), True, False), (big, ("tight",), False, True), (big, ("closed-form",), False, False),
                 (LOOP, ("tight",), False, False)):
        _large_loop_note(*args)
        assert capsys.readouterr().err == ""
