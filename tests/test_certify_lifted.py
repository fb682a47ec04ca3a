"""The lifted method: a common quadratic Lyapunov function of the sampled state, gridded soundly."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from sampled_map import sampled_map

from hai_analysis.certify import Certificate, LinearLoop, certify_linear, exact_periodic_limit, verify
from hai_analysis.certify.linear._corpus import classic_loops
from hai_analysis.certify.core._status import CertificateStatus

CLASSIC = classic_loops()


def _similarity(cert, n):
    """The certificate's ``S`` (``x = S x_b``) as one matrix, from its stored factors."""
    from hai_analysis.certify.linear._lifted_coords import LiftedCoordinates

    return LiftedCoordinates.from_constants(cert.constants, n).matrix


@pytest.fixture(scope="module")
def tabuada():
    loop = CLASSIC["tabuada2007"]
    return loop, certify_linear(loop, "lifted")


def test_the_certified_claim_holds_at_many_sampled_intervals(tabuada):
    """V(Gamma(h) x) <= (1 - eps h) V(x) for h in (0, tau*], checked as a matrix inequality at 400 h."""
    loop, cert = tabuada
    assert cert.certified
    Si = np.linalg.inv(_similarity(cert, 2))
    P = Si.T @ np.array(cert.lyapunov["P"]) @ Si            # V = x_b' P_b x_b, x_b = S^-1 x
    eps, tau = cert.constants["eps"], cert.tau_star
    rng = np.random.default_rng(0)
    for h in np.concatenate([rng.uniform(0, tau, 396), [1e-9, 1e-4, 0.5 * tau, tau]]):
        G = sampled_map(loop, h)
        gap = G.T @ P @ G - (1.0 - eps * h) * P
        assert np.linalg.eigvalsh(0.5 * (gap + gap.T))[-1] <= 1e-12 * np.linalg.norm(P, 2)


def test_lifted_is_near_the_exact_periodic_limit_and_never_above_it(tabuada):
    loop, cert = tabuada
    exact = exact_periodic_limit(loop)
    assert cert.tau_star <= exact
    assert cert.tau_star >= 0.95 * exact                 # the tight method reaches 0.63 on this loop
    zhang = CLASSIC["zhang2001"]
    z = certify_linear(zhang, "lifted")
    assert z.certified and 0.95 * exact_periodic_limit(zhang) <= z.tau_star <= exact_periodic_limit(zhang)
    assert verify(z, zhang).accepted


def test_verify_accepts_and_the_file_round_trips(tabuada, tmp_path):
    loop, cert = tabuada
    report = verify(cert, loop)
    assert report.accepted, report.message()
    assert any("[exact]" in c.name for c in report.checks)
    back = Certificate.load(cert.save(tmp_path / "lifted.json"))
    assert back.method == "lifted" and verify(back, loop).accepted


@pytest.mark.parametrize("edit, check", [
    (lambda c: replace(c, tau_star=c.tau_star * 1.001), "cells cover [0, tau*]"),
    (lambda c: replace(c, lyapunov={"P": (np.array(c.lyapunov["P"]) * [[1.0, 1.0], [1.0, 1.3]]).tolist()}),
     "p_bar I - P > 0"),
    (lambda c: replace(c, constants={**c.constants, "eps": 10 * c.constants["eps"] + 1.0}), "cell"),
    (lambda c: replace(c, constants={**c.constants, "edges": c.constants["edges"][:-1]}), "cells cover"),
    (lambda c: replace(c, method="closed-form"), "closed-form certificate data"),
    (lambda c: replace(c, method="tight"), "tight certificate data"),
])
def test_verify_rejects_edits_naming_the_check(tabuada, edit, check):
    loop, cert = tabuada
    report = verify(edit(cert), loop)
    assert not report.accepted
    assert any(check in c.name for c in report.checks if not c.passed), report.message()


def test_a_requested_tau_below_tau_star_is_certified_one_above_the_periodic_limit_is_not(tabuada):
    loop, cert = tabuada
    below = certify_linear(loop, "lifted", tau=0.99 * cert.tau_star)
    assert below.certified and verify(below, loop).accepted
    above = certify_linear(loop, "lifted", tau=1.01 * exact_periodic_limit(loop))
    assert above.status is CertificateStatus.NOT_CERTIFIED and above.tau_star is None


def test_badly_scaled_coordinates_give_the_same_tau_star(tabuada):
    """x -> D x with D = diag(1e-4, 1e4): the method works in balanced coordinates, so tau* is unchanged."""
    loop, cert = tabuada
    D, Di = np.diag([1e-4, 1e4]), np.diag([1e4, 1e-4])
    scaled = LinearLoop(D @ loop.A @ Di, D @ loop.B, loop.K, loop.C @ Di, name="tabuada_scaled")
    assert exact_periodic_limit(scaled) == pytest.approx(exact_periodic_limit(loop), rel=1e-9)
    other = certify_linear(scaled, "lifted")
    assert other.certified and verify(other, scaled).accepted
    assert other.tau_star == pytest.approx(cert.tau_star, rel=1e-3)


def test_an_unstable_loop_is_not_certified():
    loop = LinearLoop([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], [[0.0, 0.0]])     # K = 0, A unstable
    cert = certify_linear(loop, "lifted")
    assert cert.status is CertificateStatus.NOT_CERTIFIED and cert.tau_star is None


def test_soundness_on_a_seeded_corpus_subset():
    """Never above the exact periodic limit; every certificate verifies (3 random loops, 3-5 states)."""
    from hai_analysis.certify import linear_corpus

    for loop in linear_corpus(3, seed=20240601, include_classic=False):
        cert = certify_linear(loop, "lifted")
        assert cert.certified, cert.reason
        assert cert.tau_star <= exact_periodic_limit(loop)
        assert verify(cert, loop).accepted


def test_validation_on_simulated_arcs_passes(tabuada):
    """V of the held sample never increases at a sample and decays at the certified rate (20 arcs)."""
    from hai_analysis.validate import validate_linear_certificate

    loop, cert = tabuada
    report = validate_linear_certificate(cert, loop, runs=20, seed=3)
    assert report.passed, report.summary()
    assert report.kappa == cert.constants["eps"]


@pytest.mark.parametrize("name", ["tabuada2007", "zhang2001"])
def test_stored_lifted_certificates_reverify(name):
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "certificates"
    loop = LinearLoop.from_file(root / "linear" / f"{name}.loop.json")
    cert = Certificate.load(root / "linear" / f"{name}.lifted.json")
    assert cert.certified and verify(cert, loop).accepted
    assert cert.tau_star <= exact_periodic_limit(loop)
    if name == "tabuada2007":
        from hai_analysis.certify import load_certificate
        from hai_analysis.library._certify_builtin import verify_builtin

        report = verify_builtin(load_certificate(root / "tabuada2007" / "lifted.json"))
        assert report.accepted, report.message()


# --- the direct Clarabel assembly (_lifted_sdp.py) ----------------------------------------------------

def test_assembled_cones_are_the_stated_lifted_lmis():
    """b - A x, cone by cone, is svec of I - P and of every matrix of lifted_lmis at p_bar = 1 with the
    Taylor terms times theta and the margin mu (random symmetric P and theta, not a solution: the assembly
    is affine, so this pins every coefficient); the objective is -theta (the variable is theta times the
    largest Taylor coefficient, for conditioning)."""
    from hai_analysis.certify.core._clarabel import svec_pairs
    from hai_analysis.certify.linear._lifted import balanced_data, cell_ends, lifted_cells, lifted_lmis
    from hai_analysis.certify.linear._lifted_sdp import LiftedSDP

    loop = CLASSIC["zhang2001"]
    A, Acl, _ = balanced_data(loop)
    cells = lifted_cells(A, Acl, np.linspace(0.0, 1.1, 4))
    eps, mu, n, theta = 0.03, 1e-4, loop.n_states, 0.37
    sdp = LiftedSDP([e[1:] for e in cell_ends(cells, 0.0)], n, eps, mu)
    rng = np.random.default_rng(3)
    M = rng.normal(size=(n, n))
    P = M + M.T
    rows, cols, _ = svec_pairs(n)
    x = np.concatenate([P[rows, cols], [theta * sdp.theta_scale]])    # the variable is theta times the scale
    got_P, got_theta = sdp.unpack(x)
    assert np.array_equal(got_P, P) and got_theta == pytest.approx(theta, rel=1e-15)
    assert sdp.theta_scale == max(e[3] for e in cell_ends(cells, 0.0))
    slack = sdp._data.b - sdp._data.A @ x
    scaled = [type(c)(c.lo, c.hi, c.Psi, c.dPsi, theta * c.c2) for c in cells]   # theta times each Taylor term
    want = [np.eye(n) - P] + [Mk for _, Mk in lifted_lmis(scaled, P, 1.0, eps, mu)]
    pos = 0
    for Mk in want:
        r, c, w = svec_pairs(Mk.shape[0])
        ref = Mk[r, c] * w
        assert np.allclose(slack[pos:pos + ref.size], ref, rtol=1e-12, atol=1e-12)
        pos += ref.size
    assert pos == slack.size
    assert np.array_equal(sdp._q, np.concatenate([np.zeros(x.size - 1), [-1.0]]))


def test_refinement_splits_only_the_cells_whose_taylor_term_is_too_large():
    """Cells of ratio >= 1 are kept; a cell of ratio r < 1 becomes ceil(sqrt(1.5 / r)) equal cells."""
    from hai_analysis.certify.linear._lifted import Cell
    from hai_analysis.certify.linear._lifted_search import LIFTED_SPLIT_TARGET, _refine

    z = np.zeros((1, 1))
    cells = [Cell(0.0, 1.0, z, z, 1.0), Cell(1.0, 2.0, z, z, 1.0), Cell(2.0, 4.0, z, z, 1.0)]
    edges = _refine(cells, np.array([2.0, 0.1, 1.0]))
    k = int(np.ceil(np.sqrt(LIFTED_SPLIT_TARGET / 0.1)))
    assert np.allclose(edges, np.concatenate([[0.0], np.linspace(1.0, 2.0, k + 1), [4.0]]))
    assert np.allclose(_refine(cells, np.array([1.0, 1.0, 1.0])), [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0])


def test_lifted_tries_the_top_of_the_bisection_first():
    """When (1 - 2^-steps) tau_max certifies, that is the bisection's best value and one search suffices."""
    from hai_analysis.certify.linear._lifted import lifted_coordinates
    from hai_analysis.certify.linear._lifted_search import lifted_tau

    loop = CLASSIC["zhang2001"]
    exact = exact_periodic_limit(loop)
    best, trace = lifted_tau(loop, exact, steps=6)
    assert best is not None and len(trace) == 1 and best.tau == exact * (1 - 2.0 ** -6)
    best, trace = lifted_tau(loop, 1.5 * exact, steps=4)     # the top (1.41 x exact) cannot certify
    n_coords = len(lifted_coordinates(loop))                 # it is tried in every coordinate system first,
    top = 1.5 * exact * (1 - 2.0 ** -4)                      # point phase, then with refinement; then a
    assert n_coords == 2 and [s.tau for s in trace[:4]] == [top] * 4    # bisection runs in each of them
    assert all(s.status is not CertificateStatus.CERTIFIED for s in trace[:4])
    assert 4 + 4 < len(trace) <= 4 + 4 * n_coords
    assert best is not None and best.tau < exact


# --- coordinates of the search (lifted_coordinates) ----------------------------------------------------

@pytest.fixture(scope="module")
def nonnormal():
    """``random-007`` of ``linear_corpus(50)``: 5 states, one input, ``A + BKC`` far from normal
    (``||A_cl||_F = 87.7`` balanced, eigenvalues in [-3.1, -0.6]).  In balanced coordinates the lifted
    method got 0.018 of the periodic limit in 235 s; in the Lyapunov coordinates 0.999 in about 6 s."""
    from hai_analysis.certify import linear_corpus

    loop = next(lp for lp in linear_corpus(8, seed=20240601) if lp.name == "random-007")
    return loop, certify_linear(loop, "lifted")


def test_a_non_normal_loop_is_certified_near_its_limit_in_lyapunov_coordinates(nonnormal):
    loop, cert = nonnormal
    exact = exact_periodic_limit(loop)
    assert cert.certified and cert.tau_star >= 0.99 * exact and cert.tau_star <= exact
    assert np.array(cert.constants["similarity"]).shape == (5, 5) and verify(cert, loop).accepted
    # the claim itself, independently of the method's code: V = x_b' P x_b with x = S x_b
    Si = np.linalg.inv(_similarity(cert, 5))
    P = Si.T @ np.array(cert.lyapunov["P"]) @ Si
    eps = cert.constants["eps"]
    for h in np.linspace(1e-6, cert.tau_star, 60):
        G = sampled_map(loop, h)
        gap = G.T @ P @ G - (1.0 - eps * h) * P
        assert np.linalg.eigvalsh(0.5 * (gap + gap.T))[-1] <= 1e-12 * np.linalg.norm(P, 2)


def test_an_edited_similarity_is_rejected(nonnormal):
    loop, cert = nonnormal
    d = cert.to_dict()
    S = np.array(d["constants"]["similarity"])
    S[0, 1] *= 1.01
    d["constants"]["similarity"] = S.tolist()
    rep = verify(Certificate.from_dict(d), loop)
    assert not rep.accepted and any(not c.passed and "cell" in c.name for c in rep.checks)
    d["constants"]["similarity"] = np.eye(5).tolist()[:4]
    rep = verify(Certificate.from_dict(d), loop)
    assert not rep.accepted and any(not c.passed and c.name == "lifted data shapes" for c in rep.checks)


def test_coordinates_are_ranked_by_taylor_scale_and_the_balancing_is_kept_for_normal_loops():
    from hai_analysis.certify.linear._lifted_coords import balanced_data, lifted_coordinates, taylor_scale

    tab = CLASSIC["tabuada2007"]
    coords = lifted_coordinates(tab)
    scales = [taylor_scale(*balanced_data(tab, c)[:2]) for c in coords]
    assert scales == sorted(scales) and 1 <= len(coords) <= 2
    assert any(c.dense is None for c in coords)        # the diagonal balancing is always a candidate


def test_a_loop_that_periodic_sampling_never_destabilises_is_bisected_up_to_the_scan_end():
    """A = diag(-1, -2), K = -0.1 I: the sampled map is diag(e^{-h} - 0.1 (1 - e^{-h}), e^{-2h} - 0.05 (1 -
    e^{-2h})), eigenvalues in (-0.1, 1) for every h, so the periodic limit is infinite and the lifted
    bisection's bracket is the scan end of exact_periodic_limit; the certificate covers nearly all of it,
    verify accepts it, and the claim holds at sampled intervals."""
    from hai_analysis.certify.linear._periodic import periodic_scan_end

    loop = LinearLoop(A=np.diag([-1.0, -2.0]), B=np.eye(2), K=-0.1 * np.eye(2), C=np.eye(2), name="always-stable")
    assert exact_periodic_limit(loop) == np.inf
    cert = certify_linear(loop, "lifted")
    end = periodic_scan_end(loop)
    assert cert.certified and 0.9 * end <= cert.tau_star < end and "scan end" in cert.reason
    assert verify(cert, loop).accepted
    c = cert.constants
    Si = np.linalg.inv(_similarity(cert, 2))
    P = Si.T @ np.array(cert.lyapunov["P"]) @ Si
    for h in np.linspace(1e-6, cert.tau_star, 50):
        G = sampled_map(loop, h)
        gap = G.T @ P @ G - (1.0 - c["eps"] * h) * P
        assert np.linalg.eigvalsh(0.5 * (gap + gap.T))[-1] <= 1e-12 * np.linalg.norm(P, 2)


#: ``r082-n13m1`` of the completeness corpus (13 states, one input, ``||K||`` about 5e5): ``A + BKC`` is so far
#: from normal (``sup_t ||e^{A_cl t}||`` about 1e5 in balanced coordinates, Lyapunov solution of condition
#: number 1e12) that neither the balanced nor the contractive coordinates (condition number above 1e6) work.
NONNORMAL_13 = Path(__file__).with_name("data") / "nonnormal_13.loop.json"


def test_a_strongly_non_normal_loop_is_certified_in_partial_lyapunov_coordinates():
    """The third candidate, diag(t) X^(-alpha/2) diag(t2), stays within the condition limit that verify
    enforces and certifies near the periodic limit; the claim holds at sampled intervals."""
    import json

    from hai_analysis.certify.linear._lifted_coords import LIFTED_MAX_SIMILARITY_COND, lifted_coordinates

    d = json.loads(NONNORMAL_13.read_text())
    loop = LinearLoop(d["A"], d["B"], d["K"], d["C"], name=d["name"])
    coords = lifted_coordinates(loop)
    assert len(coords) == 2 and all(c.dense is None or np.linalg.cond(c.dense) <= LIFTED_MAX_SIMILARITY_COND
                                    for c in coords)
    cert = certify_linear(loop, "lifted")
    exact = exact_periodic_limit(loop)
    assert cert.certified and 0.99 * exact <= cert.tau_star <= exact and verify(cert, loop).accepted
    assert np.linalg.cond(np.array(cert.constants["similarity"])) > 1e3    # not a diagonal scaling in disguise
    Si = np.linalg.inv(_similarity(cert, 13))
    P = Si.T @ np.array(cert.lyapunov["P"]) @ Si
    for h in np.linspace(1e-6, cert.tau_star, 40):
        G = sampled_map(loop, h)
        gap = G.T @ P @ G - (1.0 - cert.constants["eps"] * h) * P
        assert np.linalg.eigvalsh(0.5 * (gap + gap.T))[-1] <= 1e-9 * np.linalg.norm(P, 2)
