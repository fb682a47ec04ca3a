"""The lifted method's numpy covering for a fixed P (``_lifted_cover.py``) and its use in the search."""

import numpy as np
import pytest

from hai_analysis.certify import LinearLoop, certify_linear, exact_periodic_limit, verify
from hai_analysis.certify.linear._corpus import classic_loops
from hai_analysis.certify.linear._lifted import (LIFTED_DECAY_FRACTION, LIFTED_MARGIN_REL, affine_ends, balanced_data,
                                          cell_c2, cell_ends, cell_local, cover, lifted_cells, lifted_lmis)
from hai_analysis.certify.linear._lifted_search import LIFTED_MAX_SPLIT, LIFTED_SPLIT_TARGET, lifted_feasible
from hai_analysis.certify.linear._lifted_cover import cover_interval
from hai_analysis.certify.linear._lifted_sdp import LiftedSDP
from hai_analysis.certify.core._status import CertificateStatus

CLASSIC = classic_loops()


def _cover(A, Acl, P, eps, edges, **kw):
    a, nacl = float(np.linalg.norm(A, "fro")), float(np.linalg.norm(Acl, "fro"))
    pb = float(np.linalg.eigvalsh(P)[-1]) * (1.0 + LIFTED_MARGIN_REL)
    got = cover_interval(lambda lo, hi: cell_local(A, Acl, lo, hi),
                         lambda emax, his: [cell_c2(a, nacl, float(e), float(h)) for e, h in zip(emax, his)],
                         affine_ends, P, pb, eps, LIFTED_MARGIN_REL, edges, LIFTED_SPLIT_TARGET, LIFTED_MAX_SPLIT,
                         **kw)
    return got, pb


@pytest.fixture(scope="module")
def coarse():
    """Tabuada's loop at 0.999 of its periodic limit: the max-theta solve on 8 cells gives theta < 1."""
    loop = CLASSIC["tabuada2007"]
    A, Acl, t = balanced_data(loop)
    eps = LIFTED_DECAY_FRACTION * -float(np.max(np.linalg.eigvals(Acl).real))
    tau = 0.999 * exact_periodic_limit(loop)
    edges = np.linspace(0.0, np.sqrt(tau), 9)
    edges[-1] = cover(tau, edges[-1])
    out, (P, theta) = LiftedSDP([e[1:] for e in cell_ends(lifted_cells(A, Acl, edges), 0.0)], 2, eps,
                                LIFTED_MARGIN_REL).solve("test")
    assert out.status is CertificateStatus.CERTIFIED and 0 < theta < 1
    return loop, A, Acl, eps, tau, edges, P


def test_the_covering_proves_every_cell_for_the_solved_P(coarse):
    """Every bounded LMI recomputed on the returned edges is positive definite (p_bar as claimed, no mu);
    the edges refine the coarse grid, start at 0 and still cover tau."""
    loop, A, Acl, eps, tau, edges, P = coarse
    got, pb = _cover(A, Acl, P, eps, edges)
    assert got.edges is not None and got.reason == "" and got.failed_at == ()
    assert got.edges[0] == 0.0 and got.edges[-1] == edges[-1] and np.all(np.diff(got.edges) > 0)
    assert set(edges) <= set(got.edges) and got.edges.size > edges.size
    for name, M in lifted_lmis(lifted_cells(A, Acl, got.edges), P, pb, eps, mu=0.0):
        assert np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0, name


def test_the_covering_refines_only_where_the_taylor_term_is_too_large(coarse):
    """The refinement is adaptive: cell widths differ by a large factor (a uniform grid at the smallest
    width would need several times the cells)."""
    loop, A, Acl, eps, tau, edges, P = coarse
    got, _ = _cover(A, Acl, P, eps, edges)
    w = np.diff(got.edges)
    assert w.max() / w.min() >= 4.0
    assert (got.edges[-1] / w.min()) >= 2.0 * (got.edges.size - 1)


def test_a_P_that_violates_the_point_lmi_is_reported_where_it_fails():
    """P = I for A + BKC = [[-1, 10], [0, -1]]: A_cl' + A_cl is indefinite, so P fails near h = 0."""
    loop = LinearLoop(A=np.array([[-1.0, 10.0], [0.0, -1.0]]), B=np.eye(2), K=np.zeros((2, 2)), C=np.eye(2),
                      name="nonnormal")
    A = Acl = loop.A
    got, _ = _cover(A, Acl, np.eye(2), 1e-3, np.linspace(0.0, 0.3, 5))
    assert got.edges is None and got.failed_at and min(got.failed_at) < 0.3
    assert "point LMI" in got.reason


def test_the_covering_gives_up_at_its_cell_limit(coarse):
    loop, A, Acl, eps, tau, edges, P = coarse
    got, _ = _cover(A, Acl, P, eps, edges, max_cells=9)
    assert got.edges is None and "more than 9 cells" in got.reason


def test_lifted_feasible_certifies_by_covering_and_verify_accepts(coarse):
    """The search solves one 8-cell SDP and covers [0, tau] for its P; the certificate verifies."""
    loop, A, Acl, eps, tau, edges, P = coarse
    sol = lifted_feasible(loop, tau)
    assert sol.status is CertificateStatus.CERTIFIED and "covered" in sol.reason
    assert sol.sdp_edges.size == 9 and sol.edges.size > 9 and all(m.ok for m in sol.margins)
    cert = certify_linear(loop, "lifted", tau=tau)
    assert cert.certified and verify(cert, loop).accepted


def test_the_feasibility_form_returns_a_point_above_the_asked_theta(coarse):
    """PointSDP.solve_feasible(theta_min): Solved, theta >= theta_min, and the point LMIs hold at that theta
    for its P in numpy (the formulation the point phase falls back to when the max-theta solve is
    inaccurate); asked above the optimum it is not Solved."""
    from hai_analysis.certify.linear._lifted import _phis
    from hai_analysis.certify.linear._lifted_sdp import PointSDP

    loop, A, Acl, eps, tau, edges, P = coarse
    points = [(_phis(A, s * s)[1] @ Acl, s * s, 1.0 + s) for s in edges]
    sdp = PointSDP(points, 2, eps, LIFTED_MARGIN_REL)
    out, (P0, theta) = sdp.solve("test")
    assert out.status is CertificateStatus.CERTIFIED and theta > 0
    out, (P1, th1) = sdp.solve_feasible(0.5 * theta, "test")
    assert out.status is CertificateStatus.CERTIFIED and th1 >= 0.5 * theta * (1 - 1e-7)
    assert np.linalg.eigvalsh(np.eye(2) - P1)[0] >= -1e-8
    for Psi, h, c in points:
        M = Psi.T @ P1 + P1 @ Psi + h * Psi.T @ P1 @ Psi + eps * P1
        assert np.linalg.eigvalsh(-M - (0.5 * theta * c) * np.eye(2))[0] >= -1e-7
    out, _ = sdp.solve_feasible(2.0 * theta, "test")
    assert out.status is not CertificateStatus.CERTIFIED
