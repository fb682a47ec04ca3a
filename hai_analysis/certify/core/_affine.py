"""Affine matrices of a decision vector: the fourth algebra of claims, for SDPs assembled without cvxpy.

An :class:`AffineMatrix` is ``M(x) = C + sum_l x_l M_l`` for a decision vector ``x`` of length ``n_vars``,
stored as the constant ``C`` (dense, ``r x c``) and the sparse map ``vec(M(x)) - vec(C) = G x``
(column-major ``vec``, ``G`` of shape ``(r c, n_vars)``).  Sums, products with constant matrices on either
side, scalar multiples, transposes and block matrices stay affine and exact in structure, so a method's
claim function (:mod:`._claims`), called with :data:`AFFINE` and :meth:`AffineMatrix.variable` in place of
its unknowns, gives the data of its SDP directly (:func:`~._conic.conic_data`): the claims that the
recheck and the exact verifier read are the constraints the solver sees, with no second statement.

Products of two affine matrices are not affine and are refused.
"""

from __future__ import annotations

from numbers import Real

import numpy as np
import scipy.sparse as sp

from ._claims import Algebra

__all__ = ["AffineMatrix", "AFFINE"]


class AffineMatrix:
    """``C + sum_l x_l M_l`` (module docstring); build unknowns with :meth:`variable` or :meth:`scalar`.

    Parameters
    ----------
    const : array_like, shape (r, c)
        The constant part ``C``.
    coef : scipy.sparse matrix, shape (r c, n_vars)
        ``vec(M(x) - C) = coef @ x`` (column-major ``vec``).
    """

    __array_ufunc__ = None          # numpy defers ``ndarray + AffineMatrix`` etc. to the reflected methods

    def __init__(self, const, coef):
        self.const = np.atleast_2d(np.asarray(const, dtype=float))
        self.coef = sp.csr_matrix(coef)
        if self.coef.shape[0] != self.const.size:
            raise ValueError(f"coef has {self.coef.shape[0]} rows for a {self.const.shape} matrix")

    # -- construction ---------------------------------------------------------------------------------------
    @classmethod
    def variable(cls, expand, shape: tuple[int, int]) -> "AffineMatrix":
        """The matrix ``X`` with ``vec(X) = expand @ x`` (``expand`` sparse, ``(r c, n_vars)``)."""
        return cls(np.zeros(shape), expand)

    @classmethod
    def scalar(cls, index: int, n_vars: int, scale: float = 1.0) -> "AffineMatrix":
        """The ``1 x 1`` affine scalar ``scale * x[index]``."""
        return cls(np.zeros((1, 1)), sp.csr_matrix(([float(scale)], ([0], [int(index)])), shape=(1, n_vars)))

    @property
    def shape(self) -> tuple[int, int]:
        return self.const.shape

    @property
    def n_vars(self) -> int:
        return self.coef.shape[1]

    def _like(self, other) -> "AffineMatrix":
        if isinstance(other, AffineMatrix):
            if other.n_vars != self.n_vars:
                raise ValueError(f"affine matrices of {self.n_vars} and {other.n_vars} variables")
            return other
        c = np.asarray(other, dtype=float)
        if c.ndim == 0:
            c = np.full(self.shape, float(c))
        return AffineMatrix(c, sp.csr_matrix((c.size, self.n_vars)))

    # -- arithmetic -----------------------------------------------------------------------------------------
    def __add__(self, other):
        o = self._like(other)
        return AffineMatrix(self.const + o.const, self.coef + o.coef)

    __radd__ = __add__

    def __neg__(self):
        return AffineMatrix(-self.const, -self.coef)

    def __sub__(self, other):
        return self + (-self._like(other))

    def __rsub__(self, other):
        return self._like(other) + (-self)

    def __mul__(self, s):
        if isinstance(s, AffineMatrix):
            if s.shape != (1, 1) or s.coef.nnz:
                raise TypeError("a product of two affine matrices is not affine")
            s = float(s.const[0, 0])
        if not isinstance(s, (Real, np.floating)):
            raise TypeError(f"an affine matrix is multiplied by numbers only; got {type(s).__name__}")
        return AffineMatrix(float(s) * self.const, float(s) * self.coef)

    __rmul__ = __mul__

    def __truediv__(self, s):
        return self * (1.0 / float(s))

    def __matmul__(self, M):
        if isinstance(M, AffineMatrix):
            raise TypeError("a product of two affine matrices is not affine")
        M = np.asarray(M, dtype=float)                     # vec(X M) = (M' kron I_r) vec(X)
        return AffineMatrix(self.const @ M, sp.kron(sp.csr_matrix(M.T), sp.identity(self.shape[0])) @ self.coef)

    def __rmatmul__(self, M):
        M = np.asarray(M, dtype=float)                     # vec(M X) = (I_c kron M) vec(X)
        return AffineMatrix(M @ self.const, sp.kron(sp.identity(self.shape[1]), sp.csr_matrix(M)) @ self.coef)

    @property
    def T(self) -> "AffineMatrix":
        r, c = self.shape
        i, j = np.meshgrid(np.arange(c), np.arange(r), indexing="ij")   # entry (i, j) of X' is X[j, i]
        src = (j + i * r).reshape(-1, order="F")
        return AffineMatrix(self.const.T, self.coef[src])

    def value(self, x) -> np.ndarray:
        """``M(x)`` for a numeric ``x``."""
        return self.const + (self.coef @ np.asarray(x, dtype=float)).reshape(self.shape, order="F")


def _block(rows) -> AffineMatrix:
    """Block matrix of affine and constant blocks (at least one affine)."""
    n_vars = next(b.n_vars for r in rows for b in r if isinstance(b, AffineMatrix))
    proto = AffineMatrix(np.zeros((1, 1)), sp.csr_matrix((1, n_vars)))
    blocks = [[proto._like(b) for b in r] for r in rows]
    heights = [r[0].shape[0] for r in blocks]
    widths = [b.shape[1] for b in blocks[0]]
    R, C = sum(heights), sum(widths)
    const = np.block([[b.const for b in r] for r in blocks])
    targets, coefs = [], []
    r0 = 0
    for r, h in zip(blocks, heights):
        c0 = 0
        for b, w in zip(r, widths):
            if b.shape != (h, w):
                raise ValueError(f"block of shape {b.shape} where ({h}, {w}) was expected")
            i, j = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
            targets.append(((r0 + i) + (c0 + j) * R).reshape(-1, order="F"))
            coefs.append(b.coef)
            c0 += w
        r0 += h
    idx = np.concatenate(targets)
    place = sp.csr_matrix((np.ones(idx.size), (idx, np.arange(idx.size))), shape=(R * C, idx.size))
    return AffineMatrix(const, place @ sp.vstack(coefs, format="csr"))


class _AffineAlgebra(Algebra):
    name = "affine"

    def num(self, x):
        return x if isinstance(x, AffineMatrix) else float(x)

    def mat(self, M):
        return M if isinstance(M, AffineMatrix) else np.asarray(M, dtype=float)

    def eye(self, n: int, scale=1.0):
        if not isinstance(scale, AffineMatrix):
            return float(scale) * np.eye(n)
        if scale.shape != (1, 1):
            raise ValueError(f"scale must be a 1 x 1 affine scalar; got shape {scale.shape}")
        vec_eye = sp.csr_matrix(np.eye(n).reshape(-1, 1, order="F"))
        return AffineMatrix(float(scale.const[0, 0]) * np.eye(n), vec_eye @ scale.coef)

    def block(self, rows):
        if any(isinstance(b, AffineMatrix) for r in rows for b in r):
            return _block(rows)
        return np.block(rows)

    def sym(self, M):
        return 0.5 * (M + M.T)


#: Affine matrices of a decision vector (:class:`AffineMatrix`).
AFFINE = _AffineAlgebra()
