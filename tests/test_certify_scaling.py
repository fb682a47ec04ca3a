"""Issue 8: numerics of the linear-loop methods that do not depend on scale.

Corpus of badly scaled loops (each certified by both methods, re-verified, and below the exact
periodic limit):

* ``stiff``: ``A = [[-1, 1e8], [0, -2]]``, ``B = [0; 1]``, ``K = [0, -5]`` (state feedback).  ``A`` is
  already Hurwitz; ``u = -5 x2`` closes a scalar loop ``x2' = -2 x2 - 5 x2(t_k)`` whose periodic limit
  is ``ln(7/3)/2`` (the ZOH map ``3.5 e^{-2h} - 2.5`` reaches -1), while ``x2`` drives ``x1`` with gain
  1e8: balancing must absorb a coupling of 1e8.
* Tabuada's loop (``A = [[0, 1], [-2, 3]]``, ``B = [0; 1]``, ``K = [1, -4]``) time-scaled
  ``A, B -> s A, s B`` by ``s = 1e8, 1e-8`` (tau* and the periodic limit scale by ``1/s``) and by
  ``s = 0.1, 0.2`` (``||CBK|| = 0.41`` and ``0.82``: the issue's "scaled by 0.1 fails while 0.2 certifies
  at 0.809 s").  The other reading, ``K -> 0.1 K`` (equivalently ``BK -> 0.1 BK``), makes ``A + BK``
  unstable (eigenvalues 1.3 +- 0.46j): no sound method may certify it, and it is checked to be refused.
* Tabuada's loop in the coordinates ``x = T x~``, ``T = diag(1, 1e6)``: ``(T^-1 A T, T^-1 B, K, C T)``
  (the same sampled signal ``y = C x``, so both methods must give the same tau*).
* A seeded 30-state LQR loop, :func:`random_loop` with 8 inputs (``default_rng(0)``): the closed form's
  bisection and one tight solve (reduced to 38 x 38 matrices on a 2-segment grid) at a given tau
  (``test_big_loop_closed_form``, ``test_big_loop_tight``, ``test_big_loop_tight_sdp_is_reduced``).

Every assertion states its tolerance.  No timing assertions.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hai_analysis.cli._common import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_NEGATIVE
from hai_analysis.certify import (SCHEMA_PATH, Certificate, CertificateStatus, LinearLoop, certify_linear,
                                  exact_periodic_limit, phi_ode_tau, closed_form_tau, verify)
from hai_analysis.certify.core._status import margin_of

from scaled_loops import BIG, SMALL, STIFF, TAB

METHODS = ("closed-form", "tight")
#: Relative agreement of tau* across scalings and similarities (both methods).
TAU_REL = 1e-6


_CACHE: dict = {}


def cert(name: str, method: str):
    """Certificates computed once per (loop, method) for the whole module."""
    key = (name, method)
    if key not in _CACHE:
        loop = TAB if name == "tab" else BIG if name == "big" else SMALL[name]
        _CACHE[key] = certify_linear(loop, method)
    return _CACHE[key]


def _loop(name):
    return TAB if name == "tab" else BIG if name == "big" else SMALL[name]


#: ``r083-n22m2`` of the completeness corpus (22 states, 2 inputs): the Riccati construction finds no
#: stabilising solution for gamma up to 1.01 ||G||_inf (Hamiltonian eigenvalues too close to the axis) and
#: the SDP is skipped above BRL_SDP_MAX_STATES; gamma = 1.1 ||G||_inf works.
RICCATI_SLACK = Path(__file__).with_name("data") / "riccati_slack_22.loop.json"


def test_closed_form_widens_the_gamma_slack_until_the_riccati_route_holds():
    from hai_analysis.certify import verify
    from hai_analysis.certify.linear._certify import GAMMA_SLACKS

    d = json.loads(RICCATI_SLACK.read_text())
    loop = LinearLoop(d["A"], d["B"], d["K"], d["C"], name=d["name"])
    cert = certify_linear(loop, "closed-form")
    assert cert.certified and verify(cert, loop).accepted
    slack = cert.constants["gamma_slack"]
    assert slack in GAMMA_SLACKS and slack > 1e-2 and cert.constants["P_source"] == "riccati"
    assert cert.constants["gamma"] == pytest.approx(cert.constants["gamma_hinf"] * (1 + slack), rel=1e-15)
    assert cert.tau_star < exact_periodic_limit(loop)


# --- the corpus: both methods, verification, soundness ---------------------------------------------------

@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", list(SMALL))
def test_badly_scaled_loops_certify_and_verify(name, method):
    loop = SMALL[name]
    c = cert(name, method)
    assert c.status is CertificateStatus.CERTIFIED, c.reason
    report = verify(c, loop)
    assert report.accepted, report.message()
    assert c.tau_star <= exact_periodic_limit(loop)


def test_stiff_loop_periodic_limit_is_the_scalar_loop():
    # x2' = -2 x2 - 5 x2(t_k): the ZOH map 3.5 e^{-2h} - 2.5 reaches -1 at h = ln(7/3)/2 (relative 1e-9)
    assert exact_periodic_limit(STIFF) == pytest.approx(math.log(7.0 / 3.0) / 2.0, rel=1e-9)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("s,name", [(1e8, "tab-t1e8"), (1e-8, "tab-t1e-8"), (0.1, "tab-t0.1"), (0.2, "tab-t0.2")])
def test_time_scaling_scales_tau(s, name, method):
    assert s * exact_periodic_limit(SMALL[name]) == pytest.approx(exact_periodic_limit(TAB), rel=1e-9)
    assert s * cert(name, method).tau_star == pytest.approx(cert("tab", method).tau_star, rel=TAU_REL)


def test_issue_numbers_time_scaled_by_0_1_and_0_2():
    # 0.2 certified at 0.809 s before the change; 0.1 failed on the L margin (||CBK|| = 0.41 < 0.7)
    assert cert("tab-t0.2", "closed-form").tau_star == pytest.approx(0.80929, abs=1e-4)
    c = cert("tab-t0.1", "closed-form")
    assert c.certified and c.tau_star == pytest.approx(1.61859, abs=1e-4)
    lm = [m for m in c.margins if m.name.startswith("L^2")][0]
    assert lm.ok


def test_gain_scaled_by_0_1_is_unstable_and_refused():
    # the other reading of "scaled by 0.1": K -> 0.1 K (= BK -> 0.1 BK) destabilises A + BK
    loop = LinearLoop(TAB.A, TAB.B, 0.1 * TAB.K)
    assert np.max(np.linalg.eigvals(loop.closed_loop_matrix).real) > 0
    for method in METHODS:
        c = certify_linear(loop, method)
        assert c.status is CertificateStatus.NOT_CERTIFIED and "Hurwitz" in c.reason


@pytest.mark.parametrize("method", METHODS)
def test_similarity_keeps_tau(method):
    assert cert("tab-similar", method).tau_star == pytest.approx(cert("tab", method).tau_star, rel=TAU_REL)


def test_check_values_unchanged():
    c = cert("tab", "closed-form")
    assert abs(c.constants["gamma"] - 7.25616) < 1e-4 and abs(c.constants["L"] - 4.12311) < 1e-4
    assert abs(c.tau_star - 0.16186) < 1e-4 and c.constants["gamma_slack"] == 1e-5
    assert abs(cert("tab", "tight").tau_star - 0.3753) < 1e-4


def test_big_loop_closed_form():
    """30 states, 8 inputs, by the closed form (any size)."""
    c = cert("big", "closed-form")
    assert c.status is CertificateStatus.CERTIFIED, c.reason
    report = verify(c, BIG)
    assert report.accepted, report.message()
    assert 0 < c.tau_star < exact_periodic_limit(BIG)
    assert c.constants["gamma"] >= c.constants["gamma_hinf"]


#: Fraction of the periodic limit at which the 30-state loop's tight certificate is asked for in the suite
#: (a single solve; the bisection's own result is in docs/certify.md).
BIG_TIGHT_FRACTION = 0.25


def test_big_loop_tight():
    """30 states, 8 inputs, by the tight method: the reduced SDP has 38 rows, above the full grid's 24, so
    ``P(eta)`` has 2 segments (one solve took 40-120 s on the shared 2-core machine with Clarabel's faer
    factorisation, December 2026; before, through qdldl, about 4 minutes per interior-point iteration on
    the 12-segment grid).  One feasibility solve at a quarter of the periodic limit, 6.6 times the closed
    form's tau*: certified, every margin rechecked in numpy and by ``verify``."""
    lim = exact_periodic_limit(BIG)
    c = certify_linear(BIG, "tight", tau=BIG_TIGHT_FRACTION * lim)
    assert c.status is CertificateStatus.CERTIFIED, c.reason
    assert c.constants["segments"] == 2 and len(c.lyapunov["P_grid"]) == 3
    report = verify(c, BIG)
    assert report.accepted, report.message()
    assert c.tau_star == pytest.approx(BIG_TIGHT_FRACTION * lim, rel=1e-15) and c.tau_star < lim
    assert c.tau_star > cert("big", "closed-form").tau_star


def test_big_loop_tight_sdp_is_reduced():
    # the tight SDP of the 30-state loop on the full 12-segment grid is assembled (not solved) for the
    # 38 = 30 + rank(BK) components that feed back; the 22 directions of ker(BK) are completed in closed form
    from hai_analysis.certify.linear._tight import _TightProblem

    prob = _TightProblem(BIG, 12, "elapsed")
    assert prob.keep == 38 and prob.Z.shape == (60, 60)
    assert np.allclose(prob.Z.T @ prob.Z, np.eye(60), atol=1e-12)
    d = 38
    assert prob.sdp.layout.n_vars == 13 * d * (d + 1) // 2 - 30 * 8 + 1     # P(0)'s x-e block is not a variable
    assert sum(k * (k + 1) // 2 for k in prob.sdp.cone_sizes) == prob.sdp.n_rows


# --- scale-free margins and the phi ODE ----------------------------------------------------------------

def test_margins_are_scale_free():
    M = np.array([[2.0, 1.0], [1.0, 3.0]])
    for c in (1e-15, 1e-8, 1.0, 1e8, 1e15):
        assert margin_of("m", c * M).ok
    D = np.diag([1.0, 1e-9])              # a diagonal change of coordinates: cond(D M D) ~ 1e18
    assert margin_of("m", D @ M @ D).ok
    assert not margin_of("m", D @ np.array([[1.0, 2.0], [2.0, 1.0]]) @ D).ok     # indefinite stays refused
    G = np.array([[0.04]])                # ||CBK|| far below 0.7: L = ||G|| (1 + 1e-9) holds
    L = 0.04 * (1 + 1e-9)
    assert margin_of("L", L**2 * np.eye(1) - G.T @ G).ok


@pytest.mark.parametrize("s", [1e-8, 1e8])
def test_phi_ode_is_time_scale_free(s):
    for gamma, L, lam in ((7.25616, 4.12311, 0.0), (2.0, 4.0, 0.3), (1e-6, 1.0, 0.0)):
        ref = closed_form_tau(gamma, L, lam)
        assert phi_ode_tau(gamma, L, lam) == pytest.approx(ref, rel=1e-8)
        assert s * phi_ode_tau(s * gamma, s * L, lam) == pytest.approx(ref, rel=1e-8)


# --- numerical failures: their own status, never "bad input" ---------------------------------------------

def test_failing_routine_gives_numerical_error_certificate(monkeypatch, tmp_path):
    import hai_analysis.certify.linear._certify as mod

    def broken(*_a, **_k):
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs")

    monkeypatch.setattr(mod, "hinf_bound", broken)
    c = certify_linear(TAB, "closed-form")
    assert c.status is CertificateStatus.NUMERICAL_ERROR
    assert "hinf_norm" in c.reason and c.tau_star is None
    loaded = Certificate.load(c.save(tmp_path / "c.json"))     # valid JSON (no NaN), loads back
    assert loaded.status is CertificateStatus.NUMERICAL_ERROR
    assert not verify(loaded, TAB).accepted
    monkeypatch.setattr(mod, "exact_periodic_limit", broken)
    c = certify_linear(TAB, "tight")
    assert c.status is CertificateStatus.NUMERICAL_ERROR and "exact_periodic_limit" in c.reason


def test_status_and_exit_code_vocabulary():
    assert CertificateStatus("numerical_error") is CertificateStatus.NUMERICAL_ERROR
    schema = json.loads(SCHEMA_PATH.read_text())
    assert set(schema["properties"]["status"]["enum"]) == {s.value for s in CertificateStatus}
    assert len({EXIT_NEGATIVE, EXIT_BAD_INPUT, EXIT_INTERNAL}) == 3 and EXIT_INTERNAL not in (0, 1, 2)
