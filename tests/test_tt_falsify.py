"""Falsification for every two-sampler kind (issue 22): ``verify`` of a two-timer certificate searches the
nonlinear model for a state of the certified set where ``U' + a U > 0``, as the small-gain verifier does per
block, and a claim that the flow does not satisfy is found."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hai_analysis.certify import CertifySettings, TwoTimerLyapunov, load_certificate, problem_blocks, verify_certificate
from hai_analysis.certify._tt_falsify import falsify_two_timer
from hai_analysis.certify._verify_common import FALSIFICATION_TOL

STORED = Path(__file__).resolve().parents[1] / "certificates" / "search_and_rescue" / "two_timer.json"


@pytest.fixture(scope="module")
def setup():
    from hai_analysis.library._search_rescue_problem import search_and_rescue_problem

    cert = load_certificate(STORED)
    loop, problem = search_and_rescue_problem(radial="mean")
    settings = CertifySettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in cert.settings.items()
                                  if k in CertifySettings.__dataclass_fields__})
    p, _op, oc, data = problem_blocks(loop, problem, settings, float(cert.region["radius"]))
    return cert, loop, problem, settings, p, oc, data


def test_verify_of_a_two_timer_certificate_runs_the_falsification(setup):
    cert, loop, problem, *_ = setup
    rep = verify_certificate(cert, loop, problem, seed=3)
    (fals,) = [c for c in rep.checks if c.name == "falsification on the nonlinear model"]
    assert fals.passed and "400 random states" in fals.detail and "no local refinement" in fals.detail
    worst = float(fals.detail.split("worst U' + aU = ")[1].split()[0])
    assert worst <= FALSIFICATION_TOL


def test_the_falsification_finds_a_rate_the_flow_does_not_have(setup):
    cert, _loop, _problem, settings, p, oc, data = setup
    lyap = TwoTimerLyapunov.from_certificate(cert)
    fast = replace(lyap, kappa=1e3 * lyap.kappa + 10.0)         # U' <= -(10 + 1000 a) U: far beyond the flow
    out = falsify_two_timer(cert, oc, p, data, settings, np.random.default_rng(0), lyap=fast)
    witness = json.loads(out.witness)
    assert not out.passed and witness["violation"] > FALSIFICATION_TOL
    q = np.asarray(witness["q"])
    assert float(lyap.U(q)[0]) <= float(cert.region["sublevel"]) * (1 + 1e-9)    # the witness is in the claimed set


def test_the_derivative_of_u_matches_a_finite_difference_along_the_flow(setup):
    """U' from CasADi's jtimes and the one-sided difference of P(eta) agrees with a central difference of U
    along an explicit Euler step of the model's flow (a check of the formula, not of the certificate)."""
    import casadi as ca

    from hai_analysis.certify._tt_falsify import _flow_of_xi, _sample
    from hai_analysis.certify._tt_lyapunov import interp_triangulated

    cert, _loop, _problem, settings, p, oc, data = setup
    lyap = TwoTimerLyapunov.from_certificate(cert)
    fun = _flow_of_xi(lyap, oc, p)
    rng = np.random.default_rng(5)
    for _ in range(5):
        qs = _sample(lyap, len(oc.names), float(cert.region["sublevel"]), data.complete, p, rng)
        qs[list(lyap.timers)] = [0.37 * lyap.tau_p, 0.61 * lyap.tau_c]   # inside a triangle, away from edges
        x, dx, rate = (np.asarray(v, float).ravel() for v in fun(0.0, qs))
        d = 1e-6 * min(lyap.tau_p, lyap.tau_c) / 6
        P0 = interp_triangulated(lyap.P, [qs[lyap.timers[0]]], [qs[lyap.timers[1]]], lyap.tau_p, lyap.tau_c)[0]
        P1 = interp_triangulated(lyap.P, [qs[lyap.timers[0]] + d * rate[0]], [qs[lyap.timers[1]] + d * rate[1]],
                                 lyap.tau_p, lyap.tau_c)[0]
        dU = 2 * x @ P0 @ dx + x @ ((P1 - P0) / d) @ x
        f = np.asarray(oc.flow(0.0, ca.DM(qs), p), float).ravel()
        h = 1e-5
        fd = (lyap.U(qs + h * f)[0] - lyap.U(qs - h * f)[0]) / (2 * h)
        assert dU == pytest.approx(fd, rel=1e-4, abs=1e-9 * max(1.0, abs(float(x @ P0 @ x))))
