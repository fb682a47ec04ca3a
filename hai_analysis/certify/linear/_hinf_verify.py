"""A proved upper bound on the H-infinity norm: the bounded-real inequality at ``gamma``, checked exactly.

The Hamiltonian bisection of :mod:`._hinf` ends with an interval whose upper end is only as good as its
imaginary-axis test, and that test depends on rounding (on ill-conditioned loops, on the BLAS kernel:
two kernels gave upper ends 6e-8 apart on a 26-state loop).  :func:`verified_hinf_upper` turns such a
value into a proof.  It looks for ``Q`` with

    N(Q, gamma) = [[A'Q + Q A, Q B, gamma C'], [B'Q, -gamma^2 I, gamma D'], [gamma C, gamma D, -gamma^2 I]] < 0

(the strict bounded-real lemma, scaled by ``gamma``: with ``Q > 0`` it proves that ``A`` is Hurwitz and
``||C (sI - A)^-1 B + D||_inf < gamma``), and decides ``Q > 0`` and ``-N > 0`` on the **exact** rational
matrices built from the given floats with :func:`~hai_analysis.certify.core.verified_positive_definite`.
So the bound holds whatever the rounding of the search that produced it.

Candidate ``Q``: in the balanced, normalised coordinates of :mod:`._hinf` (every scale rounded to a power
of two, so that ``Q`` maps back to the loop's coordinates exactly), the stabilising solution ``X`` of the
Riccati equation of the bounded-real lemma with the strictness term ``eps I`` (``scipy``), refined by
Newton steps whose residual is computed exactly and whose iterates are kept exactly (a sum of floats):
on strongly non-normal loops the float solution's residual is far above ``eps``.  ``gamma`` climbs the
ladder ``upper (1 + delta)``, ``delta`` in :data:`HINF_VERIFY_INFLATIONS`, until the check passes;
well-conditioned loops pass at the first rung.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov, solve_triangular

from ._freqresp import sigma_max
from ..core._status import NumericalError
from ..core import ExactMatrix, verified_positive_definite

__all__ = ["HinfBound", "verified_hinf_upper", "HINF_VERIFY_INFLATIONS"]

#: Relative inflations ``delta`` of the bisection's upper end tried in turn (``gamma = upper (1 + delta)``).
HINF_VERIFY_INFLATIONS = (0.0, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0)
#: Strictness terms of the Riccati equation, as fractions of ``max(delta, HINF_VERIFY_MIN_DELTA)`` in units
#: of the normalised ``gamma^2 / ||(sI - A)^-1 B||_inf^2`` (so ``eps`` raises the norm by about that fraction).
HINF_VERIFY_EPS = (0.5, 0.05)
#: The ``delta`` used to size ``eps`` at the rung ``delta = 0``.
HINF_VERIFY_MIN_DELTA = 1e-11
#: Newton steps on the Riccati equation (exact residual); the iterate with the smallest residual is checked.
HINF_NEWTON_STEPS = 6
#: Iterative-refinement passes of each Newton step's Lyapunov solve (exact residual).
HINF_LYAPUNOV_PASSES = 2

#: What a verified bound states (stored with every closed-form certificate).
VERIFICATION = ("bounded-real inequality N(Q, gamma) < 0 and Q > 0 on the exact rational matrices of the "
                "given floats, proved by a verified Cholesky factorisation (Rump 2006)")


@dataclass(frozen=True)
class HinfBound:
    """A proved upper bound of ``||G||_inf`` and how it was obtained.

    Attributes
    ----------
    upper : float
        Proved: ``||G||_inf < upper`` and ``A`` is Hurwitz.
    lower : float
        Informational: the bisection's lower end, a ``sigma_max(G(j w))`` evaluated in floating point.
    bisection_upper : float
        Informational: the bisection's upper end before verification.
    inflation : float
        ``upper / bisection_upper - 1`` (0 when the bisection's value was proved as it is).
    margins : tuple of float
        Proved lower bounds of ``lambda_min`` of the equilibrated ``Q`` and ``-N`` (relative).
    attempts : int
        Rungs of the ``gamma`` ladder tried.
    method : str
        What was checked (:data:`VERIFICATION`).
    """

    upper: float
    lower: float
    bisection_upper: float
    inflation: float
    margins: tuple[float, float]
    attempts: int
    method: str = VERIFICATION

    def to_dict(self) -> dict:
        """JSON-ready record (stored in certificates as ``gamma_hinf_verification``)."""
        def num(v):
            return float(v) if math.isfinite(v) else None

        return {"upper": self.upper, "lower": self.lower, "bisection_upper": self.bisection_upper,
                "inflation": self.inflation, "margins": [num(v) for v in self.margins], "attempts": self.attempts,
                "method": self.method}


def _pow2(x: float) -> float:
    return 2.0 ** round(math.log2(x))


def _exps(v) -> list[int]:
    return [int(round(math.log2(x))) for x in v]


class _Normalised:
    """Balanced, normalised data with every scale a power of two (exact maps both ways)."""

    def __init__(self, A, B, C, D, gamma, balance):
        self.t = np.array([_pow2(x) for x in balance])
        Ab = A * (self.t[None, :] / self.t[:, None])
        Bb, Cb = B / self.t[:, None], C * self.t[None, :]
        self.a = _pow2(max(float(np.max(np.abs(np.linalg.eigvals(Ab)))), np.finfo(float).tiny))
        self.b = _pow2(max(float(np.linalg.norm(Bb, 2)), np.finfo(float).tiny))
        self.c = _pow2(max(float(np.linalg.norm(Cb, 2)), np.finfo(float).tiny))
        self.k = _pow2(math.sqrt(gamma * self.a / (self.b * self.c)))
        s = self.b * self.c * self.k**2 / self.a     # gamma = s gamma_n, D = s D_n
        self.s = s
        self.A, self.B, self.C, self.D = Ab / self.a, Bb / (self.b * self.k), Cb / (self.c * self.k), D / s
        self.gamma = gamma / s

    def q_original(self, X: ExactMatrix) -> ExactMatrix:
        """``Q = (c^2 k^2 / a) T^-1 X T^-1`` in the loop's coordinates (exact)."""
        w = [-e for e in _exps(self.t)]
        c, k, a = _exps([self.c, self.k, self.a])
        return X.diag_scaled(w, w).times_pow2(2 * c + 2 * k - a)


    def congruence(self, X: ExactMatrix) -> np.ndarray | None:
        """``V = F^-1 L^-T`` (floats) with ``X = L L'`` and ``Q = F X F``: ``V'QV`` is near the identity."""
        try:
            L = np.linalg.cholesky(X.to_float())
        except np.linalg.LinAlgError:
            return None
        Li = solve_triangular(L, np.eye(L.shape[0]), lower=True)
        c, k, a = _exps([self.c, self.k, self.a])
        f = np.array([2.0 ** (e - (2 * c + 2 * k - a) / 2.0) for e in _exps(self.t)])
        V = f[:, None] * Li.T
        return V if np.all(np.isfinite(V)) else None


def _riccati_residual(n: _Normalised, X: ExactMatrix, eps: float):
    """``A'X + XA + C'C + eps I + (XB + C'D) R^-1 (B'X + D'C)``, ``R = gamma^2 I - D'D`` (float, from exact parts)."""
    Ad, Bd, Cd, Dd = (ExactMatrix.from_float(M) for M in (n.A, n.B, n.C, n.D))
    lin = Ad.T @ X + X @ Ad + Cd.T @ Cd + ExactMatrix.identity(n.A.shape[0], eps)
    Nm = (X @ Bd + Cd.T @ Dd).to_float()
    R = n.gamma**2 * np.eye(n.B.shape[1]) - n.D.T @ n.D
    return lin.to_float() + Nm @ np.linalg.solve(R, Nm.T), Nm, R


def _candidate(n: _Normalised, eps: float) -> ExactMatrix | None:
    """Stabilising Riccati solution, refined by Newton steps with exact residuals (None if scipy finds none)."""
    m = n.B.shape[1]
    R = n.gamma**2 * np.eye(m) - n.D.T @ n.D
    dim = n.A.shape[0]
    try:
        X0 = solve_continuous_are(n.A, n.B, n.C.T @ n.C + eps * np.eye(dim), -R, s=n.C.T @ n.D)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X0)):
        return None
    X = ExactMatrix.from_float(0.5 * X0 + 0.5 * X0.T)
    best, best_res = X, math.inf
    for _ in range(HINF_NEWTON_STEPS):
        res, Nm, R = _riccati_residual(n, X, eps)
        size = float(np.linalg.norm(res))
        if not math.isfinite(size):
            break
        if size < best_res:
            best, best_res = X, size
        Acl = n.A + n.B @ np.linalg.solve(R, Nm.T)
        Ac = ExactMatrix.from_float(Acl)
        rhs = ExactMatrix.from_float(-res)
        step = None
        try:
            for _ in range(HINF_LYAPUNOV_PASSES):
                d = solve_continuous_lyapunov(Acl.T, rhs.to_float())
                if not np.all(np.isfinite(d)):
                    raise ValueError("non-finite Lyapunov solution")
                dd = ExactMatrix.from_float(0.5 * d + 0.5 * d.T)
                step = dd if step is None else step + dd
                rhs = rhs - (Ac.T @ dd + dd @ Ac)
        except (np.linalg.LinAlgError, ValueError):
            break
        X = (X + step).symmetric_part()
    return best


def _check(A, B, C, D, Q: ExactMatrix, gamma: float, V: np.ndarray | None = None):
    """Proofs of ``Q > 0`` and ``-N(Q, gamma) > 0`` on the exact matrices.

    With ``D = 0`` the second claim is decided on its Schur complement with respect to the ``gamma^2 I``
    blocks, times ``gamma^2`` (exact, and ``n`` rows instead of ``n + m + p``):
    ``gamma^2 (-(A'Q + QA) - C'C) - Q B B' Q > 0``.  With ``V`` (a float matrix) the proofs are of
    ``V'QV > 0`` and of the congruence of the claim by ``diag(V, I, I)``, computed exactly: each implies the
    claim (``S'MS > 0`` forces ``S`` nonsingular, then ``M > 0``), and in coordinates where ``Q`` is near the
    identity the margin stands far above the test's resolution.
    """
    n = A.shape[0]
    Ad, Bd, Cd, Dd = (ExactMatrix.from_float(M) for M in (A, B, C, D))
    m, p = B.shape[1], C.shape[0]
    Vd = ExactMatrix.from_float(V) if V is not None else ExactMatrix.identity(n)
    g = ExactMatrix.from_float(np.array([[gamma]]))
    gi, ge = int(g.ints[0, 0]), g.exp

    def times_gamma(M: ExactMatrix, power: int = 1) -> ExactMatrix:
        return ExactMatrix(M.ints * gi**power, M.exp + power * ge)

    QV = Q @ Vd if V is not None else Q
    AV = Ad @ Vd if V is not None else Ad
    CV = Cd @ Vd if V is not None else Cd
    top = AV.T @ QV
    lyap = top + top.T
    QVB = QV.T @ Bd
    pos_q = verified_positive_definite(Vd.T @ QV if V is not None else Q)
    if not np.any(D):
        claim = times_gamma(-(lyap + CV.T @ CV), 2) - QVB @ QVB.T
        return pos_q, verified_positive_definite(claim)
    gC, gD = times_gamma(CV), times_gamma(Dd)
    negN = ExactMatrix.block([[-lyap, -QVB, -gC.T],
                               [-QVB.T, times_gamma(ExactMatrix.identity(m), 2), -gD.T],
                               [-gC, -gD, times_gamma(ExactMatrix.identity(p), 2)]])
    return pos_q, verified_positive_definite(negN)


def _state_gain(n: _Normalised) -> float:
    """Estimate of ``||(sI - A)^-1 B||_inf`` (normalised data): sizes the strictness term."""
    dim, m = n.A.shape[0], n.B.shape[1]
    ev = np.linalg.eigvals(n.A)
    mod = np.abs(ev)
    w = np.concatenate([[0.0], np.logspace(np.log10(mod.min()) - 2.0, np.log10(mod.max()) + 1.0, 200),
                        mod, np.abs(ev.imag)])
    return max(float(np.max(sigma_max(n.A, n.B, np.eye(dim), np.zeros((dim, m)), w))), 1e-300)


def verified_hinf_upper(A, B, C, D, upper: float, lower: float, balance) -> HinfBound:
    """Prove ``||G||_inf < gamma`` for the smallest ``gamma = upper (1 + delta)`` of the ladder that passes.

    Parameters
    ----------
    A, B, C, D : ndarray
        The realisation (floats, taken exactly).
    upper, lower : float
        The bisection's interval (``lower`` is stored as information only).
    balance : ndarray
        Diagonal balancing of ``A`` (:func:`~hai_analysis.certify.linear._hinf.balance_diagonal`).

    Raises
    ------
    NumericalError
        No rung of :data:`HINF_VERIFY_INFLATIONS` could be proved.
    """
    attempts = 0
    last = "no rung tried"
    gain = None
    for delta in HINF_VERIFY_INFLATIONS:
        gamma = float(upper * (1.0 + delta))
        if not math.isfinite(gamma) or gamma <= 0:
            break
        n = _Normalised(A, B, C, D, gamma, balance)
        if gain is None:
            gain = _state_gain(n)
        for frac in HINF_VERIFY_EPS:
            attempts += 1
            eps = frac * max(delta, HINF_VERIFY_MIN_DELTA) * n.gamma**2 / gain**2
            X = _candidate(n, eps)
            if X is None:
                last = f"no stabilising Riccati solution at gamma = {gamma:.9g}"
                continue
            Q = n.q_original(X)
            pq, pn = _check(A, B, C, D, Q, gamma)
            if not (pq.proved and pn.proved):
                V = n.congruence(X)
                if V is not None:
                    pq, pn = _check(A, B, C, D, Q, gamma, V)
            if pq.proved and pn.proved:
                return HinfBound(gamma, float(lower), float(upper), gamma / upper - 1.0, (pq.margin, pn.margin),
                                 attempts)
            last = f"gamma = {gamma:.9g}: {'Q > 0' if not pq.proved else '-N(Q, gamma) > 0'} " \
                   f"{(pq if not pq.proved else pn).detail}"
    raise NumericalError(f"hinf_norm: no proved upper bound up to {HINF_VERIFY_INFLATIONS[-1] + 1:g} times the "
                         f"bisection's value ({attempts} attempts; last: {last})")
