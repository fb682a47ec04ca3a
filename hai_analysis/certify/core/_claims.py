"""Claims: each matrix inequality of a certificate stated once, and read three ways.

A method writes its inequalities once, as a function of an :class:`Algebra` that returns
:class:`MatrixClaim` objects (a name and a matrix claimed positive definite).  The same function,
called with

* :data:`SDP` (cvxpy expressions, decision variables in place of the unknowns), gives the constraints of
  the search (:func:`sdp_constraints`: the symmetric part minus the claim's SDP margin ``>> 0``);
* :data:`FLOAT` (numpy, the solver's values or the stored ones), gives the recomputed margins
  (:func:`float_margins`, scale-aware eigenvalues with a relative safety margin);
* :data:`EXACT` (:class:`~.ExactMatrix`, the stored floats taken as the rationals they are, and rational
  scalars such as ``N / tau`` formed exactly), gives proofs (:func:`exact_proofs`: the verified Cholesky
  test on the exact matrix, at any size);
* :data:`~._affine.AFFINE` (:class:`~._affine.AffineMatrix`, affine maps of a decision vector), gives the data
  of an SDP assembled for Clarabel without cvxpy (:func:`~._conic.conic_data`), for the methods whose SDPs
  are too large for cvxpy's canonicalisation.

A search may add :class:`Bound` constraints that are not claims (a normalisation, an objective's epigraph):
they shape the search, nothing is claimed or rechecked about them.

So building, rechecking and verifying cannot drift apart: there is one list.  :func:`judge` turns
margins or proofs into the first failing claim, or None.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import cvxpy as cp
import numpy as np

from ._exact import ExactMatrix, PDProof, verified_positive_definite
from ._status import LMI_SAFETY_REL, Margin, margin_of

__all__ = ["Algebra", "FLOAT", "SDP", "EXACT", "MatrixClaim", "ScalarClaim", "Bound", "sdp_constraints",
           "float_margins", "exact_proofs", "judge", "ClaimProof"]


class Algebra:
    """Matrix arithmetic for claims: numpy floats (this class), cvxpy expressions or exact rationals."""

    name = "float"

    def num(self, x):
        """A scalar of this algebra (float here)."""
        return float(x)

    def mat(self, M):
        """A constant matrix of this algebra."""
        return np.asarray(M, dtype=float)

    def eye(self, n: int, scale=1.0):
        """``scale * I`` (``scale`` a scalar of this algebra)."""
        return float(scale) * np.eye(n)

    def zeros(self, rows: int, cols: int):
        """The zero matrix."""
        return np.zeros((rows, cols))

    def block(self, rows):
        """Block matrix."""
        return np.block(rows)

    def diag(self, values, dims):
        """``diag(values[0] I_dims[0], values[1] I_dims[1], ...)``."""
        return np.diag(np.repeat(np.asarray(values, dtype=float), dims))

    def sym(self, M):
        """Symmetric part."""
        return 0.5 * M + 0.5 * M.T


class _SDPAlgebra(Algebra):
    name = "sdp"

    def num(self, x):
        return x if isinstance(x, cp.Expression) else float(x)

    def mat(self, M):
        return M if isinstance(M, cp.Expression) else np.asarray(M, dtype=float)

    def block(self, rows):
        if any(isinstance(b, cp.Expression) for r in rows for b in r):
            return cp.bmat(rows)
        return np.block(rows)

    def diag(self, values, dims):
        if any(isinstance(v, cp.Expression) for v in values):
            return cp.diag(cp.hstack([v * np.ones(d) for v, d in zip(values, dims)]))
        return super().diag(values, dims)

    def sym(self, M):
        return 0.5 * (M + M.T)

    def eye(self, n: int, scale=1.0):
        return scale * np.eye(n) if isinstance(scale, cp.Expression) else float(scale) * np.eye(n)


class _ExactAlgebra(Algebra):
    name = "exact"

    def num(self, x):
        return x if isinstance(x, Fraction) else Fraction(x)

    def mat(self, M):
        return M if isinstance(M, ExactMatrix) else ExactMatrix.from_float(M)

    def eye(self, n: int, scale=1):
        return ExactMatrix.identity(n, self.num(scale))

    def zeros(self, rows: int, cols: int):
        return ExactMatrix.zeros(rows, cols)

    def block(self, rows):
        return ExactMatrix.block(rows)

    def diag(self, values, dims):
        dims = [int(d) for d in dims]
        if not sum(dims):
            return ExactMatrix.zeros(0, 0)
        keep = [(v, d) for v, d in zip(values, dims) if d]
        return ExactMatrix.block([[ExactMatrix.identity(d, self.num(v)) if i == j else ExactMatrix.zeros(d, e)
                                   for j, (_, e) in enumerate(keep)] for i, (v, d) in enumerate(keep)])

    def sym(self, M):
        return M.symmetric_part()


#: The three algebras.
FLOAT = Algebra()
SDP = _SDPAlgebra()
EXACT = _ExactAlgebra()


@dataclass(frozen=True)
class MatrixClaim:
    """``matrix > 0`` (its symmetric part), named.

    ``sdp_margin`` is what the search subtracts before asking ``>> 0`` (a strictness term: ``c I`` or
    ``c P``; None for none), ``weight`` a positive number the search multiplies the result by (scaling only:
    a claim times ``tau`` can be affine in ``tau``, see :class:`~hai_analysis.certify.linear._tight_sdp.TightSDP`),
    and ``rel`` the relative safety margin of the floating-point recheck.  The recheck and the proofs read
    ``matrix`` alone.
    """

    name: str
    matrix: Any
    sdp_margin: Any = None
    rel: float | None = None
    weight: float = 1.0


@dataclass(frozen=True)
class Bound:
    """``matrix >= 0`` (its symmetric part) asked of the search only: a normalisation or an objective's
    epigraph (``P <= p_max I``, ``s I - P >= 0``).  Nothing is claimed about it, so nothing rechecks it."""

    name: str
    matrix: Any


@dataclass(frozen=True)
class ScalarClaim:
    """``value >= -tol`` (non-strict), named: the sign of an S-procedure multiplier.

    A stored multiplier is claimed with ``tol = 0``; a solver's raw value is judged before it is clipped to
    zero with the solver's tolerance (the inequalities are then rechecked with the clipped value).
    """

    name: str
    value: Any
    tol: float = 0.0


@dataclass(frozen=True)
class ClaimProof:
    """The exact outcome of one claim: ``proved`` and what was checked (:class:`~._exact.PDProof` detail)."""

    name: str
    proved: bool
    detail: str
    margin: float
    rows: int = 1


def sdp_constraints(claims) -> list:
    """cvxpy constraints of claims (and :class:`Bound` entries) built with :data:`SDP`.

    A scalar claim on an expression cvxpy knows to be nonnegative (a variable declared ``nonneg``, or an entry
    of one) needs no constraint; on another expression it becomes ``>= 0``; on a constant it is not a
    constraint (the recheck judges it).
    """
    out = []
    for c in claims:
        if isinstance(c, ScalarClaim):
            if isinstance(c.value, cp.Expression) and not c.value.is_nonneg():
                out.append(c.value >= 0)
            continue
        M = SDP.sym(c.matrix)
        if isinstance(c, MatrixClaim):
            if c.sdp_margin is not None:
                M = M - c.sdp_margin
            if c.weight != 1:
                M = float(c.weight) * M
        out.append(M >> 0)
    return out


def float_margins(claims):
    """Recomputed margins (``margin_of``) of claims built with :data:`FLOAT`, in order."""
    out = []
    for c in claims:
        if isinstance(c, ScalarClaim):
            out.append(Margin(c.name, float(c.value), -c.tol - np.finfo(float).tiny))
        else:
            out.append(margin_of(c.name, c.matrix, LMI_SAFETY_REL if c.rel is None else c.rel))
    return tuple(out)


def exact_proofs(claims) -> tuple[ClaimProof, ...]:
    """Proofs of claims built with :data:`EXACT` (every size; scalar claims by their exact sign)."""
    out = []
    for c in claims:
        if isinstance(c, ScalarClaim):
            v = Fraction(c.value)
            out.append(ClaimProof(c.name, v >= -Fraction(c.tol), f"exact value {float(v):.6g} >= {-c.tol:g}",
                                  float(v)))
            continue
        p: PDProof = verified_positive_definite(c.matrix.symmetric_part())
        out.append(ClaimProof(c.name, p.proved, p.detail, p.margin, c.matrix.shape[0]))
    return tuple(out)


def judge(results):
    """The first failing margin (``not ok``) or proof (``not proved``), or None when all hold."""
    for r in results:
        if not (r.proved if isinstance(r, ClaimProof) else r.ok):
            return r
    return None
