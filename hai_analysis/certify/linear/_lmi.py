"""Bounded-real-lemma LMIs for the emulation constants ``gamma`` and ``L``.

Both LMIs are solved for the balanced, normalised realisation of
:func:`~hai_analysis.certify.linear._hinf.normalised_realisation` (``A = a T An T^-1``,
``B = b T Bn``, ``C = c Cn T^-1``, ``T`` the diagonal balancing of ``A``, ``a`` its
spectral radius), so the SDP sees numbers of order one whatever the units.  With ``gn = gamma a / (b c)`` and
``P = (c^2 / a) T^-T Pn T^-1`` the original bounded-real matrix is the congruence

    BRL(A, B, C, P, gamma) = S' BRL(An, Bn, Cn, Pn, gn) S,   S = diag(c T^-1, (c b / a) I),

so a strict solution in normalised coordinates is one in the original coordinates; the
margins are nevertheless recomputed from the original data (what :func:`verify` checks).
:func:`riccati_brl` gives a strict solution without an SDP (for loops too large for it,
and as a fallback); its margins are recomputed the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance, solve_continuous_are

from ._hinf import normalised_realisation
from ..core import FLOAT, SDP, Algebra, Bound, MatrixClaim, float_margins, sdp_constraints
from ..core._status import CertificateStatus, Margin, SolveOutcome, solve_problem

__all__ = ["brl_matrix", "closed_form_claims", "brl_claims", "l_bound_claim", "bounded_real_gamma", "certify_brl", "riccati_brl", "BRLResult", "balancing"]

#: Bound on lambda_max(P) (balanced, normalised coordinates) keeping the strict-feasibility SDP bounded.
P_MAX = 1e6
#: Strictness terms ``eps ||Cn||^2 I`` added to ``Cn'Cn`` in the Riccati construction, tried in turn.
RICCATI_EPS = (1e-8, 1e-6, 1e-4, 1e-2)


def balancing(A: np.ndarray) -> np.ndarray:
    """Diagonal similarity ``T`` (powers of 2) that balances ``A``: use ``T^-1 A T``."""
    _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
    return np.diag(scale)


def brl_matrix(A, B, C, P, gamma, alg: Algebra = FLOAT, gamma_sq=None):
    """``[[A'P + PA + C'C, PB], [B'P, -gamma^2 I]]`` (in ``alg``), claimed negative definite.

    ``gamma_sq`` replaces ``gamma^2`` (a decision variable of the search for the smallest ``gamma``).
    """
    A, B, C, P = (alg.mat(M) for M in (A, B, C, P))
    g2 = alg.num(gamma) * alg.num(gamma) if gamma_sq is None else alg.num(gamma_sq)
    return alg.block([[A.T @ P + P @ A + C.T @ C, P @ B], [B.T @ P, -(g2 * alg.eye(B.shape[1]))]])


def closed_form_claims(A, B, C, G, P, gamma, L, alg: Algebra = FLOAT) -> list[MatrixClaim]:
    """Every inequality of a closed-form certificate, stated once (in ``alg``).

    ``P > 0`` and the strict bounded-real inequality at ``gamma`` (so ``||G||_inf < gamma`` and the
    dissipation inequality of the emulation bound holds), and :func:`l_bound_claim`.
    """
    return [*brl_claims(A, B, C, P, gamma, alg), l_bound_claim(G, L, alg)]


def brl_claims(A, B, C, P, gamma, alg: Algebra = FLOAT, margin=None, gamma_sq=None) -> list[MatrixClaim]:
    """``P > 0`` and ``-BRL(P, gamma) > 0`` (in ``alg``); ``margin`` is the search's strictness term ``t`` (both
    claims ask ``>= t I`` there), ``gamma_sq`` a variable in place of ``gamma^2``."""
    P = alg.mat(P)
    n, m = A.shape[0], B.shape[1]
    strict = (None, None) if margin is None else (margin * np.eye(n), margin * np.eye(n + m))
    return [MatrixClaim("P > 0", P, strict[0]),
            MatrixClaim("-BRL(P, gamma) > 0", -brl_matrix(A, B, C, P, gamma, alg, gamma_sq), strict[1])]


def l_bound_claim(G, L, alg: Algebra = FLOAT) -> MatrixClaim:
    """``L^2 I - G'G > 0`` with ``G = C B K``: ``L > ||C B K||``, the growth rate of ``|e|`` (in ``alg``)."""
    G, Lq = alg.mat(G), alg.num(L)
    return MatrixClaim("L^2 I - (CBK)'(CBK) > 0", Lq * Lq * alg.eye(G.shape[1]) - G.T @ G)


def bounded_real_gamma(A, B, C) -> tuple[float | None, SolveOutcome]:
    """Smallest ``gamma`` with a ``P >= 0`` satisfying the (non-strict) bounded-real LMI.

    A cross-check of :func:`hinf_norm`; it is not a certificate (non-strict).
    The LMI is solved in balanced, normalised coordinates (module docstring)
    and the value scaled back by ``b c / a``.

    Examples
    --------
    >>> import numpy as np
    >>> acl = np.array([[0., 1.], [-1., -1.]]); bk = np.array([[0., 0.], [1., -4.]])
    >>> g, out = bounded_real_gamma(acl, bk, acl)
    >>> abs(g - 7.25616) < 1e-4
    True
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    _t, a, b, c, An, Bn, Cn = normalised_realisation(A, B, C)
    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    g2 = cp.Variable(nonneg=True)
    prob = cp.Problem(cp.Minimize(g2), sdp_constraints(brl_claims(An, Bn, Cn, P, None, SDP, gamma_sq=g2)))
    out = solve_problem(prob, "bounded-real LMI (gamma minimisation)")
    if out.status is not CertificateStatus.CERTIFIED:
        return None, out
    return float(np.sqrt(max(float(g2.value), 0.0)) * b * c / a), out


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

    Maximises ``t`` with ``BRL(Pn) <= -t I`` and ``Pn >= t I`` (balanced,
    normalised coordinates, ``Pn <= P_MAX I``), maps ``P`` back, and recomputes
    both margins in the original coordinates.  CERTIFIED only if the solve is
    optimal and both margins exceed the safety margin.
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    tvec, a, b, c, An, Bn, Cn = normalised_realisation(A, B, C)
    gn = float(gamma) * a / (b * c)
    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    bound = Bound("P <= P_MAX I", P_MAX * np.eye(n) - P)
    prob = cp.Problem(cp.Maximize(t), [*sdp_constraints([*brl_claims(An, Bn, Cn, P, gn, SDP, margin=t), bound]),
                                       t <= 1.0])
    out = solve_problem(prob, "bounded-real LMI")
    if out.status is not CertificateStatus.CERTIFIED:
        return BRLResult(out.status, out.reason, None, (), out.solve_time)
    Pn = 0.5 * (P.value + P.value.T)
    ti = 1.0 / tvec
    Porig = (c * c / a) * (Pn * ti[:, None] * ti[None, :])
    return _brl_result(A, B, C, gamma, 0.5 * (Porig + Porig.T), "bounded-real LMI", out.solve_time,
                       "bounded-real LMI: all margins hold")


def _brl_result(A, B, C, gamma, Porig, block: str, solve_time: float, ok_reason: str) -> BRLResult:
    """Recompute both margins of ``P`` in the original coordinates and decide."""
    if not np.all(np.isfinite(Porig)):
        return BRLResult(CertificateStatus.NUMERICAL_ERROR, f"{block}: P mapped back to the loop's coordinates "
                         "is not finite", None, (), solve_time)
    margins = float_margins(brl_claims(A, B, C, Porig, gamma))
    bad = [mg for mg in margins if not mg.ok]
    if bad:
        mg = bad[0]
        return BRLResult(CertificateStatus.NOT_CERTIFIED,
                         f"{block}: recomputed margin of '{mg.name}' is {mg.value:.3e}, "
                         f"needs > {mg.required:.3e}", Porig, margins, solve_time)
    return BRLResult(CertificateStatus.CERTIFIED, ok_reason, Porig, margins, solve_time)


def riccati_brl(A, B, C, gamma: float) -> BRLResult:
    """Strict bounded-real certificate at ``gamma`` from a Riccati equation (no SDP).

    In the balanced, normalised coordinates (module docstring, with ``b`` and ``c``
    rescaled so that ``gamma`` becomes 1) the stabilising solution ``X`` of

        An'X + X An + X Bn Bn' X + Cn'Cn + eps ||Cn||^2 I = 0

    (:func:`scipy.linalg.solve_continuous_are` with ``R = -I``) exists when ``gamma``
    exceeds the H-infinity norm of ``(An, Bn, [Cn; sqrt(eps) ||Cn|| I])``; then ``X > 0`` and
    the Schur complement of ``-BRL(X, 1)`` is ``eps ||Cn||^2 I > 0``.  ``eps`` runs through
    :data:`RICCATI_EPS` until the margins recomputed in the original coordinates hold.
    Cost ``O(n^3)``: the route for loops too large for the SDP, and a fallback of
    :func:`certify_brl`.
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    tvec, a, b, c, An, Bn, Cn = normalised_realisation(A, B, C)
    k = np.sqrt(float(gamma) * a / (b * c))
    if not (np.isfinite(k) and k > 0):
        return BRLResult(CertificateStatus.NUMERICAL_ERROR, f"Riccati bounded-real: gamma = {gamma!r} does not "
                         "normalise", None, (), 0.0)
    b, c, Bn, Cn = b * k, c * k, Bn / k, Cn / k
    n, m = A.shape[0], B.shape[1]
    ti = 1.0 / tvec
    cc = float(np.linalg.norm(Cn, 2)) ** 2
    last = BRLResult(CertificateStatus.NOT_CERTIFIED, "Riccati bounded-real: no eps tried", None, (), 0.0)
    for eps in RICCATI_EPS:
        block = f"bounded-real inequality from the Riccati equation (eps = {eps:g})"
        try:
            X = solve_continuous_are(An, Bn, Cn.T @ Cn + eps * cc * np.eye(n), -np.eye(m))
        except (np.linalg.LinAlgError, ValueError) as exc:
            last = BRLResult(CertificateStatus.NOT_CERTIFIED, f"{block}: no stabilising solution ({exc})", None,
                             (), 0.0)
            continue
        X = 0.5 * (X + X.T)
        Porig = (c * c / a) * (X * ti[:, None] * ti[None, :])
        last = _brl_result(A, B, C, gamma, 0.5 * (Porig + Porig.T), block, 0.0, f"{block}: all margins hold")
        if last.status is CertificateStatus.CERTIFIED:
            return last
    return last
