"""Clarabel data read from claims: ``b - A x`` in a product of cones, one cone per claim or bound.

:func:`conic_data` takes claims built with :data:`~._affine.AFFINE` (their matrices affine in the decision
vector ``x``) and :class:`~._claims.Bound` entries, and writes each as Clarabel's
:class:`clarabel.PSDTriangleConeT` in ``svec`` form (upper triangle by columns, off-diagonal entries times
``sqrt 2``): for ``M(x) = weight (sym(matrix) - sdp_margin) = C + G x`` the rows are ``b = svec(C)`` and
``A = -svec(G)``.  Scalar claims on an affine value become one nonnegative row; on a constant they are not
constraints (the recheck judges them), as in :func:`~._claims.sdp_constraints`.

A family whose data are affine in a parameter (the tight SDP in ``tau``) is assembled at two values of the
parameter and recombined (:class:`ConicLine`), so a bisection rebuilds nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from ._affine import AFFINE, AffineMatrix
from ._clarabel import svec_rows
from ._claims import Bound, MatrixClaim, ScalarClaim

__all__ = ["ConicData", "ConicLine", "conic_data"]


@dataclass(frozen=True)
class ConicData:
    """``b - A x`` in ``cones`` (Clarabel's form), with the name and size of each cone in order."""

    A: sp.csc_matrix
    b: np.ndarray
    cones: tuple
    names: tuple[str, ...]
    sizes: tuple[int, ...]

    @property
    def n_vars(self) -> int:
        return self.A.shape[1]


def _rows(M: AffineMatrix) -> tuple[sp.csr_matrix, np.ndarray]:
    S = svec_rows(M.shape[0])
    return -(S @ M.coef), S @ M.const.reshape(-1, order="F")


def conic_data(items, n_vars: int) -> ConicData:
    """Clarabel data of claims and bounds (module docstring), in order.

    Parameters
    ----------
    items : sequence of MatrixClaim, ScalarClaim or Bound
        Built with :data:`~._affine.AFFINE`; a matrix that is a constant is accepted (a constant cone).
    n_vars : int
        Length of the decision vector.
    """
    rows, rhs, cones, names, sizes = [], [], [], [], []
    for c in items:
        if isinstance(c, ScalarClaim):
            if not isinstance(c.value, AffineMatrix):
                continue
            rows.append(-c.value.coef)
            rhs.append(c.value.const.reshape(-1))
            cones.append(clarabel.NonnegativeConeT(1))
            names.append(c.name)
            sizes.append(1)
            continue
        if not isinstance(c, (MatrixClaim, Bound)):
            raise TypeError(f"conic_data takes claims and bounds; got {type(c).__name__}")
        M = AFFINE.sym(_affine(c.matrix, n_vars))
        if isinstance(c, MatrixClaim):
            if c.sdp_margin is not None:
                M = M - c.sdp_margin
            if c.weight != 1.0:
                M = float(c.weight) * M
        A, b = _rows(M)
        rows.append(A)
        rhs.append(b)
        cones.append(clarabel.PSDTriangleConeT(int(M.shape[0])))
        names.append(c.name)
        sizes.append(int(M.shape[0]))
    return ConicData(sp.vstack(rows, format="csc"), np.concatenate(rhs), tuple(cones), tuple(names), tuple(sizes))


def _affine(M, n_vars: int) -> AffineMatrix:
    if isinstance(M, AffineMatrix):
        return M
    M = np.atleast_2d(np.asarray(M, dtype=float))
    return AffineMatrix(M, sp.csr_matrix((M.size, n_vars)))


class ConicLine:
    """Data affine in a parameter ``t``: ``A(t) = A(t1) + (t - t1) (A(t2) - A(t1)) / (t2 - t1)``, and ``b``.

    Exact (up to rounding) when every entry of the data is affine in ``t``; checked at construction by the
    cones agreeing.  Parameters: the data at two values ``t1 != t2``.
    """

    def __init__(self, at1: ConicData, at2: ConicData, t1: float, t2: float):
        if at1.names != at2.names or at1.sizes != at2.sizes or at1.A.shape != at2.A.shape:
            raise ValueError("the two data of a ConicLine must have the same cones")
        self.t1 = float(t1)
        self._A1, self._b1 = at1.A, at1.b
        self._dA = ((at2.A - at1.A) / (float(t2) - self.t1)).tocsc()
        self._db = (at2.b - at1.b) / (float(t2) - self.t1)
        self.cones, self.names, self.sizes = at1.cones, at1.names, at1.sizes

    def at(self, t: float) -> ConicData:
        """The data at ``t``."""
        s = float(t) - self.t1
        return ConicData((self._A1 + s * self._dA).tocsc(), self._b1 + s * self._db, self.cones, self.names,
                         self.sizes)
