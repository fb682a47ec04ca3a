"""Small-gain certificate for two linear(ised) blocks, each with its own event-triggered sampler.

Blocks ``i in {p, c}`` with ``xi_i = [x_i; e_i]`` flow as

    xi_i' = F_i xi_i + N_i xi_j + sum_k E_ik v_ik,     |v_ik| <= delta_ik |G_ik [xi_i; xi_j]|

(``v_ik``: norm-bounded remainders of a nonlinearity on the certificate's
region) and jump at their own sampler as ``xi_i+ = J_i xi_i`` (the error is
reset); the other sampler's jump leaves ``xi_i`` alone.

Per block, ``V_i(q_i) = xi_i' P_i(min(eta_i, tau_i)) xi_i`` with ``P_i``
piecewise linear on a grid of ``[0, tau_i]`` and the LMIs (S-procedure
multipliers ``lambda_ik >= 0``)

    [[P' + F'P + PF + a P + S_ii,  P N + S_ij,          P E],
     [.,                         -beta I + S_jj,        0  ],
     [.,                          .,          -diag(lambda)]]  <= 0,   S = sum lambda delta^2 G'G,

at both ends of every segment (affine in ``eta`` on a segment, so they hold on
the whole segment), ``P_k >= I`` (so ``|xi_i|^2 <= V_i``) and
``P(eta_k) - J'P(0)J > 0`` for ``k >= 1`` (a sample at any ``eta in (0, tau]``
does not increase ``V_i``).  Hence, for ``eta_i <= tau_i``,

    V_i' <= -a_i V_i + beta_i |xi_j|^2 <= -a_i V_i + (beta_i / mu_j) V_j,    mu_j = min_k lambda_min(P_j,k).

For ``eta_i >= tau_i`` (``P`` frozen at ``P(tau)``) the sampler's trigger is
``xi_i' Gamma_i xi_i >= 0`` with ``Gamma_i`` the Schur complement of the frozen
LMI in ``(xi_j, v)``: while it does not fire the same inequality holds.  The
gains are linear, ``chi_p(s) = c_p s``, ``c_p = (1 + SMALL_GAIN_SLACK) beta_p /
(a_p mu_c)`` (and symmetrically); ``V_p >= chi_p(V_c)`` then implies
``V_p' <= -a_p (SMALL_GAIN_SLACK / (1 + SMALL_GAIN_SLACK)) V_p``.  The
small-gain condition is ``c_p c_c < 1``; ``rho(s) = sqrt(c_p / c_c) s`` lies
strictly between ``chi_p`` and ``chi_c^{-1}``, and ``U = max(V_p, rho(V_c))``
is the closed loop's Lyapunov function (Liberzon–Nesic–Teel 2014), valid for
every ``tau_p <= tau_p*``, ``tau_c <= tau_c*``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import cvxpy as cp
import numpy as np

from .._errors import ModelDimensionError, ParameterError
from .core import (EXACT, FLOAT, SDP, Algebra, ExactMatrix, MatrixClaim, ScalarClaim, exact_proofs, float_margins,
                   sdp_constraints)
from .core._status import BLOCK_RETRY_SETTINGS, CertificateStatus, Margin, attempts_note, solve_problem
from ._smallgain import LinearSmallGain

__all__ = ["UncertainInput", "LinearBlock", "BlockSolution", "solve_block", "best_block", "SmallGainResult",
           "small_gain", "block_margins", "block_claims", "block_proofs", "trigger_form", "GRID_SEGMENTS", "DECAY_RATES", "SMALL_GAIN_SLACK"]

#: Segments of the piecewise-linear P(eta) grid on [0, tau].
GRID_SEGMENTS = 8
#: Decay rates a tried per block (relative to the spectral radius of the block's F, at least 1).
DECAY_RATES = (0.05, 0.2, 0.5, 1.0)
#: Relative slack of the linear gains (chi = (1 + slack) beta / (a mu)).
SMALL_GAIN_SLACK = 0.01
#: Strictness of the jump LMIs: P(eta_k) - J'P(0)J >= JUMP_MARGIN (k/N) I.
JUMP_MARGIN = 1e-4
#: Strictness of the flow LMIs (<= -FLOW_MARGIN I).
FLOW_MARGIN = 1e-6
#: The solver is asked for P_k >= (1 + PD_MARGIN) I; the recheck demands P_k - I > 0.
PD_MARGIN = 1e-6
#: A solver's multiplier may come back this far below zero (its feasibility tolerance); it is then clipped to
#: zero and every inequality is rechecked with the clipped value.  Further below, the solve is not believed.
MULTIPLIER_SIGN_TOL = 1e-7


@dataclass(frozen=True)
class UncertainInput:
    """A norm-bounded remainder ``v`` entering block ``i`` as ``E v`` with ``|v| <= delta |G [xi_i; xi_j]|``."""

    name: str
    E: np.ndarray
    G: np.ndarray
    delta: float


@dataclass(frozen=True)
class LinearBlock:
    """One block: flow ``F``, coupling ``N`` from the other block, reset ``J`` (diagonal 0/1).

    ``decoupled`` lists states whose off-diagonal entries in every ``P_k`` are
    forced to zero (e.g. a representative of an isotropic, decoupled mode,
    so that the lifted Lyapunov function is the same in every such direction).
    """

    name: str
    F: np.ndarray
    N: np.ndarray
    J: np.ndarray
    state_names: tuple[str, ...]
    uncertain: tuple[UncertainInput, ...] = ()
    decoupled: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        n = self.F.shape[0]
        if self.F.shape != (n, n) or self.J.shape != (n, n) or self.N.shape[0] != n:
            raise ModelDimensionError(f"block '{self.name}': F, J must be {n}x{n} and N must have {n} rows")
        d = np.diag(self.J)
        if not (np.allclose(self.J, np.diag(d)) and np.all(np.isin(d, (0.0, 1.0)))):
            raise ModelDimensionError(f"block '{self.name}': J must be diagonal with 0 (reset) and 1 (kept)")
        for u in self.uncertain:
            if u.E.shape[0] != n or u.G.shape[1] != n + self.N.shape[1] or not u.delta >= 0:
                raise ModelDimensionError(f"uncertain input '{u.name}' of block '{self.name}' has wrong shapes")

    @property
    def n(self) -> int:
        """Dimension of ``xi_i``."""
        return self.F.shape[0]

    @property
    def n_other(self) -> int:
        """Dimension of the other block's ``xi_j``."""
        return self.N.shape[1]

    @property
    def reset(self) -> np.ndarray:
        """Boolean mask of the components a sample resets."""
        return np.diag(self.J) == 0.0


@dataclass(frozen=True)
class BlockSolution:
    """Result of the LMIs of one block at one ``tau`` and decay rate ``a``."""

    block: str
    status: CertificateStatus
    reason: str
    tau: float
    a: float
    beta: float | None = None
    P: tuple[np.ndarray, ...] | None = None
    lam: tuple[float, ...] = ()
    margins: tuple[Margin, ...] = ()
    solve_time: float = 0.0

    @property
    def mu(self) -> float:
        """``min_k lambda_min(P_k)`` (lower sandwich constant)."""
        return float(min(np.linalg.eigvalsh(Pk)[0] for Pk in self.P))

    @property
    def nu(self) -> float:
        """``max_k lambda_max(P_k)`` (upper sandwich constant)."""
        return float(max(np.linalg.eigvalsh(Pk)[-1] for Pk in self.P))

    @property
    def gain(self) -> float:
        """``G_i = beta / (a mu_i)``: the small-gain product is ``(1 + slack)^2 G_p G_c``."""
        return float(self.beta / (self.a * self.mu)) if self.beta is not None else np.inf


def lmi_flow_matrix(block: LinearBlock, Q, dP, a, beta, lam, alg: Algebra = FLOAT):
    """The flow LMI matrix at one grid end, claimed negative definite, in the algebra ``alg``."""
    n, m = block.n, block.n_other
    k = len(block.uncertain)
    F, Nm = alg.mat(block.F), alg.mat(block.N)
    S = None
    for i, u in enumerate(block.uncertain):
        G = alg.mat(u.G)
        term = (alg.num(lam[i]) * alg.num(u.delta) ** 2) * (G.T @ G)
        S = term if S is None else S + term
    if S is None:
        S = alg.zeros(n + m, n + m)
    top = dP + F.T @ Q + Q @ F + alg.num(a) * Q
    M = alg.block([[top + S[:n, :n], Q @ Nm + S[:n, n:]],
                   [Nm.T @ Q + S[n:, :n], -(alg.num(beta) * alg.eye(m)) + S[n:, n:]]])
    if not k:
        return M
    E = alg.mat(np.hstack([u.E for u in block.uncertain]))
    dims = [u.E.shape[1] for u in block.uncertain]          # a vector input v_i gets lambda_i I (S-procedure)
    QE = Q @ E
    L = alg.diag([alg.num(x) for x in lam], dims)
    return alg.block([[M, alg.block([[QE], [alg.zeros(m, sum(dims))]])],
                      [alg.block([[QE.T, alg.zeros(sum(dims), m)]]), -L]])


def block_claims(block: LinearBlock, P, h, a, beta, lam, alg: Algebra = FLOAT, lam_sign=None) -> list:
    """Every inequality of one block's certificate (module docstring), stated once, in the algebra ``alg``.

    ``P`` are the grid's matrices, ``h = tau / N`` the segment length, ``lam`` the multipliers (all of ``alg``:
    cvxpy variables for the search, floats for the recheck, exact rationals for the verifier).  ``lam_sign``
    replaces ``lam`` in the multipliers' sign claims (a solver's raw values, judged with its tolerance
    before they are clipped).
    """
    N = len(P) - 1
    n = block.n
    size = n + block.n_other + sum(u.E.shape[1] for u in block.uncertain)
    eye = alg.eye(n)
    out = [MatrixClaim(f"{block.name}: P_{k} - I > 0", P[k] - eye, alg.eye(n, PD_MARGIN), rel=0.0)
           for k in range(N + 1)]
    for k in range(N):
        dP = (P[k + 1] - P[k]) / h
        for end, Q in (("start", P[k]), ("end", P[k + 1])):
            out.append(MatrixClaim(f"{block.name}: flow segment {k} {end}",
                                   -lmi_flow_matrix(block, Q, dP, a, beta, lam, alg), alg.eye(size, FLOW_MARGIN)))
    J = alg.mat(block.J)
    for k in range(1, N + 1):
        out.append(MatrixClaim(f"{block.name}: jump at eta_{k}", P[k] - J.T @ P[0] @ J,
                               alg.eye(n, JUMP_MARGIN * k / N)))
    signs = lam if lam_sign is None else lam_sign
    tol = 0.0 if lam_sign is None else MULTIPLIER_SIGN_TOL
    out += [ScalarClaim(f"{block.name}: multiplier {u.name} >= 0", signs[i], tol)
            for i, u in enumerate(block.uncertain)]
    return out


def block_margins(block: LinearBlock, P, tau: float, a: float, beta: float, lam, lam_sign=None) -> tuple[Margin, ...]:
    """Recompute, with numpy, the margin of every claim of :func:`block_claims`."""
    return float_margins(block_claims(block, P, tau / (len(P) - 1), a, beta, lam, FLOAT, lam_sign))


def block_proofs(block: LinearBlock, P, tau: float, a: float, beta: float, lam):
    """Prove every claim of :func:`block_claims` exactly on the stored floats (any size; no solver)."""
    Pe = [ExactMatrix.from_float(Pk) for Pk in P]
    h = Fraction(float(tau)) / (len(P) - 1)
    return exact_proofs(block_claims(block, Pe, h, Fraction(float(a)), Fraction(float(beta)),
                                     [Fraction(float(x)) for x in lam], EXACT))


def trigger_form(block: LinearBlock, P_tau: np.ndarray, a: float, beta: float, lam) -> np.ndarray:
    """``Gamma``: the sampler fires (after ``tau``) when ``xi' Gamma xi >= 0`` (Schur complement)."""
    M = lmi_flow_matrix(block, P_tau, np.zeros_like(P_tau), a, beta, lam)
    n = block.n
    M11, M12, M22 = M[:n, :n], M[:n, n:], M[n:, n:]
    return M11 - M12 @ np.linalg.solve(M22, M12.T)


def solve_block(block: LinearBlock, tau: float, a: float, segments: int = GRID_SEGMENTS) -> BlockSolution:
    """Minimise ``beta`` subject to the block's LMIs at ``tau`` and decay rate ``a``; recheck every margin."""
    if not (tau > 0 and a > 0):
        raise ParameterError(f"tau and a must be positive; got tau={tau!r}, a={a!r}")
    n, N = block.n, segments
    h = tau / N
    P = [cp.Variable((n, n), symmetric=True) for _ in range(N + 1)]
    beta = cp.Variable(nonneg=True)
    lam = [cp.Variable(nonneg=True) for _ in block.uncertain]
    r = block.reset
    cons = [P[0][np.ix_(~r, r)] == 0] if r.any() and (~r).any() else []
    for i in block.decoupled:
        others = [j for j in range(n) if j != i]
        cons += [Pk[i, others] == 0 for Pk in P]
    cons += sdp_constraints(block_claims(block, P, h, a, beta, lam, SDP))
    problem = cp.Problem(cp.Minimize(beta), cons)
    t0 = time.perf_counter()
    out = solve_problem(problem, f"block {block.name} (tau={tau:.4g}, a={a:.3g})", BLOCK_RETRY_SETTINGS)
    elapsed = time.perf_counter() - t0
    if out.status is not CertificateStatus.CERTIFIED:
        return BlockSolution(block.name, out.status, out.reason, tau, a, solve_time=elapsed)
    Pv = []
    for k, var in enumerate(P):
        M = 0.5 * (var.value + var.value.T)
        if k == 0 and r.any() and (~r).any():
            M[np.ix_(~r, r)] = 0.0
            M[np.ix_(r, ~r)] = 0.0
        for i in block.decoupled:        # structural zeros, exact by construction
            diag = M[i, i]
            M[i, :], M[:, i] = 0.0, 0.0
            M[i, i] = diag
        Pv.append(M)
    lam_raw = tuple(float(x.value) for x in lam)
    lam_v = tuple(max(x, 0.0) for x in lam_raw)           # clipped; the inequalities are rechecked with it
    b = float(beta.value)
    margins = block_margins(block, Pv, tau, a, b, lam_v, lam_sign=lam_raw)
    bad = [m for m in margins if not m.ok]
    if bad:
        return BlockSolution(block.name, CertificateStatus.NOT_CERTIFIED,
                             f"block {block.name}: recomputed margin of '{bad[0].name}' is {bad[0].value:.3e}, "
                             f"needs > {bad[0].required:.3e}", tau, a, b, tuple(Pv), lam_v, margins, elapsed)
    return BlockSolution(block.name, CertificateStatus.CERTIFIED,
                         f"block {block.name}: {len(margins)} margins hold{attempts_note(out)}",
                         tau, a, b, tuple(Pv), lam_v, margins, elapsed)


def best_block(block: LinearBlock, tau: float, rates=DECAY_RATES, segments: int = GRID_SEGMENTS) -> BlockSolution:
    """Solve for each decay rate in ``rates`` (scaled by ``|F|``) and keep the smallest ``beta / a``."""
    if not len(rates):
        raise ParameterError("rates must contain at least one decay rate")
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(block.F)))))      # spectral radius of F
    best = last = None
    for r in rates:
        sol = solve_block(block, tau, r * scale, segments)
        if sol.status is CertificateStatus.CERTIFIED and (best is None or sol.gain < best.gain):
            best = sol
        elif sol.status is not CertificateStatus.CERTIFIED and (
                last is None or last.status is not CertificateStatus.NOT_CERTIFIED):
            last = sol       # report an infeasibility or failed margin rather than a solver accident
    return best if best is not None else last


@dataclass(frozen=True)
class SmallGainResult:
    """The small-gain check of two block solutions."""

    status: CertificateStatus
    reason: str
    c_p: float
    c_c: float
    rho: float
    product: float
    margins: tuple[Margin, ...] = field(default_factory=tuple)


def small_gain(sp: BlockSolution, sc: BlockSolution, slack: float = SMALL_GAIN_SLACK) -> SmallGainResult:
    """Linear gains ``chi_p = c_p s``, ``chi_c = c_c s``; certified when ``c_p c_c < 1``; ``rho = sqrt(c_p/c_c)``."""
    for s in (sp, sc):
        if s.status is not CertificateStatus.CERTIFIED:
            return SmallGainResult(s.status, s.reason, np.inf, np.inf, np.nan, np.inf)
    c_p = (1.0 + slack) * sp.beta / (sp.a * sc.mu)
    c_c = (1.0 + slack) * sc.beta / (sc.a * sp.mu)
    prod = c_p * c_c
    rho = LinearSmallGain(c_p, c_c).mean_slope          # strictly between chi_p and chi_c^{-1} when c_p c_c < 1
    margins = (Margin("small gain: 1 - c_p c_c > 0", 1.0 - prod, 0.0),)
    if prod < 1.0:
        return SmallGainResult(CertificateStatus.CERTIFIED, f"small gain holds: c_p c_c = {prod:.4g} < 1",
                               c_p, c_c, rho, prod, margins)
    return SmallGainResult(CertificateStatus.NOT_CERTIFIED,
                           f"small-gain condition chi_p o chi_c < id fails: c_p c_c = {prod:.4g} >= 1 "
                           f"(c_p = {c_p:.3g}, c_c = {c_c:.3g})", c_p, c_c, rho, prod, margins)
