"""Exact positive-definiteness checks in rational arithmetic (no solver, no rounding)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = ["to_fractions", "exact_positive_definite", "frac_matmul", "frac_T", "frac_add", "frac_scale"]

#: Matrices larger than this are checked by eigenvalues only.
RATIONAL_MAX_DIM = 16


def to_fractions(M) -> list[list[Fraction]]:
    """Exact rational copy of a float matrix (every float is a dyadic rational)."""
    return [[Fraction(float(v)) for v in row] for row in np.atleast_2d(np.asarray(M, dtype=float))]


def frac_T(M):
    """Transpose of a matrix of Fractions (list of rows)."""
    return [list(col) for col in zip(*M)]


def frac_matmul(X, Y):
    """Exact product of two matrices of Fractions."""
    Yt = frac_T(Y)
    return [[sum((a * b for a, b in zip(row, col)), Fraction(0)) for col in Yt] for row in X]


def frac_add(X, Y, alpha: Fraction = Fraction(1)):
    """``X + alpha Y``."""
    return [[a + alpha * b for a, b in zip(r, s)] for r, s in zip(X, Y)]


def frac_scale(X, alpha: Fraction):
    """``alpha * X`` for a matrix of Fractions."""
    return [[alpha * a for a in r] for r in X]


def _show(x: Fraction) -> str:
    """A rational for a message: as a float where it fits, else its sign and order of magnitude."""
    try:
        return f"{float(x):.6g}"
    except OverflowError:
        digits = len(str(abs(x.numerator))) - len(str(x.denominator))
        return f"{'-' if x < 0 else ''}~1e{digits}"


def exact_positive_definite(M) -> tuple[bool, str]:
    """Is the (exactly symmetric) rational matrix ``M`` positive definite?

    Symmetric Gaussian elimination (LDL' without pivoting): ``M > 0`` iff
    every pivot is positive (equivalent to Sylvester's criterion).  Returns
    ``(ok, witness)`` where the witness names the first non-positive pivot
    or an asymmetric entry.

    Examples
    --------
    >>> from fractions import Fraction as Fr
    >>> exact_positive_definite([[Fr(2), Fr(1)], [Fr(1), Fr(2)]])[0]
    True
    >>> exact_positive_definite([[Fr(1), Fr(2)], [Fr(2), Fr(1)]])
    (False, 'pivot 1 = -3 <= 0')
    """
    n = len(M)
    A = [list(r) for r in M]
    for i in range(n):
        for j in range(i + 1, n):
            if A[i][j] != A[j][i]:
                return False, f"entry ({i},{j}) != ({j},{i}): matrix not exactly symmetric"
    for k in range(n):
        piv = A[k][k]
        if piv <= 0:
            return False, f"pivot {k} = {_show(piv)} <= 0"
        for i in range(k + 1, n):
            if A[i][k] == 0:
                continue
            f = A[i][k] / piv
            row_k = A[k]
            row_i = A[i]
            for j in range(k + 1, n):
                row_i[j] -= f * row_k[j]
            row_i[k] = Fraction(0)
    return True, "all pivots > 0"
