"""Issue 22: the fourth algebra of claims (affine matrices of a decision vector) and the Clarabel data read
from claims, so the SDPs assembled without cvxpy state nothing a second time."""

import numpy as np
import pytest
import scipy.sparse as sp

from hai_analysis.certify.core import (AFFINE, FLOAT, AffineMatrix, Bound, ConicLine, MatrixClaim, ScalarClaim,
                                       conic_data)
from hai_analysis.certify.core._clarabel import svec_pairs

RTOL = ATOL = 1e-12      # sums of a few products of O(1) numbers


def _variables(rng, shapes):
    """Affine unknowns of the given shapes over one decision vector, and a random value of that vector."""
    sizes = [r * c for r, c in shapes]
    n_vars = sum(sizes)
    out, pos = [], 0
    for (r, c), k in zip(shapes, sizes):
        E = sp.csr_matrix((np.ones(k), (np.arange(k), pos + np.arange(k))), shape=(k, n_vars))
        out.append(AffineMatrix.variable(E, (r, c)))
        pos += k
    return out, rng.normal(size=n_vars)


def test_expressions_evaluate_like_numpy():
    rng = np.random.default_rng(7)
    (X, Y, t), x = _variables(rng, [(3, 3), (3, 2), (1, 1)])
    Xv, Yv, tv = (V.value(x) for V in (X, Y, t))
    F, G = rng.normal(size=(3, 3)), rng.normal(size=(2, 2))
    expr = AFFINE.block([[F.T @ X + X @ F - 0.5 * X.T + AFFINE.eye(3, 2.0 * t), Y @ G],
                         [(Y @ G).T, np.eye(2) - Y.T @ Y.value(x) / 3.0]])
    want = np.block([[F.T @ Xv + Xv @ F - 0.5 * Xv.T + 2.0 * tv[0, 0] * np.eye(3), Yv @ G],
                     [(Yv @ G).T, np.eye(2) - Yv.T @ Yv / 3.0]])
    assert expr.shape == (5, 5)
    assert np.allclose(expr.value(x), want, rtol=RTOL, atol=ATOL)
    assert np.allclose(AFFINE.sym(X).value(x), 0.5 * (Xv + Xv.T), rtol=RTOL, atol=ATOL)


def test_products_of_unknowns_are_refused():
    rng = np.random.default_rng(0)
    (X, Y), _ = _variables(rng, [(2, 2), (2, 2)])
    with pytest.raises(TypeError, match="not affine"):
        _ = X @ Y
    with pytest.raises(TypeError, match="not affine"):
        _ = X * AffineMatrix.scalar(0, X.n_vars)


def test_conic_rows_are_svec_of_each_claim_and_bound():
    """b - A x, cone by cone, is svec(weight (sym M(x) - margin)) for claims and svec(sym M(x)) for bounds;
    a scalar claim on a constant is not a constraint, one on an unknown is one nonnegative row."""
    rng = np.random.default_rng(3)
    (X, t), x = _variables(rng, [(3, 3), (1, 1)])
    F = rng.normal(size=(3, 3))
    margin = 0.1 * np.eye(3)
    items = [MatrixClaim("flow", -(F.T @ X + X @ F), sdp_margin=margin, weight=2.5),
             ScalarClaim("constant multiplier", 0.3),
             ScalarClaim("multiplier", t),
             Bound("t I - X", AFFINE.eye(3, t) - X)]
    data = conic_data(items, X.n_vars)
    assert data.names == ("flow", "multiplier", "t I - X") and data.sizes == (3, 1, 3)
    slack = data.b - data.A @ x
    Xv, tv = X.value(x), float(t.value(x)[0, 0])
    S = -(F.T @ Xv + Xv @ F)
    want = [2.5 * (0.5 * (S + S.T) - margin), np.array([[tv]]), tv * np.eye(3) - 0.5 * (Xv + Xv.T)]
    pos = 0
    for M in want:
        r, c, w = svec_pairs(M.shape[0])
        ref = M[r, c] * w
        assert np.allclose(slack[pos:pos + ref.size], ref, rtol=RTOL, atol=ATOL)
        pos += ref.size
    assert pos == slack.size


def test_the_tight_family_reads_the_same_in_floats_and_as_sdp_data():
    """One statement, two readings: the claims of tight_family with affine unknowns, evaluated at a point,
    are the float claims at that point; the data recombined along tau (ConicLine) are the data built there."""
    from hai_analysis.certify.linear._tight_claims import TightStrictness, tight_family

    rng = np.random.default_rng(11)
    d, N = 3, 2
    Ps, x = _variables(rng, [(d, d)] * (N + 1))
    F, J = rng.normal(size=(d, d)), np.diag([1.0, 0.0, 0.0])
    Pv = [P.value(x) for P in Ps]
    for a, b in zip(tight_family(F, J, Ps, 0.3, "elapsed", AFFINE), tight_family(F, J, Pv, 0.3, "elapsed", FLOAT)):
        assert a.name == b.name
        assert np.allclose(a.matrix.value(x), b.matrix, rtol=RTOL, atol=ATOL)
    strict = TightStrictness(1.0, 1.0, 1e-3)
    line = ConicLine(*(conic_data(tight_family(F, J, Ps, t / N, "elapsed", AFFINE, strict), len(x))
                       for t in (1.0, 2.0)), 1.0, 2.0)
    direct = conic_data(tight_family(F, J, Ps, 0.7 / N, "elapsed", AFFINE, strict), len(x))
    got = line.at(0.7)
    assert np.allclose(got.A.toarray(), direct.A.toarray(), rtol=RTOL, atol=ATOL)
    assert np.allclose(got.b, direct.b, rtol=RTOL, atol=ATOL)


def test_a_conic_line_needs_the_same_cones():
    rng = np.random.default_rng(1)
    (X,), _ = _variables(rng, [(2, 2)])
    a = conic_data([Bound("X", X)], X.n_vars)
    b = conic_data([Bound("X", X), Bound("-X", -X)], X.n_vars)
    with pytest.raises(ValueError, match="same cones"):
        ConicLine(a, b, 0.0, 1.0)
