"""The lifted method: a common quadratic Lyapunov function of the sampled state for every interval in (0, tau].

Between samples of a linear ZOH loop ``u = K C x(t_k)``, so
``x(t_k + h) = Gamma(h) x(t_k)`` with

    Gamma(h) = e^{A h} + (int_0^h e^{A s} ds) B K C = I + h Psi(h),   Psi(h) = phi_1(A h) A_cl,

``phi_1(z) = (e^z - 1)/z`` and ``A_cl = A + B K C`` (the discrete-time lifting of Fujioka 2009 and
Hetel et al. 2011, with a sound bound of the gridding error instead of a polytopic embedding).

**Claim.** If ``P > 0`` and ``eps > 0`` satisfy ``M(h) + eps P <= 0`` for every ``h in [0, tau]`` with
``M(h) = (Gamma(h)' P Gamma(h) - P)/h = Psi'P + P Psi + h Psi' P Psi`` (``M(0) = A_cl'P + P A_cl``), then
``V(x) = x'Px`` satisfies ``V(x(t_k+1)) <= (1 - eps h_k) V(x(t_k)) <= e^{-eps h_k} V(x(t_k))`` for every
sampling sequence with intervals ``h_k in (0, tau]``: ``V(x(t_k)) <= e^{-eps t_k} V(x(0))`` and, since
``||Gamma(h)||`` is bounded on ``[0, tau]``, the loop is globally exponentially stable for every such
sequence with ``t_k -> inf``.  Periodic sampling is one, so ``tau`` never exceeds the periodic limit.

**Finitely many LMIs.**  With ``s = sqrt(h)`` and the Schur complement (``P > 0``),
``M(h) + eps P <= 0`` iff

    N(s) = [[Psi' P + P Psi + eps P,  s Psi' P], [s P Psi, -P]] <= 0,   Psi = Psi(s^2),

which is smooth in ``s`` (also at ``s = 0``, where the ``1/h`` of ``M`` would not be).  The interval
``[0, sqrt(tau)]`` is cut into cells; on a cell with midpoint ``m`` and half-width ``w`` Taylor's
theorem gives ``N(s) <= N(m) + (s - m) N'(m) + (w^2/2) sup ||N''|| I``.  The affine part is at most its
value at one of the two ends (a convex combination of two negative semidefinite matrices is one), and
``sup ||N''|| <= c_2 ||P|| <= c_2 p`` with ``P <= p I``, so the two LMIs

    N(m) -/+ w N'(m) + ((w^2/2) c_2 p + mu p) I <= 0

prove ``N <= -mu p I`` on the cell.  ``N'(m)`` is exact: ``d/dh phi_1(Ah) = A (phi_1(Ah) - phi_2(Ah))``
(``phi_2(z) = sum z^k/(k+2)!``), all read from one matrix exponential.  ``c_2`` bounds the second
derivative through ``d^k/dh^k phi_1(Ah) = int_0^1 (A r)^k e^{A h r} dr``, so
``||Psi^(k)(h)|| <= ||A||^k E(h) ||A_cl|| / (k+1)`` with ``E(h) >= sup_{u <= h} ||e^{Au}||`` taken from the
grid values and the growth ``e^{||A|| du}`` inside each cell (Frobenius norms, which bound the
spectral ones); then, by the chain rule in ``s``,
``c_2 = 4 d_1 + 8 s^2 d_2 + 6 s d_1 + 4 s^3 d_2`` at the cell's upper end (``d_k`` the bounds above).
Everything is done in coordinates ``x = S x_b`` and a unit of time chosen for a small Taylor bound
(:mod:`~hai_analysis.certify.linear._lifted_coords`: a diagonal balancing of ``A_cl`` or a Lyapunov similarity that
makes ``A_cl`` contractive, and a power of two near ``tau``; stored): the claim depends on neither.  The
functions below take ``A``, ``A_cl``, ``eps`` and ``h`` in that unit.  The search for ``P`` and ``tau``:
:mod:`hai_analysis.certify.linear._lifted_search`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ._lifted_coords import LIFTED_MAX_SIMILARITY_COND, balanced_data, lifted_coordinates, lifted_similarity
from ._lifted_claims import end_claim
from ..core import MatrixClaim, float_margins
from ..core._status import Margin

__all__ = ["lifted_coordinates", "lifted_similarity", "cover", "Cell", "cell_local", "cell_c2", "lifted_cells",
           "affine_ends", "cell_ends", "lifted_lmis", "lifted_claims", "lifted_margins", "balanced_data",
           "LIFTED_MAX_SIMILARITY_COND"]

#: The search asks every LMI to hold with margin ``mu p`` (relative to ``P <= p I``), ``mu`` this fraction of
#: the largest eigenvalue modulus of ``A + BKC`` (``M(h)`` is a rate: a margin in absolute units would be
#: negligible after ``A, B -> 1e6 A, 1e6 B`` and a tenth of the slack after ``1e-6``): room for the rounding
#: of expm.  ``verify`` rechecks without it.
LIFTED_MARGIN_REL = 1e-7
#: Certified decay rate eps of V at samples, as this fraction of the decay rate of A + BKC.
LIFTED_DECAY_FRACTION = 1e-3


def cover(tau: float, end: float) -> float:
    """Smallest float ``>= end`` whose square is at least ``tau`` exactly (the cells cover ``[0, tau]``)."""
    from fractions import Fraction

    while Fraction(end) ** 2 < Fraction(tau):
        end = float(np.nextafter(end, np.inf))
    return end


def _phis(A: np.ndarray, h: float):
    """``(e^{Ah}, phi_1(Ah), phi_2(Ah))`` from one exponential of a 3n block matrix."""
    n = A.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n], M[:n, n:2 * n], M[n:2 * n, 2 * n:] = A * h, np.eye(n) * h, np.eye(n) * h
    X = expm(M)
    if h == 0.0:
        return np.eye(n), np.eye(n), 0.5 * np.eye(n)
    return X[:n, :n], X[:n, n:2 * n] / h, X[:n, 2 * n:] / h ** 2


@dataclass(frozen=True)
class Cell:
    """One cell ``[lo, hi]`` of ``s = sqrt(h)``: ``Psi``, ``d Psi/dh`` at the midpoint and the bound ``c_2``."""

    lo: float
    hi: float
    Psi: np.ndarray
    dPsi: np.ndarray
    c2: float


def cell_local(A: np.ndarray, Acl: np.ndarray, lo: float, hi: float) -> tuple[float, np.ndarray, np.ndarray]:
    """A cell's own data: ``(e_bound, Psi, dPsi)`` with ``e_bound = ||e^{A lo^2}||_F e^{||A||_F (hi^2 - lo^2)}``
    (at least ``sup ||e^{Au}||`` on the cell) and ``Psi``, ``d Psi/dh`` at the midpoint of ``s``."""
    a = float(np.linalg.norm(A, "fro"))
    E_lo = _phis(A, lo * lo)[0]
    e = float(np.linalg.norm(E_lo, "fro")) * float(np.exp(a * (hi * hi - lo * lo)))
    m = 0.5 * (lo + hi)
    _E, p1, p2 = _phis(A, m * m)
    return e, p1 @ Acl, A @ (p1 - p2) @ Acl


def cell_c2(a: float, nacl: float, emax: float, hi: float) -> float:
    """The second-derivative bound ``c_2`` of a cell with upper end ``hi`` (module docstring), from
    ``a = ||A||_F``, ``nacl = ||A_cl||_F`` and ``emax``, the running maximum of the cells' ``e_bound``."""
    d1, d2 = 0.5 * a * emax * nacl, a * a * emax * nacl / 3.0
    return 4.0 * d1 + 8.0 * hi ** 2 * d2 + 6.0 * hi * d1 + 4.0 * hi ** 3 * d2


def lifted_cells(A: np.ndarray, Acl: np.ndarray, edges) -> list[Cell]:
    """The cells of ``edges`` with their midpoint data and second-derivative bounds (module docstring)."""
    edges = np.asarray(edges, float)
    a, nacl = float(np.linalg.norm(A, "fro")), float(np.linalg.norm(Acl, "fro"))
    emax, out = 1.0, []
    for lo, hi in zip(edges[:-1], edges[1:]):
        e, Psi, dPsi = cell_local(A, Acl, float(lo), float(hi))
        emax = max(emax, e)
        out.append(Cell(float(lo), float(hi), Psi, dPsi, cell_c2(a, nacl, emax, float(hi))))
    return out


def _ends(cell: Cell):
    """``(K11, K12)`` pairs at the two ends of the affine part: ``N = [[K11'P + P K11, K12'P], ...]``."""
    return affine_ends(cell.lo, cell.hi, cell.Psi, cell.dPsi)


def affine_ends(lo: float, hi: float, Psi: np.ndarray, dPsi: np.ndarray):
    """:func:`_ends` from a cell's edges and midpoint data."""
    m, w = 0.5 * (lo + hi), 0.5 * (hi - lo)
    d11 = 2.0 * m * dPsi                # d/ds Psi(s^2)
    d12 = Psi + 2.0 * m * m * dPsi      # d/ds [s Psi(s^2)]
    return [(Psi + sg * w * d11, m * Psi + sg * w * d12) for sg in (-1.0, 1.0)]


def cell_ends(cells, mu: float = LIFTED_MARGIN_REL):
    """``(name, K11, K12, c)`` for both ends of every cell: the LMI is ``-N - c p_bar I >= 0`` with
    ``N = [[K11'P + P K11 + eps P, K12'P], [P K12, -P]]`` and ``c = (w^2/2) c_2 + mu``."""
    out = []
    for k, cell in enumerate(cells):
        w = 0.5 * (cell.hi - cell.lo)
        c = 0.5 * w * w * cell.c2 + mu
        for end, (K11, K12) in zip(("lower", "upper"), _ends(cell)):
            out.append((f"cell {k} [{cell.lo:.6g}, {cell.hi:.6g}] {end} end", K11, K12, c))
    return out


def lifted_lmis(cells, P, p_bar, eps: float, mu: float = LIFTED_MARGIN_REL):
    """``(name, M)``: the matrices ``-(N(m) -/+ w N'(m)) - ((w^2/2) c_2 p + mu p) I`` that must be positive
    (semi)definite, for numbers ``P`` and ``p_bar`` (:func:`~._lifted_claims.end_claim` of every cell end)."""
    return [(c.name, c.matrix) for c in (end_claim(name, K11, K12, cc, P, p_bar, eps)
                                        for name, K11, K12, cc in cell_ends(cells, mu))]


def lifted_claims(loop, P, p_bar, coords, edges, eps) -> list[MatrixClaim]:
    """Every inequality of a lifted certificate, stated once: ``P > 0``, ``p_bar I - P > 0`` and each cell LMI.

    ``p_bar`` is the bound the certificate claims (``P < p_bar I``, strictly); the cell LMIs are stated with it
    and without the solver's margin ``mu`` (left as room for the rounding of ``expm``).  ``coords`` are the
    :class:`~._lifted_coords.LiftedCoordinates` (``edges`` on ``s = sqrt(h / unit)``), ``eps`` per second.
    The cell matrices are computed in floats from the loop (matrix exponentials); the claims are about those
    matrices.
    """
    A, Acl, coords = balanced_data(loop, coords)
    P = np.asarray(P, float)
    out = [MatrixClaim("P > 0", P), MatrixClaim("p_bar I - P > 0", p_bar * np.eye(P.shape[0]) - P)]
    out += [MatrixClaim(name, M) for name, M in lifted_lmis(lifted_cells(A, Acl, edges), P, p_bar,
                                                            eps * coords.unit, mu=0.0)]
    return out


def lifted_margins(loop, P, p_bar, coords, edges, eps) -> tuple[Margin, ...]:
    """Recompute, with numpy, the margin of every claim of :func:`lifted_claims`."""
    return float_margins(lifted_claims(loop, P, p_bar, coords, edges, eps))
