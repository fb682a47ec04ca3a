"""Two timers, no small gain: one Lyapunov function ``U = xi' P(eta_p, eta_c) xi`` of the whole loop.

The two linear blocks of a two-sampler loop (:mod:`._two_block`) are joined
into one system ``xi = [xi_p; xi_c]``:

    xi' = F xi + sum_k E_k v_k,     |v_k| <= delta_k |G_k xi|,     F = [[F_p, N_p], [N_c, F_c]],

with the plant sampler's jump ``xi+ = J_p xi`` (resets ``e_p``) and the
commander's ``xi+ = J_c xi`` (resets ``e_c``).  ``P`` is continuous and
piecewise affine on a triangulation of ``[0, tau_p] x [0, tau_c]``: the grid
``eta_p = i tau_p / N_p``, ``eta_c = j tau_c / N_c``, each cell cut along
its diagonal into the triangles ``{(i,j), (i+1,j), (i+1,j+1)}`` and
``{(i,j), (i,j+1), (i+1,j+1)}``.  Both timers run at rate one, so along the
flow ``dP/dt = dP/deta_p + dP/deta_c``, which is constant on a triangle.

Asserted (S-procedure multipliers ``lambda_{T,k} >= 0`` per triangle ``T``):

* ``P_ij - I > 0`` at every vertex (so ``U >= |xi|^2``);
* flow, at the three vertices of every triangle,
  ``[[dP_T + F'P + PF + a P + sum_k lambda_k delta_k^2 G_k'G_k, P E], [E'P, -Lambda]] < 0``:
  affine in ``(eta_p, eta_c)`` on the triangle, so it holds on all of it and
  ``U' <= -a U`` while the remainders obey their bounds;
* plant jump ``P_ij - J_p' P_0j J_p > 0`` for ``i >= 1``: on a triangle the
  matrix ``P(eta_p, eta_c) - J_p' P(0, eta_c) J_p`` is affine (``P(0, .)`` is
  affine on the triangle's ``eta_c`` range), so a plant sample at any
  ``eta_p in (0, tau_p]`` does not increase ``U``; on ``eta_p = 0`` the claim
  is ``>= 0`` and holds exactly because ``P_0j`` has a zero block between the
  reset and the kept components (by construction);
* the same for the commander jump with ``P_i0``.

Hence ``U(t) <= exp(-a t) U(0)`` on every solution with plant intervals in
``(0, tau_p]`` and commander intervals in ``(0, tau_c]``, in any interleaving
and with simultaneous samples in either order, as long as it stays where the
remainder bounds hold (the sublevel set ``{U <= r^2}``).  This is a
sampled-data claim (maximum intervals): the certificate has no trigger rule
for waiting beyond ``tau_i``, because continuing the flow there would need a
trigger that reads both blocks.

Every matrix is recomputed from the blocks in numpy (:func:`two_timer_margins`)
and, in the verifier, exactly in rational arithmetic.  The SDP is compiled
once (cvxpy DPP: ``1/h_p``, ``1/h_c`` and ``a`` are parameters) and reused
for every ``(tau_p, tau_c, a)`` of a bisection.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import cvxpy as cp
import numpy as np

from .._errors import ModelDimensionError, ParameterError
from .core._status import BLOCK_RETRY_SETTINGS, CertificateStatus, Margin, attempts_note, solve_problem
from ._two_block import FLOW_MARGIN, JUMP_MARGIN, MULTIPLIER_SIGN_TOL, PD_MARGIN, LinearBlock
from .core import (EXACT, FLOAT, SDP, Algebra, ExactMatrix, MatrixClaim, ScalarClaim, exact_proofs, float_margins,
                   sdp_constraints)

__all__ = ["TwoTimerSystem", "TwoTimerSolution", "TwoTimerLMI", "triangles", "two_timer_margins",
           "two_timer_claims", "two_timer_proofs",
           "TT_SEGMENTS", "TT_RETRY_SETTINGS"]

#: Segments of the grid on each timer's ``[0, tau_i]``.
TT_SEGMENTS = 6
#: Clarabel settings of a two-timer solve: the two-sampler retry list without its last entry, which names the
#: direct solver (faer) that Clarabel 0.11 already chooses by default, so it repeated the second attempt.
TT_RETRY_SETTINGS: tuple[dict, ...] = BLOCK_RETRY_SETTINGS[:2]


@dataclass(frozen=True)
class TwoTimerSystem:
    """The whole loop ``xi' = F xi + E v`` with both samplers' resets, from its two blocks.

    Attributes
    ----------
    F : ndarray (n, n)
    E : tuple of ndarray
        ``E_k`` (n, d_k), one per norm-bounded remainder.
    G : tuple of ndarray
        ``G_k`` (m_k, n): ``|v_k| <= delta_k |G_k xi|``.
    delta : tuple of float
    J_p, J_c : ndarray (n, n)
        Diagonal 0/1 resets of the plant and the commander sampler.
    decoupled : tuple of int
        States whose off-diagonal entries in every ``P`` are zero (a representative of an
        isotropic mode, see :class:`LinearBlock`).
    state_names : tuple of str
    n_plant : int
        ``xi_p`` is ``xi[:n_plant]``.
    """

    F: np.ndarray
    E: tuple
    G: tuple
    delta: tuple
    J_p: np.ndarray
    J_c: np.ndarray
    decoupled: tuple
    state_names: tuple
    n_plant: int

    @classmethod
    def from_blocks(cls, plant: LinearBlock, commander: LinearBlock) -> "TwoTimerSystem":
        """Join the plant block ``(F_p, N_p, ...)`` and the commander block into one system."""
        n_p, n_c = plant.n, commander.n
        if plant.n_other != n_c or commander.n_other != n_p:
            raise ModelDimensionError(f"blocks do not fit together: plant reads {plant.n_other} commander states, "
                                      f"the commander block has {n_c}; commander reads {commander.n_other}, plant has {n_p}")
        n = n_p + n_c
        F = np.block([[plant.F, plant.N], [commander.N, commander.F]])
        E, G, delta = [], [], []
        for u in plant.uncertain:              # G acts on [xi_p; xi_c]: already in joint coordinates
            E.append(np.vstack([u.E, np.zeros((n_c, u.E.shape[1]))]))
            G.append(np.asarray(u.G, float))
            delta.append(float(u.delta))
        for u in commander.uncertain:          # G acts on [xi_c; xi_p]: swap the column groups
            E.append(np.vstack([np.zeros((n_p, u.E.shape[1])), u.E]))
            G.append(np.hstack([u.G[:, n_c:], u.G[:, :n_c]]))
            delta.append(float(u.delta))
        J_p, J_c = np.eye(n), np.eye(n)
        J_p[:n_p, :n_p], J_c[n_p:, n_p:] = plant.J, commander.J
        dec = tuple(int(i) for i in plant.decoupled) + tuple(n_p + int(i) for i in commander.decoupled)
        names = tuple(f"{plant.name}.{s}" for s in plant.state_names) + tuple(
            f"{commander.name}.{s}" for s in commander.state_names)
        return cls(F, tuple(E), tuple(G), tuple(delta), J_p, J_c, dec, names, n_p)

    @property
    def n(self) -> int:
        """Dimension of ``xi``."""
        return self.F.shape[0]

    @property
    def dims(self) -> tuple[int, ...]:
        """Dimension of each remainder ``v_k``."""
        return tuple(e.shape[1] for e in self.E)

    def reset(self, J: np.ndarray) -> np.ndarray:
        """Boolean mask of the components ``J`` resets."""
        return np.diag(J) == 0.0


def triangles(n_p: int, n_c: int):
    """Triangles of the grid as ``(vertices, (i, j), upper)``; ``upper`` is the one above the diagonal.

    Lower ``{(i,j), (i+1,j), (i+1,j+1)}``: ``dP/deta_p = (P_{i+1,j} - P_ij)/h_p``,
    ``dP/deta_c = (P_{i+1,j+1} - P_{i+1,j})/h_c``.  Upper ``{(i,j), (i,j+1), (i+1,j+1)}``:
    ``dP/deta_c = (P_{i,j+1} - P_ij)/h_c``, ``dP/deta_p = (P_{i+1,j+1} - P_{i,j+1})/h_p``.
    """
    for i in range(n_p):
        for j in range(n_c):
            yield ((i, j), (i + 1, j), (i + 1, j + 1)), (i, j), False
            yield ((i, j), (i, j + 1), (i + 1, j + 1)), (i, j), True


def _dP(P, i: int, j: int, upper: bool, inv_hp, inv_hc):
    """``dP/deta_p + dP/deta_c`` on a triangle (numpy arrays or cvxpy expressions)."""
    if upper:
        return (P[i][j + 1] - P[i][j]) * inv_hc + (P[i + 1][j + 1] - P[i][j + 1]) * inv_hp
    return (P[i + 1][j] - P[i][j]) * inv_hp + (P[i + 1][j + 1] - P[i + 1][j]) * inv_hc


def _flow_matrix(sys_: TwoTimerSystem, Q, dP, a, lam, alg: Algebra = FLOAT):
    """``[[dP + F'Q + QF + aQ + S, QE], [E'Q, -Lambda]]`` in the algebra ``alg``."""
    F = alg.mat(sys_.F)
    S = None
    for k, (G, d) in enumerate(zip(sys_.G, sys_.delta)):
        Gm = alg.mat(G)
        term = (alg.num(lam[k]) * alg.num(d) ** 2) * (Gm.T @ Gm)
        S = term if S is None else S + term
    top = dP + F.T @ Q + Q @ F + alg.num(a) * Q
    if S is not None:
        top = top + S
    if not sys_.E:
        return top
    E = alg.mat(np.hstack(sys_.E))
    L = alg.diag([alg.num(lam[k]) for k in range(len(sys_.dims))], sys_.dims)
    return alg.block([[top, Q @ E], [E.T @ Q, -L]])


def two_timer_claims(sys_: TwoTimerSystem, P, inv_hp, inv_hc, a, lam, alg: Algebra = FLOAT, lam_sign=None) -> list:
    """Every inequality of the two-timer certificate (module docstring), stated once, in the algebra ``alg``.

    ``P[i][j]`` are the vertex matrices, ``inv_hp = N_p / tau_p``, ``inv_hc = N_c / tau_c``, ``lam[t]`` the
    multipliers of triangle ``t`` (all of ``alg``).  ``lam_sign`` replaces ``lam`` in the sign claims (a
    solver's raw values, judged with its tolerance before they are clipped).
    """
    n_p, n_c = len(P) - 1, len(P[0]) - 1
    n = sys_.n
    size = n + sum(sys_.dims)
    eye = alg.eye(n)
    out = [MatrixClaim(f"P_{i},{j} - I > 0", P[i][j] - eye, alg.eye(n, PD_MARGIN), rel=0.0)
           for i in range(n_p + 1) for j in range(n_c + 1)]
    for t, (verts, (i, j), upper) in enumerate(triangles(n_p, n_c)):
        dP = _dP(P, i, j, upper, inv_hp, inv_hc)
        for v in verts:
            out.append(MatrixClaim(f"flow triangle {t} ({'upper' if upper else 'lower'} of cell {i},{j}) at vertex {v}",
                                   -_flow_matrix(sys_, P[v[0]][v[1]], dP, a, lam[t], alg),
                                   alg.eye(size, FLOW_MARGIN)))
    Jp, Jc = alg.mat(sys_.J_p), alg.mat(sys_.J_c)
    for i in range(1, n_p + 1):
        for j in range(n_c + 1):
            out.append(MatrixClaim(f"plant jump at vertex ({i},{j})", P[i][j] - Jp.T @ P[0][j] @ Jp,
                                   alg.eye(n, JUMP_MARGIN * i / n_p)))
    for i in range(n_p + 1):
        for j in range(1, n_c + 1):
            out.append(MatrixClaim(f"commander jump at vertex ({i},{j})", P[i][j] - Jc.T @ P[i][0] @ Jc,
                                   alg.eye(n, JUMP_MARGIN * j / n_c)))
    signs = lam if lam_sign is None else lam_sign
    tol = 0.0 if lam_sign is None else MULTIPLIER_SIGN_TOL
    out += [ScalarClaim(f"multiplier {k} of triangle {t} >= 0", signs[t][k], tol)
            for t in range(len(signs)) for k in range(len(sys_.dims))]
    return out


def two_timer_margins(sys_: TwoTimerSystem, P, tau_p: float, tau_c: float, a: float, lam,
                      lam_sign=None) -> tuple[Margin, ...]:
    """Recompute, with numpy, the margin of every claim of :func:`two_timer_claims`.

    Parameters
    ----------
    P : array_like (N_p+1, N_c+1, n, n)
        The vertex matrices.
    lam : array_like (2 N_p N_c, k)
        Multipliers per triangle, in the order of :func:`triangles`.
    """
    P = np.asarray(P, float)
    n_p, n_c = P.shape[0] - 1, P.shape[1] - 1
    lam = np.asarray(lam, float)
    return float_margins(two_timer_claims(sys_, P, n_p / tau_p, n_c / tau_c, a, lam, FLOAT,
                                          None if lam_sign is None else np.asarray(lam_sign, float)))


def two_timer_proofs(sys_: TwoTimerSystem, P, tau_p: float, tau_c: float, a: float, lam):
    """Prove every claim of :func:`two_timer_claims` exactly on the stored floats (any size; no solver)."""
    P = np.asarray(P, float)
    n_p, n_c = P.shape[0] - 1, P.shape[1] - 1
    Pe = [[ExactMatrix.from_float(P[i, j]) for j in range(n_c + 1)] for i in range(n_p + 1)]
    lam = np.asarray(lam, float)
    lam_e = [[Fraction(float(x)) for x in row] for row in lam]
    return exact_proofs(two_timer_claims(sys_, Pe, Fraction(n_p) / Fraction(float(tau_p)),
                                         Fraction(n_c) / Fraction(float(tau_c)), Fraction(float(a)), lam_e, EXACT))


def structural_defects(sys_: TwoTimerSystem, P) -> list[str]:
    """Structural zeros the jump claims on the axes and the decoupled states need (exact, not to a tolerance)."""
    P = np.asarray(P, float)
    bad = []
    for name, J, axis in (("plant", sys_.J_p, 0), ("commander", sys_.J_c, 1)):
        r = sys_.reset(J)
        for k in range(P.shape[1 - axis]):
            M = P[0, k] if axis == 0 else P[k, 0]
            if np.any(M[np.ix_(~r, r)] != 0.0) or np.any(M[np.ix_(r, ~r)] != 0.0):
                bad.append(f"{name} reset: the kept-reset block of P at {'(0,%d)' % k if axis == 0 else '(%d,0)' % k} "
                           "is not exactly zero")
    for s in sys_.decoupled:
        others = [k for k in range(sys_.n) if k != s]
        if np.any(P[:, :, s, others] != 0.0) or np.any(P[:, :, others, s] != 0.0):
            bad.append(f"decoupled state {sys_.state_names[s]}: off-diagonal entries of P are not exactly zero")
    return bad


@dataclass(frozen=True)
class TwoTimerSolution:
    """One solve at ``(tau_p, tau_c, a)``: status, matrices, multipliers and recomputed margins."""

    status: CertificateStatus
    reason: str
    tau_p: float
    tau_c: float
    a: float
    P: np.ndarray | None = None
    lam: np.ndarray | None = None
    margins: tuple[Margin, ...] = ()
    solve_time: float = 0.0

    @property
    def certified(self) -> bool:
        """Solve accurate and every recomputed margin holds."""
        return self.status is CertificateStatus.CERTIFIED


class TwoTimerLMI:
    """The two-timer LMIs on an ``N_p x N_c`` grid, compiled once and solved for any ``(tau_p, tau_c, a)``.

    Parameters
    ----------
    system : TwoTimerSystem
    segments : (int, int)
        ``(N_p, N_c)``.
    """

    def __init__(self, system: TwoTimerSystem, segments: tuple[int, int] = (TT_SEGMENTS, TT_SEGMENTS)) -> None:
        n_p, n_c = (int(s) for s in segments)
        if n_p < 1 or n_c < 1:
            raise ParameterError(f"segments must be positive integers; got {segments}")
        self.system, self.segments = system, (n_p, n_c)
        n, k = system.n, len(system.E)
        self._inv_hp, self._inv_hc = cp.Parameter(nonneg=True), cp.Parameter(nonneg=True)
        self._a = cp.Parameter(nonneg=True)
        P = [[cp.Variable((n, n), symmetric=True) for _ in range(n_c + 1)] for _ in range(n_p + 1)]
        lam = [cp.Variable(k, nonneg=True) if k else None for _ in range(2 * n_p * n_c)]
        cons = []
        for s in system.decoupled:
            others = [m for m in range(n) if m != s]
            cons += [P[i][j][s, others] == 0 for i in range(n_p + 1) for j in range(n_c + 1)]
        rp, rc = system.reset(system.J_p), system.reset(system.J_c)
        cons += [P[0][j][np.ix_(~rp, rp)] == 0 for j in range(n_c + 1)]
        cons += [P[i][0][np.ix_(~rc, rc)] == 0 for i in range(n_p + 1)]
        cons += sdp_constraints(two_timer_claims(system, P, self._inv_hp, self._inv_hc, self._a,
                                                 lam if k else [()] * len(lam), SDP))
        self._P, self._lam = P, lam
        self._problem = cp.Problem(cp.Minimize(0), cons)

    def solve(self, tau_p: float, tau_c: float, a: float,
              retries: tuple[dict, ...] = TT_RETRY_SETTINGS) -> TwoTimerSolution:
        """Solve at ``(tau_p, tau_c)`` with decay rate ``a``; certified only if every recomputed margin holds.

        ``retries``: the Clarabel settings tried in turn while a solve ends in error or inaccurate
        (:func:`~hai_analysis.certify.core.solve_problem`)."""
        if not (tau_p > 0 and tau_c > 0 and a > 0 and np.isfinite(tau_p + tau_c + a)):
            raise ParameterError(f"tau_p, tau_c and a must be positive and finite; got {tau_p!r}, {tau_c!r}, {a!r}")
        n_p, n_c = self.segments
        self._inv_hp.value, self._inv_hc.value, self._a.value = n_p / tau_p, n_c / tau_c, float(a)
        t0 = time.perf_counter()
        out = solve_problem(self._problem, f"two timers (tau_p={tau_p:.4g}, tau_c={tau_c:.4g}, a={a:.3g})",
                            retries)
        elapsed = time.perf_counter() - t0
        if out.status is not CertificateStatus.CERTIFIED:
            return TwoTimerSolution(out.status, out.reason, tau_p, tau_c, a, solve_time=elapsed)
        P = np.array([[0.5 * (v.value + v.value.T) for v in row] for row in self._P])
        self._impose_structure(P)
        k = len(self.system.E)
        raw = np.array([l.value for l in self._lam]) if k else np.zeros((2 * n_p * n_c, 0))
        lam = np.maximum(raw, 0.0)          # clipped; every inequality is rechecked with it
        margins = two_timer_margins(self.system, P, tau_p, tau_c, a, lam, lam_sign=raw)
        bad = [m for m in margins if not m.ok]
        if bad:
            return TwoTimerSolution(CertificateStatus.NOT_CERTIFIED,
                                    f"recomputed margin of '{bad[0].name}' is {bad[0].value:.3e}, needs > "
                                    f"{bad[0].required:.3e}", tau_p, tau_c, a, P, lam, margins, elapsed)
        return TwoTimerSolution(CertificateStatus.CERTIFIED, f"{len(margins)} recomputed margins hold"
                                f"{attempts_note(out)}", tau_p, tau_c, a, P, lam, margins, elapsed)

    def _impose_structure(self, P: np.ndarray) -> None:
        """Set the structural zeros exactly (the solver returns them to rounding)."""
        sys_ = self.system
        rp, rc = sys_.reset(sys_.J_p), sys_.reset(sys_.J_c)
        for j in range(P.shape[1]):
            P[0, j][np.ix_(~rp, rp)] = 0.0
            P[0, j][np.ix_(rp, ~rp)] = 0.0
        for i in range(P.shape[0]):
            P[i, 0][np.ix_(~rc, rc)] = 0.0
            P[i, 0][np.ix_(rc, ~rc)] = 0.0
        for s in sys_.decoupled:
            d = P[:, :, s, s].copy()
            P[:, :, s, :] = 0.0
            P[:, :, :, s] = 0.0
            P[:, :, s, s] = d
