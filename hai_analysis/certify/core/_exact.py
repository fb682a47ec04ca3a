"""Exact rational matrices of stored floats, and verified positive definiteness at any size.

Every finite float is a dyadic rational ``m 2^e``.  An :class:`ExactMatrix` holds a matrix of rationals
exactly as Python integers times one power of two over one positive odd denominator, so sums,
differences, products, transposes and multiples by rationals (``N / tau``) of stored floats are computed
**without rounding** at any size (the cost is that of ``n^3`` big-integer operations on one common
denominator, not of rational arithmetic entry by entry).

:func:`verified_positive_definite` then decides ``X > 0`` for such an exact ``X`` by the verified
Cholesky test of Rump (*Verification of positive definiteness*, BIT 46, 2006), on the exact matrix
equilibrated by powers of two and rounded once to floats:

    Let ``Y`` be the float rounding of ``S = D X D`` (``D`` a diagonal of powers of two, so ``S > 0`` iff
    ``X > 0``), ``|S - Y| <= E`` entrywise.  If the floating-point Cholesky factorisation of
    ``Y - c I`` (itself rounded) runs to completion with positive pivots, then

        lambda_min(S) >= c - gamma_{n+1} / (1 - gamma_{n+1}) tr(Y) - u max_i Y_ii - ||E||_F,

    ``u = 2^-53``, ``gamma_k = k u / (1 - k u)``.

Proof: Higham (*Accuracy and Stability of Numerical Algorithms*, Thm 10.3): a Cholesky factorisation
that runs to completion on a float matrix ``B`` gives ``R' R = B + F`` with
``|F| <= gamma_{n+1} |R'| |R|``, for any order of the inner products (and with fused multiply-adds).
``|| |R'||R| ||_2 <= ||R||_F^2 = tr(B + F) <= tr(B) + gamma_{n+1} ||R||_F^2`` gives
``||F||_2 <= gamma_{n+1}/(1 - gamma_{n+1}) tr(B)``, and ``tr(B) <= tr(Y)`` because ``B_ii = fl(Y_ii - c) <=
Y_ii``.  ``B = Y - c I + G`` with ``|G_ii| <= u Y_ii`` (the rounding of the shift), so
``S = R'R - F - G + c I + (S - Y)``.  Because the bound holds whatever the summation order, the test
gives the same guarantee under every BLAS kernel; the factorisation here is a plain column loop of
dot products in numpy (no blocked LAPACK routine is relied on).  Subnormal results add at most
``2^-1074`` per operation; :data:`UNDERFLOW_FLOOR` covers them.

So a pass is a proof about the exact matrix (the floats a certificate stores, combined exactly), and
the margin it reports, ``c`` minus that bound, is a **proved** lower bound on ``lambda_min(D X D)``.  When
the test cannot prove it (an indefinite matrix, or a margin below its resolution of about ``n^2 u``
after equilibration), the exact matrix is decided by fraction-free elimination on its integers
(:func:`integer_leading_minors_positive`, Sylvester's criterion), so the answer is exact at any margin
up to :data:`EXACT_LDL_MAX_ROWS` rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["ExactMatrix", "PDProof", "verified_positive_definite", "integer_leading_minors_positive", "UNIT_ROUNDOFF",
           "EXACT_LDL_MAX_ROWS"]

#: Unit roundoff of IEEE double precision (round to nearest).
UNIT_ROUNDOFF = 2.0 ** -53
#: Absolute term added to the test's bound for subnormal intermediate results (far below any shift used).
UNDERFLOW_FLOOR = 1e-290
#: Factor on the test's bound covering the rounding of the bound's own floating-point evaluation.
BOUND_SAFETY = 1.01
#: First shift tried, as a fraction of the estimated lambda_min (the larger shift proves a larger margin).
SHIFT_FRACTION = 0.5
#: Largest matrix decided by exact elimination when the floating-point test cannot prove it (cubic in the
#: size, on integers as long as the minors: about 1 s at 100 rows).
EXACT_LDL_MAX_ROWS = 400


def _odd_split(v: int) -> tuple[int, int]:
    """``v = odd * 2^k`` for ``v > 0``: returns ``(odd, k)``."""
    k = (v & -v).bit_length() - 1
    return v >> k, k


@dataclass(frozen=True)
class ExactMatrix:
    """The exact rational matrix ``ints * 2**exp / den`` (``ints`` a 2-D numpy array of Python integers,
    ``den`` a positive odd integer).

    Build it with :meth:`from_float` from stored floats; ``+``, ``-``, ``@``, unary ``-``, multiplication by
    an int, float or :class:`~fractions.Fraction`, :attr:`T`, :meth:`times_pow2`, :meth:`diag_scaled`,
    :meth:`block` and :meth:`symmetric_part` are exact.

    Examples
    --------
    >>> X = ExactMatrix.from_float([[0.1, 0.2], [0.2, 0.3]])
    >>> (X @ X).to_fractions()[0][0] == Fraction(0.1) ** 2 + Fraction(0.2) ** 2
    True
    >>> (Fraction(1, 3) * X).to_fractions()[1][1] == Fraction(0.3) / 3
    True
    """

    ints: np.ndarray
    exp: int
    den: int = 1

    @classmethod
    def from_float(cls, M) -> ExactMatrix:
        """Exact copy of a finite float matrix (1-D input is a column).  Raises ValueError on inf / nan."""
        A = np.asarray(M, dtype=float)
        if A.ndim == 1:
            A = A[:, None]
        if A.ndim != 2:
            raise ValueError(f"ExactMatrix: expected a matrix, got shape {A.shape}")
        if not np.all(np.isfinite(A)):
            raise ValueError("ExactMatrix: the matrix has a non-finite entry (inf or nan)")
        ratios = [float(v).as_integer_ratio() for v in A.ravel()]   # (m, 2^k): exact
        ks = [den.bit_length() - 1 for _, den in ratios]
        kmax = max(ks, default=0)
        ints = np.empty(A.size, dtype=object)
        for i, ((num, _), k) in enumerate(zip(ratios, ks)):
            ints[i] = num << (kmax - k)
        return cls(ints.reshape(A.shape), -kmax)

    @classmethod
    def zeros(cls, rows: int, cols: int) -> ExactMatrix:
        """The exact zero matrix."""
        z = np.empty((rows, cols), dtype=object)
        z.fill(0)
        return cls(z, 0)

    @classmethod
    def identity(cls, n: int, scale=1) -> ExactMatrix:
        """``scale * I`` exactly (``scale`` an int, float or Fraction)."""
        eye = np.empty((n, n), dtype=object)
        eye.fill(0)
        for i in range(n):
            eye[i, i] = 1
        return Fraction(scale) * cls(eye, 0)

    @property
    def shape(self) -> tuple[int, int]:
        """Rows and columns."""
        return self.ints.shape

    @property
    def T(self) -> ExactMatrix:
        """Transpose."""
        return ExactMatrix(self.ints.T.copy(), self.exp, self.den)

    def _aligned(self, other: ExactMatrix) -> tuple[np.ndarray, np.ndarray, int, int]:
        if self.shape != other.shape:
            raise ValueError(f"ExactMatrix: shapes {self.shape} and {other.shape} differ")
        e = min(self.exp, other.exp)
        a = self.ints if self.exp == e else self.ints * (1 << (self.exp - e))
        b = other.ints if other.exp == e else other.ints * (1 << (other.exp - e))
        if self.den == other.den:
            return a, b, e, self.den
        g = math.gcd(self.den, other.den)
        return a * (other.den // g), b * (self.den // g), e, self.den // g * other.den

    def __add__(self, other: ExactMatrix) -> ExactMatrix:
        a, b, e, d = self._aligned(other)
        return ExactMatrix(a + b, e, d)

    def __sub__(self, other: ExactMatrix) -> ExactMatrix:
        a, b, e, d = self._aligned(other)
        return ExactMatrix(a - b, e, d)

    def __neg__(self) -> ExactMatrix:
        return ExactMatrix(-self.ints, self.exp, self.den)

    def __matmul__(self, other: ExactMatrix) -> ExactMatrix:
        if self.shape[1] != other.shape[0]:
            raise ValueError(f"ExactMatrix: cannot multiply {self.shape} by {other.shape}")
        if self.shape[1] == 0:
            return ExactMatrix.zeros(self.shape[0], other.shape[1])
        return ExactMatrix(self.ints @ other.ints, self.exp + other.exp, self.den * other.den)

    def __mul__(self, scalar) -> ExactMatrix:
        """Product with an exact scalar (int, float or Fraction; a float is taken exactly)."""
        if isinstance(scalar, ExactMatrix):
            return NotImplemented
        q = Fraction(scalar)
        if q == 0:
            return ExactMatrix.zeros(*self.shape)
        odd, k = _odd_split(q.denominator)
        nodd, nk = _odd_split(abs(q.numerator))
        return ExactMatrix(self.ints * (nodd if q > 0 else -nodd), self.exp + nk - k, self.den * odd)

    __rmul__ = __mul__

    def __truediv__(self, scalar) -> ExactMatrix:
        """Quotient by a nonzero exact scalar."""
        return self * (1 / Fraction(scalar))

    def __getitem__(self, idx) -> ExactMatrix:
        """A 2-D sub-matrix (slices or index arrays that keep both dimensions)."""
        sub = self.ints[idx]
        if not isinstance(sub, np.ndarray) or sub.ndim != 2:
            raise IndexError("ExactMatrix: indexing must keep both dimensions (use slices)")
        return ExactMatrix(sub, self.exp, self.den)

    def times_pow2(self, k: int) -> ExactMatrix:
        """``2**k`` times the matrix (exact)."""
        return ExactMatrix(self.ints, self.exp + int(k), self.den)

    @classmethod
    def block(cls, rows: list[list[ExactMatrix]]) -> ExactMatrix:
        """Block matrix from a list of block rows (all blocks given, shapes compatible)."""
        e = min(b.exp for r in rows for b in r)
        d = 1
        for r in rows:
            for b in r:
                d = d // math.gcd(d, b.den) * b.den
        out = []
        for r in rows:
            out.append(np.hstack([(b.ints if b.exp == e else b.ints * (1 << (b.exp - e))) * (d // b.den)
                                  for b in r]))
        return cls(np.vstack(out), e, d)

    def diag_scaled(self, left, right) -> ExactMatrix:
        """``diag(2**left) X diag(2**right)`` (exact; ``left``, ``right`` integer exponents per row / column)."""
        left = [int(v) for v in left]
        right = [int(v) for v in right]
        if len(left) != self.shape[0] or len(right) != self.shape[1]:
            raise ValueError("ExactMatrix.diag_scaled: exponent vectors do not match the shape")
        if not left or not right:
            return self
        lo = min(left) + min(right)
        out = np.empty(self.shape, dtype=object)
        for i, li in enumerate(left):
            for j, rj in enumerate(right):
                out[i, j] = int(self.ints[i, j]) << (li + rj - lo)
        return ExactMatrix(out, self.exp + lo, self.den)

    def symmetric_part(self) -> ExactMatrix:
        """``(X + X') / 2`` (exact)."""
        return ExactMatrix(self.ints + self.ints.T, self.exp - 1, self.den)

    def is_symmetric(self) -> bool:
        """Whether the matrix is exactly symmetric."""
        return self.shape[0] == self.shape[1] and bool(np.all(self.ints == self.ints.T))

    def to_fractions(self) -> list[list[Fraction]]:
        """The exact entries as :class:`fractions.Fraction` (rows)."""
        s = Fraction(2) ** self.exp / self.den
        return [[Fraction(int(v)) * s for v in row] for row in self.ints]

    def to_float(self) -> np.ndarray:
        """Entries rounded to the nearest float (``inf`` where they overflow)."""
        out = np.empty(self.shape, dtype=float)
        for idx in np.ndindex(self.shape):
            out[idx] = _round(int(self.ints[idx]), self.exp, self.den)
        return out

    def sign_of(self, i: int, j: int) -> int:
        """Exact sign of entry ``(i, j)``."""
        v = int(self.ints[i, j])
        return (v > 0) - (v < 0)


def _round(m: int, e: int, d: int = 1) -> float:
    """``m 2^e / d`` rounded to the nearest float (Python's int true division is correctly rounded)."""
    try:
        return (m << e) / d if e >= 0 else m / (d << -e)
    except OverflowError:
        return math.copysign(math.inf, m)


@dataclass(frozen=True)
class PDProof:
    """Outcome of :func:`verified_positive_definite`.

    ``proved`` is True only when the test proved ``X > 0``; then ``margin`` is a proved lower bound on
    ``lambda_min(D X D)`` (``D`` the diagonal of powers of two in ``scaling``, chosen so that ``D X D``
    has a diagonal near one: the margin is relative).  ``detail`` says what was checked or why the proof
    failed (a non-positive diagonal entry, an asymmetric entry, a 2x2 minor, the pivot of the failed
    factorisation).
    """

    proved: bool
    margin: float
    detail: str
    scaling: tuple[int, ...] = ()


def _cholesky_completes(B: np.ndarray) -> tuple[bool, int]:
    """Plain floating-point Cholesky (column loop of dot products): (ran to completion with positive pivots, pivot)."""
    n = B.shape[0]
    R = np.zeros_like(B)
    with np.errstate(all="ignore"):
        for j in range(n):
            piv = B[j, j] - float(R[:j, j] @ R[:j, j])
            if not (piv > 0.0 and math.isfinite(piv)):
                return False, j
            r = math.sqrt(piv)
            R[j, j] = r
            if j + 1 < n:
                row = (B[j, j + 1:] - R[:j, j] @ R[:j, j + 1:]) / r
                if not np.all(np.isfinite(row)):
                    return False, j
                R[j, j + 1:] = row
    return True, n


def verified_positive_definite(X: ExactMatrix) -> PDProof:
    """Prove ``X > 0`` for an exact symmetric matrix, or say why it could not (module docstring).

    Parameters
    ----------
    X : ExactMatrix
        Exactly symmetric (asymmetry is reported, not symmetrised: take :meth:`ExactMatrix.symmetric_part`
        for a quadratic-form claim).

    Returns
    -------
    PDProof

    Examples
    --------
    >>> verified_positive_definite(ExactMatrix.from_float([[2.0, 1.0], [1.0, 2.0]])).proved
    True
    >>> verified_positive_definite(ExactMatrix.from_float([[1.0, 2.0], [2.0, 1.0]])).proved
    False
    """
    n = X.shape[0]
    if X.shape != (n, n):
        return PDProof(False, -math.inf, f"not square: shape {X.shape}")
    if n == 0:
        return PDProof(True, math.inf, "empty matrix")
    if not X.is_symmetric():
        i, j = map(int, np.argwhere(X.ints != X.ints.T)[0])
        return PDProof(False, -math.inf, f"entry ({i},{j}) != ({j},{i}): not exactly symmetric")
    diag = [int(X.ints[i, i]) for i in range(n)]
    for i, d in enumerate(diag):
        if d <= 0:
            return PDProof(False, -math.inf, f"diagonal entry {i} is {'zero' if d == 0 else 'negative'}")
    # powers of two k_i with 2^(2 k_i) X_ii within a factor 4 of one: the equilibrated diagonal is near one
    k = [-((d.bit_length() + X.exp - X.den.bit_length() + 1) // 2) for d in diag]
    S = X.diag_scaled(k, k)
    # S > 0 needs |S_ij| < sqrt(S_ii S_jj) < 2: an entry that overflows breaks a 2x2 minor
    Y = S.to_float()
    if not np.all(np.isfinite(Y)):
        i, j = map(int, np.argwhere(~np.isfinite(Y))[0])
        return PDProof(False, -math.inf, f"2x2 minor ({i},{j}) is not positive (entry far above the diagonal)",
                       tuple(k))
    u = UNIT_ROUNDOFF
    g = (n + 1) * u / (1.0 - (n + 1) * u)
    with np.errstate(over="ignore", invalid="ignore"):     # huge entries: the bound is inf, refused below
        trace = float(np.sum(np.diag(Y))) * (1.0 + 2.0 * n * u)
        err = u * float(np.linalg.norm(Y)) + n * 2.0**-1074          # ||S - Y||_F (rounding to nearest)
        bound = BOUND_SAFETY * (g / (1.0 - g) * trace + u * float(np.max(np.diag(Y))) + err) + UNDERFLOW_FLOOR
    if not math.isfinite(bound):
        return PDProof(False, -math.inf, "not proved: the equilibrated matrix is too large for the floating-point test "
                       "(its error bound is not finite)", tuple(k))
    try:
        est = float(np.linalg.eigvalsh(Y)[0])
    except np.linalg.LinAlgError:
        est = -math.inf
    shifts_c = [SHIFT_FRACTION * est] if est * SHIFT_FRACTION > 2.0 * bound else []
    shifts_c.append(2.0 * bound)
    for c in shifts_c:
        B = Y - c * np.eye(n)
        ok, piv = _cholesky_completes(B)
        if ok:
            return PDProof(True, c - bound, f"verified Cholesky of D X D - c I (c = {c:.3e}, n = {n}): "
                           f"lambda_min(D X D) >= {c - bound:.3e}", tuple(k))
    # below the floating-point test's resolution: decide exactly
    if n > EXACT_LDL_MAX_ROWS:
        return PDProof(False, est, f"not proved: the verified Cholesky of D X D - c I fails at pivot {piv} "
                       f"(c = {2.0 * bound:.3e}; estimated lambda_min(D X D) = {est:.3e}) and {n} rows exceed the "
                       f"exact elimination's limit of {EXACT_LDL_MAX_ROWS}", tuple(k))
    ok, piv = integer_leading_minors_positive(S.ints)
    if ok:
        return PDProof(True, 0.0, f"exact fraction-free elimination (n = {n}): every leading principal minor is "
                       f"positive (margin below the floating-point test's resolution: estimated lambda_min(D X D) "
                       f"= {est:.3e})", tuple(k))
    return PDProof(False, est, f"not positive definite: leading principal minor {piv + 1} is not positive "
                   f"(exact fraction-free elimination, n = {n}; estimated lambda_min(D X D) = {est:.3e})", tuple(k))


def integer_leading_minors_positive(M) -> tuple[bool, int]:
    """Are all leading principal minors of the integer matrix ``M`` positive?  ``(answer, first failing index)``.

    Bareiss's fraction-free elimination: after step ``k`` the pivot is the ``(k+1)``-th leading principal
    minor, and every division is exact, so the integers stay as small as the minors (no rational blow-up).
    For a symmetric ``M`` this is Sylvester's criterion for ``M > 0``.
    """
    A = [[int(v) for v in row] for row in np.asarray(M, dtype=object)]
    n = len(A)
    prev = 1
    for k in range(n):
        piv = A[k][k]
        if piv <= 0:
            return False, k
        rk = A[k]
        for i in range(k + 1, n):
            ri = A[i]
            aik = ri[k]
            for j in range(k + 1, n):
                ri[j] = (ri[j] * piv - aik * rk[j]) // prev
        prev = piv
    return True, n
