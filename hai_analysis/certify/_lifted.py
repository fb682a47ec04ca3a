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
The search maximises ``theta`` such that every cell LMI holds with its Taylor term times ``theta``
and ``P <= I`` (:class:`~hai_analysis.certify._lifted_sdp.LiftedSDP`; the LMIs are homogeneous in
``(P, p)``, so ``p = 1``): ``theta >= 1`` is a candidate, rechecked; otherwise every cell whose own ratio
(slack over Taylor term) is below 1 is split, by the square root of that ratio (adaptive refinement: cells
are added only where the bound is too loose), until the LMIs hold; ``tau`` is bisected below the exact
periodic limit, its top value tried first.  Everything is done in coordinates ``x = S x_b`` chosen for
a small Taylor bound (:func:`lifted_similarity`: a diagonal balancing of ``A_cl``, or a Lyapunov
similarity that makes ``A_cl`` contractive; stored): the claim does not depend on coordinates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from ._hinf import balance_diagonal
from ._lifted_cover import cover_interval
from ._lifted_sdp import LiftedSDP, PointSDP
from ._status import CertificateStatus, Margin, margin_of

__all__ = ["LiftedSolution", "lifted_coordinates", "lifted_similarity", "cover", "lifted_cells", "cell_ends", "lifted_lmis", "lifted_feasible", "lifted_tau", "lifted_margins",
           "balanced_data"]

#: Cells of the first grid on [0, sqrt(tau)].
LIFTED_INITIAL_CELLS = 8
#: Largest number of cells before a tau is given up.
LIFTED_MAX_CELLS = 400
#: Refinement rounds per tau.
LIFTED_REFINE_ROUNDS = 8
#: Largest factor by which one round splits a cell.
LIFTED_MAX_SPLIT = 32
#: Rounds of the point-LMI phase (:func:`_point_search`): points added where the covering fails.
LIFTED_POINT_ROUNDS = 6
#: Bisection steps on tau in (0, periodic limit).
LIFTED_BISECTION_STEPS = 10
#: Once the top of the bisection has failed, it stops when ``hi - lo <= LIFTED_BISECTION_RTOL hi``: each
#: failing step refines to more than LIFTED_MAX_CELLS cells (100-120 s on a 5-state corpus loop), and the
#: last steps of ten would move tau* by less than this fraction.
LIFTED_BISECTION_RTOL = 2.0 ** -6
#: Every LMI holds with margin mu * p (relative to P <= p I): room for the rounding of expm.
LIFTED_MARGIN_REL = 1e-7
#: A cell whose ratio r (its slack over its Taylor term, at the max-theta solution) is below 1 is split into
#: ceil(sqrt(LIFTED_SPLIT_TARGET / r)) cells: the Taylor term shrinks with the square of the width.
LIFTED_SPLIT_TARGET = 1.5
#: Largest condition number of the Lyapunov similarity of :func:`lifted_similarity` (rounding of ``S^-1 A S``).
LIFTED_MAX_SIMILARITY_COND = 1e6
#: Certified decay rate eps of V at samples, as this fraction of the decay rate of A + BKC.
LIFTED_DECAY_FRACTION = 1e-3


@dataclass(frozen=True)
class LiftedSolution:
    """A solved (or failed) lifted LMI at one tau.

    Attributes
    ----------
    status : CertificateStatus
    reason : str
    tau : float
    P : numpy.ndarray or None
        In the method's coordinates (``x_b = S^-1 x``).
    p_bar : float or None
        ``P <= p_bar I``.
    t : numpy.ndarray
        The coordinates ``x = S x_b``: the diagonal of ``S`` (vector) or ``S`` (matrix), see
        :func:`lifted_similarity`.
    edges : numpy.ndarray
        Cell edges on ``[0, sqrt(tau)]``.
    eps : float
        Decay rate of ``V`` at samples.
    margins : tuple of Margin
    solve_time : float
    sdp_edges : numpy.ndarray or None
        The cells of the last SDP solve (where a bisection's next search starts); ``edges`` are those of
        the certificate, refined further for the solved ``P`` when it was covered in numpy.
    """

    status: CertificateStatus
    reason: str
    tau: float
    P: np.ndarray | None
    p_bar: float | None
    t: np.ndarray
    edges: np.ndarray
    eps: float
    margins: tuple = ()
    solve_time: float = 0.0
    sdp_edges: np.ndarray | None = None


def balanced_data(loop, t=None):
    """``(A_b, A_cl_b, t)``: the loop's ``A`` and ``A + BKC`` in the method's coordinates ``x = S x_b``.

    ``t`` is either a vector (``S = diag(t)``, the balancing of earlier certificates) or the matrix ``S``
    itself; ``None`` chooses it (:func:`lifted_similarity`).
    """
    acl = loop.closed_loop_matrix
    t = lifted_similarity(loop) if t is None else np.asarray(t, float)
    if t.ndim == 1:
        return loop.A * (t[None, :] / t[:, None]), acl * (t[None, :] / t[:, None]), t
    return np.linalg.solve(t, loop.A @ t), np.linalg.solve(t, acl @ t), t


def _taylor_scale(A: np.ndarray, Acl: np.ndarray) -> float:
    """``||A||_F ||A_cl||_F (1 + ||A||_F)``: how the Taylor coefficient ``c_2`` grows with the coordinates."""
    a = float(np.linalg.norm(A, "fro"))
    return a * float(np.linalg.norm(Acl, "fro")) * (1.0 + a)


def lifted_coordinates(loop) -> list[np.ndarray]:
    """Candidate coordinates ``x = S x_b`` of the search, the smaller Taylor scale (:func:`_taylor_scale`)
    first.

    * ``diag(t)``, the diagonal balancing of ``A + BKC`` (:func:`~._hinf.balance_diagonal`), returned as the
      vector ``t``;
    * ``diag(t) R^-1 diag(t2)``: with ``X = R'R`` the solution of ``A_d'X + X A_d = -I`` for the balanced
      ``A_d``, ``z = R x_d`` makes ``A + BKC`` contractive (``d|z|^2/dt = -|x_d|^2``), then balanced again.
      For a strongly non-normal ``A + BKC`` (``random-007``: ``||A_cl||_F`` 87.7 balanced, 8.9 here) the
      Taylor bound, built from norms, shrinks by as much, and the cells needed with it.  Only when finite
      with condition number at most :data:`LIFTED_MAX_SIMILARITY_COND`.

    The Taylor scale is only a heuristic ranking (``random-005``: the balanced coordinates go first and
    reach 0.976 of the limit; the Lyapunov ones certify 0.999), so :func:`lifted_tau` tries the second
    when the first falls short of the top value.
    """
    acl = loop.closed_loop_matrix
    t = balance_diagonal(acl)
    out = [(_taylor_scale(*balanced_data(loop, t)[:2]), 0, t)]
    try:
        Ad = acl * (t[None, :] / t[:, None])
        X = solve_continuous_lyapunov(Ad.T, -np.eye(Ad.shape[0]))
        R = np.linalg.cholesky(0.5 * (X + X.T)).T
        S = t[:, None] * np.linalg.inv(R)
        t2 = balance_diagonal(np.linalg.solve(S, acl @ S))
        S = S * t2[None, :]
        if np.all(np.isfinite(S)) and np.linalg.cond(S) <= LIFTED_MAX_SIMILARITY_COND:
            out.append((_taylor_scale(*balanced_data(loop, S)[:2]), 1, S))
    except (np.linalg.LinAlgError, ValueError):
        pass
    return [c for _, _, c in sorted(out, key=lambda e: (e[0], e[1]))]


def lifted_similarity(loop) -> np.ndarray:
    """The first of :func:`lifted_coordinates` (the smaller Taylor scale)."""
    return lifted_coordinates(loop)[0]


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
    (semi)definite, for numbers ``P`` and ``p_bar`` (the SDP itself is :class:`~._lifted_sdp.LiftedSDP`)."""
    out = []
    eye = np.eye(2 * P.shape[0])
    for name, K11, K12, c in cell_ends(cells, mu):
        top = K11.T @ P + P @ K11 + eps * P
        off = K12.T @ P
        N = np.block([[top, off], [off.T, -P]])
        out.append((name, -0.5 * (N + N.T) - c * p_bar * eye))
    return out


def _solve(cells, n: int, eps: float):
    """Max-theta solve on ``cells`` (:class:`~._lifted_sdp.LiftedSDP`): ``(outcome, (P, theta) or None)``."""
    sdp = LiftedSDP([e[1:] for e in cell_ends(cells, 0.0)], n, eps, LIFTED_MARGIN_REL)
    return sdp.solve("lifted")


def cell_ratios(cells, P, eps: float) -> np.ndarray:
    """Per cell, ``(lambda_min(-N) - mu) / c`` at the worse end for ``p_bar = 1``: ``>= 1`` where the cell's
    Taylor term is covered (``inf`` for a cell of zero width)."""
    slack = [float(np.linalg.eigvalsh(M)[0]) - LIFTED_MARGIN_REL for _, M in lifted_lmis(cells, P, 0.0, eps, 0.0)]
    out = []
    for k, cell in enumerate(cells):
        w = 0.5 * (cell.hi - cell.lo)
        c = 0.5 * w * w * cell.c2
        worst = min(slack[2 * k], slack[2 * k + 1])        # lifted_lmis: the lower and the upper end
        out.append(worst / c if c > 0 else np.inf)
    return np.array(out)


def _refine(cells, ratios) -> np.ndarray:
    """Edges with every cell of ratio below 1 split into ``ceil(sqrt(LIFTED_SPLIT_TARGET / r))`` cells
    (at most :data:`LIFTED_MAX_SPLIT`); every cell halved if that splits none."""
    new = [cells[0].lo]
    for cell, r in zip(cells, ratios):
        k = 1 if r >= 1.0 else int(min(LIFTED_MAX_SPLIT, np.ceil(np.sqrt(LIFTED_SPLIT_TARGET / max(r, 1e-300)))))
        new += list(np.linspace(cell.lo, cell.hi, k + 1)[1:])
    edges = np.array(new)
    if edges.size == len(cells) + 1:
        old = np.array([cells[0].lo] + [c.hi for c in cells])
        edges = np.sort(np.concatenate([old, 0.5 * (old[:-1] + old[1:])]))
    return edges


def lifted_margins(loop, P, p_bar, t, edges, eps) -> tuple[Margin, ...]:
    """Every asserted inequality recomputed from the loop (eigenvalues, :func:`margin_of`).

    ``p_bar`` is the bound the certificate claims (``P < p_bar I``, strictly); the cell LMIs are
    rechecked with it and without the solver's margin ``mu``.
    """
    A, Acl, _ = balanced_data(loop, t)
    P = np.asarray(P, float)
    out = [margin_of("P > 0", P), margin_of("p_bar I - P > 0", p_bar * np.eye(P.shape[0]) - P)]
    for name, M in lifted_lmis(lifted_cells(A, Acl, edges), P, p_bar, eps, mu=0.0):
        out.append(margin_of(name, M))
    return tuple(out)


def lifted_feasible(loop, tau: float, edges0=None, t=None, refine: bool = True) -> LiftedSolution:
    """The lifted LMIs at ``tau``: first ``P`` from point LMIs, covered in numpy (:func:`_point_search`);
    then, if that fails and ``refine``, the max-theta SDP on cells refined until the bounded LMIs hold (or
    its ``P`` can be covered) or the grid is too fine (:data:`LIFTED_MAX_CELLS`; slow: one solve over every
    cell per round)."""
    A, Acl, t = balanced_data(loop, t)
    eps = LIFTED_DECAY_FRACTION * max(-float(np.max(np.linalg.eigvals(Acl).real)), 0.0)
    edges = (np.linspace(0.0, np.sqrt(tau), LIFTED_INITIAL_CELLS + 1) if edges0 is None
             else np.asarray(edges0, float) * (np.sqrt(tau) / edges0[-1]))
    edges[-1] = cover(tau, edges[-1])
    t0, reason = time.perf_counter(), ""
    if not eps > 0:
        return LiftedSolution(CertificateStatus.NOT_CERTIFIED, "lifted: A + BKC is not Hurwitz", tau, None, None, t,
                              edges, eps)
    sol = _point_search(loop, A, Acl, tau, t, edges, eps, t0)
    if sol.status is CertificateStatus.CERTIFIED:
        return sol
    if not refine:
        return replace(sol, reason=f"lifted: not certified at tau = {tau:.6g}: {sol.reason}")
    for _ in range(LIFTED_REFINE_ROUNDS):
        cells = lifted_cells(A, Acl, edges)
        out, got = _solve(cells, A.shape[0], eps)
        if got is None or not got[1] > 0:
            status = out.status if out.status is not CertificateStatus.CERTIFIED else CertificateStatus.NOT_CERTIFIED
            why = out.reason if got is None else f"theta = {got[1]:.3g}: no P with negative definite point LMIs"
            return LiftedSolution(status, f"lifted: not certified at tau = {tau:.6g} on {len(cells)} cells ({why})",
                                  tau, None, None, t, edges, eps, solve_time=time.perf_counter() - t0)
        P, theta = got
        if out.status is CertificateStatus.CERTIFIED and theta >= 1.0:
            pb = float(np.linalg.eigvalsh(P)[-1]) * (1.0 + LIFTED_MARGIN_REL)   # the claimed P < p_bar I
            margins = lifted_margins(loop, P, pb, t, edges, eps)
            bad = [m for m in margins if not m.ok]
            if not bad:
                return LiftedSolution(CertificateStatus.CERTIFIED,
                                      f"lifted: {len(cells)} cells, every LMI holds (theta = {theta:.3g}) with "
                                      f"recomputed margins", tau, P, pb, t, edges, eps, margins,
                                      time.perf_counter() - t0, edges)
            reason = f"recomputed margin of '{bad[0].name}' fails ({bad[0].value:.3e} <= {bad[0].required:.3e})"
        elif out.status is CertificateStatus.CERTIFIED:
            sol, _ = _covered(loop, A, Acl, P, tau, t, edges, eps, t0, f"{len(cells)}-cell")
            if sol.status is CertificateStatus.CERTIFIED:
                return sol
            reason = f"theta = {theta:.3g} < 1 on {len(cells)} cells; {sol.reason}"
        else:
            reason = f"theta = {theta:.3g} < 1 ({out.cvxpy_status})"
        edges = _refine(cells, cell_ratios(cells, P, eps))    # an inaccurate point still guides the split
        edges[-1] = cover(tau, edges[-1])
        if len(edges) - 1 > LIFTED_MAX_CELLS:
            reason = f"more than {LIFTED_MAX_CELLS} cells needed (last: {reason})"
            break
    return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"lifted: not certified at tau = {tau:.6g}: "
                          f"{reason or 'refinement did not close'}", tau, None, None, t, edges, eps,
                          solve_time=time.perf_counter() - t0)


def _point_search(loop, A, Acl, tau, t, edges, eps, t0) -> LiftedSolution:
    """The point-LMI phase of :func:`lifted_feasible`: ``P`` from the max-theta SDP on the point LMIs
    ``M(h_i) + eps P + theta c_2 I <= 0`` at the grid points (:class:`~._lifted_sdp.PointSDP`: ``n`` rows,
    no Taylor terms, so small and well conditioned; ``c_2`` weights each point by how fast ``N`` can change
    there), then covered in numpy; where ``P`` fails the point LMI between grid points, or has the least
    room, the point is added and the SDP solved again."""
    pts = np.unique(np.asarray(edges, float))
    sol = None
    for _ in range(LIFTED_POINT_ROUNDS):
        cells = lifted_cells(A, Acl, pts)
        c2 = [cells[0].c2] + [c.c2 for c in cells]              # point i: the cell that ends there
        points = [(_phis(A, float(s) ** 2)[1] @ Acl, float(s) ** 2, c) for s, c in zip(pts, c2)]
        out, got = PointSDP(points, A.shape[0], eps, LIFTED_MARGIN_REL).solve("lifted points")
        if got is None or out.status is not CertificateStatus.CERTIFIED or not got[1] > 0:
            why = out.reason if got is None else f"theta = {got[1]:.3g} ({out.cvxpy_status})"
            return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"point LMIs on {pts.size} points: {why}", tau,
                                  None, None, t, pts, eps, solve_time=time.perf_counter() - t0)
        sol, more = _covered(loop, A, Acl, got[0], tau, t, pts, eps, t0, f"point-LMI ({pts.size} points)")
        if sol.status is CertificateStatus.CERTIFIED or not more:
            return sol
        pts = np.unique(np.concatenate([pts, more]))
    return sol


def _covered(loop, A, Acl, P, tau, t, edges, eps, t0, grid: str) -> tuple[LiftedSolution, tuple]:
    """The cells for a fixed, solved ``P``, refined in numpy (:func:`~._lifted_cover.cover_interval`) from
    ``edges``, and the margins rechecked on them: ``(solution, points where P fails or is tightest)``."""
    a, nacl = float(np.linalg.norm(A, "fro")), float(np.linalg.norm(Acl, "fro"))
    pb = float(np.linalg.eigvalsh(P)[-1]) * (1.0 + LIFTED_MARGIN_REL)
    got = cover_interval(lambda lo, hi: cell_local(A, Acl, lo, hi),
                         lambda emax, his: [cell_c2(a, nacl, float(e), float(h)) for e, h in zip(emax, his)],
                         affine_ends, P, pb, eps, LIFTED_MARGIN_REL, edges, LIFTED_SPLIT_TARGET, LIFTED_MAX_SPLIT)
    if got.edges is None:
        return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"covering for the P of the {grid} solve: "
                              f"{got.reason}", tau, None, None, t, edges, eps,
                              solve_time=time.perf_counter() - t0), got.failed_at
    margins = lifted_margins(loop, P, pb, t, got.edges, eps)
    bad = [m for m in margins if not m.ok]
    if bad:
        return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"covering for the P of the {grid} solve: "
                              f"recomputed margin of '{bad[0].name}' fails ({bad[0].value:.3e} <= "
                              f"{bad[0].required:.3e})", tau, None, None, t, got.edges, eps,
                              solve_time=time.perf_counter() - t0), ()
    return LiftedSolution(CertificateStatus.CERTIFIED, f"lifted: {len(got.edges) - 1} cells covered for the P of "
                          f"the {grid} solve, every LMI holds with recomputed margins", tau,
                          P, pb, t, got.edges, eps, margins, time.perf_counter() - t0, edges), ()


def lifted_tau(loop, tau_max: float, steps: int = LIFTED_BISECTION_STEPS):
    """Largest certified tau by bisection on ``(0, tau_max)``: ``(best solution or None, trace)``.

    The bisection's highest possible value, ``(1 - 2^-steps) tau_max`` (every step certified), is tried
    first, in each of the coordinates of :func:`lifted_coordinates` in turn: the lifted method usually
    certifies it (all six loops of ``tightness_table_n4.csv``), and then one feasibility search replaces
    ``steps`` of them with the same result.  Which coordinates suit a loop is not known beforehand
    (``random-008``: the top fails after 129 s in the balanced ones and certifies in 0.6 s in the Lyapunov
    ones), hence all tops before any bisection, and in two passes: the point phase alone
    (``refine=False`` of :func:`lifted_feasible`, under a second in most loops) in every coordinates, then
    with the slow cell refinement (``random-021``: 68 s failing in the balanced coordinates before 0.4 s
    certifying in the Lyapunov ones).  If every top fails, the bisection runs from
    ``tau_max / 2`` for at most ``steps`` steps, until the bracket is below :data:`LIFTED_BISECTION_RTOL` of
    its upper end, in each coordinates in turn, each starting above the best tau found so far.
    """
    trace = []
    top = float(tau_max) * (1.0 - 2.0 ** -int(steps))
    candidates = lifted_coordinates(loop)
    for refine in (False, True):                 # the cheap point phase in every coordinates first
        for coords in candidates:
            sol = lifted_feasible(loop, top, t=coords, refine=refine)
            trace.append(sol)
            if sol.status is CertificateStatus.CERTIFIED:
                return sol, trace
    best = None
    for coords in candidates:
        got, more = _bisect(loop, top, steps, coords, 0.0 if best is None else best.tau)
        trace += more
        if got is not None and (best is None or got.tau > best.tau):
            best = got
    return best, trace


def _bisect(loop, hi: float, steps: int, coords, lo: float):
    """Bisection on ``(lo, hi)`` in the coordinates ``coords`` (see :func:`lifted_tau`)."""
    best, edges, trace = None, None, []
    for _ in range(steps):
        if hi - lo <= LIFTED_BISECTION_RTOL * hi:
            break
        mid = 0.5 * (lo + hi) if lo > 0 else 0.5 * hi
        sol = lifted_feasible(loop, mid, edges, t=coords)
        trace.append(sol)
        if sol.status is CertificateStatus.CERTIFIED:
            lo, best, edges = mid, sol, sol.sdp_edges
        else:
            hi = mid
    return best, trace
