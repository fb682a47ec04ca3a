"""Bounded-real-lemma LMIs for the emulation constants ``gamma`` and ``L``."""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance

from ._status import CertificateStatus, Margin, SolveOutcome, margin_of, solve_problem

__all__ = ["brl_matrix", "bounded_real_gamma", "certify_brl", "BRLResult", "balancing"]

#: Bound on lambda_max(P) (balanced coordinates) keeping the strict-feasibility SDP bounded.
P_MAX = 1e6


def balancing(A: np.ndarray) -> np.ndarray:
    """Diagonal similarity ``T`` (powers of 2) that balances ``A``: use ``T^-1 A T``."""
    _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
    return np.diag(scale)


def brl_matrix(A, B, C, P, gamma) -> np.ndarray:
    """``[[A'P + PA + C'C, PB], [B'P, -gamma^2 I]]`` (numpy), claimed negative definite."""
    top = np.hstack([A.T @ P + P @ A + C.T @ C, P @ B])
    bot = np.hstack([B.T @ P, -gamma**2 * np.eye(B.shape[1])])
    return np.vstack([top, bot])


def _brl_expr(A, B, C, P, g2):
    m = B.shape[1]
    return cp.bmat([[A.T @ P + P @ A + C.T @ C, P @ B], [B.T @ P, -g2 * np.eye(m)]])


def bounded_real_gamma(A, B, C) -> tuple[float | None, SolveOutcome]:
    """Smallest ``gamma`` with a ``P >= 0`` satisfying the (non-strict) bounded-real LMI.

    A cross-check of :func:`hinf_norm`; it is not a certificate (non-strict).
    The LMI is solved in balanced coordinates (``T^-1 A T``, ``T^-1 B``, ``C T``).

    Examples
    --------
    >>> import numpy as np
    >>> acl = np.array([[0., 1.], [-1., -1.]]); bk = np.array([[0., 0.], [1., -4.]])
    >>> g, out = bounded_real_gamma(acl, bk, acl)
    >>> abs(g - 7.25616) < 1e-4
    True
    """
    T = balancing(A)
    Ti = np.linalg.inv(T)
    Ab, Bb, Cb = Ti @ A @ T, Ti @ B, C @ T
    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    g2 = cp.Variable(nonneg=True)
    M = _brl_expr(Ab, Bb, Cb, P, g2)
    prob = cp.Problem(cp.Minimize(g2), [P >> 0, 0.5 * (M + M.T) << 0])
    out = solve_problem(prob, "bounded-real LMI (gamma minimisation)")
    if out.status is not CertificateStatus.CERTIFIED:
        return None, out
    return float(np.sqrt(g2.value)), out


@dataclass(frozen=True)
class BRLResult:
    """Strict bounded-real certificate at a fixed ``gamma``: ``P`` in original coordinates."""

    status: CertificateStatus
    reason: str
    P: np.ndarray | None
    margins: tuple[Margin, ...]
    solve_time: float


def certify_brl(A, B, C, gamma: float) -> BRLResult:
    """Find ``P > 0`` with the strict bounded-real LMI at ``gamma`` and recheck it with numpy.

    Maximises ``t`` with ``BRL(P) <= -t I`` and ``P >= t I`` (balanced
    coordinates, ``P <= P_MAX I``), maps ``P`` back, and recomputes both
    margins in the original coordinates.  CERTIFIED only if the solve is
    optimal and both margins exceed the safety margin.
    """
    T = balancing(A)
    Ti = np.linalg.inv(T)
    Ab, Bb, Cb = Ti @ A @ T, Ti @ B, C @ T
    n, m = A.shape[0], B.shape[1]
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    M = _brl_expr(Ab, Bb, Cb, P, gamma**2)
    prob = cp.Problem(cp.Maximize(t), [P >> t * np.eye(n), P << P_MAX * np.eye(n),
                                       0.5 * (M + M.T) << -t * np.eye(n + m), t <= 1.0])
    out = solve_problem(prob, "bounded-real LMI")
    if out.status is not CertificateStatus.CERTIFIED:
        return BRLResult(out.status, out.reason, None, (), out.solve_time)
    Pb = 0.5 * (P.value + P.value.T)
    Porig = Ti.T @ Pb @ Ti
    Porig = 0.5 * (Porig + Porig.T)
    margins = (margin_of("P > 0", Porig), margin_of("-BRL(P, gamma) > 0", -brl_matrix(A, B, C, Porig, gamma)))
    bad = [mg for mg in margins if not mg.ok]
    if bad:
        mg = bad[0]
        return BRLResult(CertificateStatus.NOT_CERTIFIED,
                         f"bounded-real LMI: recomputed margin of '{mg.name}' is {mg.value:.3e}, "
                         f"needs > {mg.required:.3e}", Porig, margins, out.solve_time)
    return BRLResult(CertificateStatus.CERTIFIED, "bounded-real LMI: all margins hold", Porig, margins,
                     out.solve_time)
