"""The lifted method's search: ``P`` and the cells for one ``tau``, and the bisection on ``tau``.

The LMIs and the claim they prove: :mod:`hai_analysis.certify.linear._lifted`.

For one ``tau`` (:func:`lifted_feasible`), in coordinates ``x = S x_b`` chosen for a small Taylor bound
(:func:`~hai_analysis.certify.linear._lifted.lifted_coordinates`; the claim does not depend on them):

1. **Point phase** (:func:`_point_search`).  ``P`` maximises ``theta`` subject to ``P <= I`` and, at 9 grid
   points ``h_i`` of ``[0, tau]`` (uniform in ``s = sqrt(h)``), ``M(h_i) + eps P + theta c_2 I <= 0`` in
   ``n``-row form (:class:`~hai_analysis.certify.linear._lifted_sdp.PointSDP`; ``c_2`` the Taylor coefficient there,
   so that the cells the point will need come out of similar width).  For that fixed ``P`` the cells are
   refined in numpy until every bounded cell LMI holds (:func:`~._lifted_cover.cover_interval`: two
   eigenvalue tests per cell, a cell of ratio ``r < 1`` split into ``ceil(sqrt(1.5 / r))``).  Where ``P``
   violates the point LMI between grid points, or the covering runs out of cells, that point is added and
   the SDP solved again (at most :data:`LIFTED_POINT_ROUNDS` times).  A max-theta solve that ends inaccurate
   with a positive ``theta`` is followed at once by the feasibility form at half that ``theta``
   (:meth:`~._lifted_sdp.LiftedSDP.solve_feasible`, every retry setting); the other Clarabel settings are
   tried on the max-theta form only when it gave no usable point (the 30-state loop of the tests: three
   inaccurate max-theta attempts took 53 s, the feasibility form 4 s).
2. **Cell phase** (only when the point phase fails, ``refine`` is set and the loop has at most
   :data:`LIFTED_CELL_PHASE_MAX_STATES` states): the max-theta SDP over the bounded LMIs of
   every cell (:class:`~hai_analysis.certify.linear._lifted_sdp.LiftedSDP`; homogeneous in ``(P, p)``, so ``p = 1``):
   ``theta >= 1`` is a candidate; otherwise its ``P`` is tried in the covering, and cells of ratio below 1 are
   split for the next round.  One solve over hundreds of ``2n``-row cones per round, hence second.

Every candidate is rechecked on its final cells without the solver
(:func:`~hai_analysis.certify.linear._lifted.lifted_margins`), and only ``P`` of a ``Solved`` SDP is used.
Why the point phase: the cell phase took 70 s (median) on 7-8-state loops of the 52-loop corpus and
ran out of 120 s on eight of them; the point phase certifies all 52 at ``1 - 2^-10`` of the periodic
limit, 7-8 states in about 0.6 s, and the 30-state loop of the tests in 16 s.  ``tau`` is bisected below
the exact periodic limit, its top value tried first (:func:`lifted_tau`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ._lifted import (LIFTED_DECAY_FRACTION, LIFTED_MARGIN_REL, _phis, affine_ends, cell_c2, cell_ends, cell_local,
                      cover, lifted_cells, lifted_lmis, lifted_margins)
from ._lifted_coords import LiftedCoordinates, balanced_data, lifted_coordinates, lifted_similarity, time_unit
from ..core._clarabel import RETRY_SETTINGS
from ._lifted_cover import cover_interval
from ._lifted_sdp import LiftedSDP, PointSDP
from ..core._status import CertificateStatus

__all__ = ["LiftedSolution", "lifted_feasible", "lifted_tau", "cell_ratios"]

#: Cells of the first grid on [0, sqrt(tau)].
LIFTED_INITIAL_CELLS = 8
#: Largest number of cells before a tau is given up.
LIFTED_MAX_CELLS = 400
#: Refinement rounds per tau.
LIFTED_REFINE_ROUNDS = 8
#: Largest factor by which one round splits a cell.
LIFTED_MAX_SPLIT = 32
#: Largest state dimension for the cell phase: one of its rounds solves an SDP over hundreds of 2n-row cones
#: (30-120 s at 7-8 states); above, a failed point phase is the answer.
LIFTED_CELL_PHASE_MAX_STATES = 8
#: Rounds of the point-LMI phase (:func:`_point_search`): points added where the covering fails.
LIFTED_POINT_ROUNDS = 6
#: When the point SDP ends inaccurate at ``theta``, a point with ``theta >= LIFTED_FEASIBLE_FRACTION theta`` is
#: asked for in feasibility form (:meth:`~._lifted_sdp.LiftedSDP.solve_feasible`).
LIFTED_FEASIBLE_FRACTION = 0.5
#: Bisection steps on tau in (0, periodic limit).
LIFTED_BISECTION_STEPS = 10
#: Once the top of the bisection has failed, it stops when ``hi - lo <= LIFTED_BISECTION_RTOL hi``: each
#: failing step refines to more than LIFTED_MAX_CELLS cells (100-120 s on a 5-state corpus loop), and the
#: last steps of ten would move tau* by less than this fraction.
LIFTED_BISECTION_RTOL = 2.0 ** -6
#: A cell whose ratio r (its slack over its Taylor term, at the max-theta solution) is below 1 is split into
#: ceil(sqrt(LIFTED_SPLIT_TARGET / r)) cells: the Taylor term shrinks with the square of the width.
LIFTED_SPLIT_TARGET = 1.5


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
    t : LiftedCoordinates
        The coordinates ``x = S x_b`` and the time unit ``u``
        (:class:`~hai_analysis.certify.linear._lifted_coords.LiftedCoordinates`).
    edges : numpy.ndarray
        Cell edges on ``[0, sqrt(tau / u)]``.
    eps : float
        Decay rate of ``V`` at samples, per second.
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
    t: LiftedCoordinates
    edges: np.ndarray
    eps: float
    margins: tuple = ()
    solve_time: float = 0.0
    sdp_edges: np.ndarray | None = None


def _solve(cells, n: int, eps: float, mu: float):
    """Max-theta solve on ``cells`` (:class:`~._lifted_sdp.LiftedSDP`): ``(outcome, (P, theta) or None)``."""
    sdp = LiftedSDP([e[1:] for e in cell_ends(cells, 0.0)], n, eps, mu)
    return sdp.solve("lifted")


def cell_ratios(cells, P, eps: float, mu: float = LIFTED_MARGIN_REL) -> np.ndarray:
    """Per cell, ``(lambda_min(-N) - mu) / c`` at the worse end for ``p_bar = 1``: ``>= 1`` where the cell's
    Taylor term is covered (``inf`` for a cell of zero width)."""
    slack = [float(np.linalg.eigvalsh(M)[0]) - mu for _, M in lifted_lmis(cells, P, 0.0, eps, 0.0)]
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


def lifted_feasible(loop, tau: float, edges0=None, t=None, refine: bool = True,
                    eps: float | None = None) -> LiftedSolution:
    """The lifted LMIs at ``tau``: first ``P`` from point LMIs, covered in numpy (:func:`_point_search`);
    then, if that fails and ``refine``, the max-theta SDP on cells refined until the bounded LMIs hold (or
    its ``P`` can be covered) or the grid is too fine (:data:`LIFTED_MAX_CELLS`; slow: one solve over every
    cell per round).

    ``t`` are the coordinates and time unit (:class:`~._lifted_coords.LiftedCoordinates`; by default the
    first of :func:`~._lifted_coords.lifted_coordinates` in the unit :func:`~._lifted_coords.time_unit` of
    ``tau``); ``edges0`` a grid on ``s = sqrt(h / u)`` to start from, rescaled to ``tau``.  ``eps`` is the
    decay rate of ``V`` to certify, per second (default :data:`~._lifted.LIFTED_DECAY_FRACTION` times the
    decay rate of ``A + BKC``; :func:`~._lifted_rate.lifted_max_rate` maximises it).
    """
    t = lifted_similarity(loop, time_unit(tau)) if t is None else t
    sol = _feasible(loop, tau, edges0, t, refine, None if eps is None else float(eps) * t.unit)
    return replace(sol, eps=sol.eps / sol.t.unit)          # the search works in the unit, eps is per second


def _feasible(loop, tau: float, edges0, t, refine: bool, eps: float | None) -> LiftedSolution:
    """:func:`lifted_feasible` in the time unit ``t.unit`` (``eps`` per unit, given and of the result)."""
    A, Acl, t = balanced_data(loop, t)
    tau_u = tau / t.unit                                    # exact: the unit is a power of two
    lam = np.linalg.eigvals(Acl)
    if eps is None:
        eps = LIFTED_DECAY_FRACTION * max(-float(np.max(lam.real)), 0.0)
    mu = LIFTED_MARGIN_REL * float(np.max(np.abs(lam)))     # in units of 1/time, like M(h): scale-free
    edges = (np.linspace(0.0, np.sqrt(tau_u), LIFTED_INITIAL_CELLS + 1) if edges0 is None
             else np.asarray(edges0, float) * (np.sqrt(tau_u) / edges0[-1]))
    edges[-1] = cover(tau_u, edges[-1])
    t0, reason = time.perf_counter(), ""
    if not eps > 0:
        return LiftedSolution(CertificateStatus.NOT_CERTIFIED, "lifted: A + BKC is not Hurwitz", tau, None, None, t,
                              edges, eps)
    sol = _point_search(loop, A, Acl, tau, t, edges, eps, mu, t0)
    if sol.status is CertificateStatus.CERTIFIED:
        return sol
    if not refine or A.shape[0] > LIFTED_CELL_PHASE_MAX_STATES:
        return replace(sol, reason=f"lifted: not certified at tau = {tau:.6g}: {sol.reason}")
    for _ in range(LIFTED_REFINE_ROUNDS):
        cells = lifted_cells(A, Acl, edges)
        out, got = _solve(cells, A.shape[0], eps, mu)
        if got is None or not got[1] > 0:
            status = out.status if out.status is not CertificateStatus.CERTIFIED else CertificateStatus.NOT_CERTIFIED
            why = out.reason if got is None else f"theta = {got[1]:.3g}: no P with negative definite point LMIs"
            return LiftedSolution(status, f"lifted: not certified at tau = {tau:.6g} on {len(cells)} cells ({why})",
                                  tau, None, None, t, edges, eps, solve_time=time.perf_counter() - t0)
        P, theta = got
        if out.status is CertificateStatus.CERTIFIED and theta >= 1.0:
            pb = float(np.linalg.eigvalsh(P)[-1]) * (1.0 + LIFTED_MARGIN_REL)   # the claimed P < p_bar I
            margins = lifted_margins(loop, P, pb, t, edges, eps / t.unit)
            bad = [m for m in margins if not m.ok]
            if not bad:
                return LiftedSolution(CertificateStatus.CERTIFIED,
                                      f"lifted: {len(cells)} cells, every LMI holds (theta = {theta:.3g}) with "
                                      f"recomputed margins", tau, P, pb, t, edges, eps, margins,
                                      time.perf_counter() - t0, edges)
            reason = f"recomputed margin of '{bad[0].name}' fails ({bad[0].value:.3e} <= {bad[0].required:.3e})"
        elif out.status is CertificateStatus.CERTIFIED:
            sol, _ = _covered(loop, A, Acl, P, tau, t, edges, eps, mu, t0, f"{len(cells)}-cell")
            if sol.status is CertificateStatus.CERTIFIED:
                return sol
            reason = f"theta = {theta:.3g} < 1 on {len(cells)} cells; {sol.reason}"
        else:
            reason = f"theta = {theta:.3g} < 1 ({out.cvxpy_status})"
        edges = _refine(cells, cell_ratios(cells, P, eps, mu))    # an inaccurate point still guides the split
        edges[-1] = cover(tau_u, edges[-1])
        if len(edges) - 1 > LIFTED_MAX_CELLS:
            reason = f"more than {LIFTED_MAX_CELLS} cells needed (last: {reason})"
            break
    return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"lifted: not certified at tau = {tau:.6g}: "
                          f"{reason or 'refinement did not close'}", tau, None, None, t, edges, eps,
                          solve_time=time.perf_counter() - t0)


def _point_search(loop, A, Acl, tau, t, edges, eps, mu, t0) -> LiftedSolution:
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
        sdp = PointSDP(points, A.shape[0], eps, mu)
        out, got = sdp.solve("lifted points", RETRY_SETTINGS[:1])
        if out.status is not CertificateStatus.CERTIFIED and not (got is not None and got[1] > 0):
            out, got = sdp.solve("lifted points", RETRY_SETTINGS[1:])     # no usable point: other settings
        if out.status is not CertificateStatus.CERTIFIED and got is not None and got[1] > 0:
            first = out      # inaccurate near the optimum: a feasible point below it, in feasibility form
            out, got = sdp.solve_feasible(LIFTED_FEASIBLE_FRACTION * got[1], "lifted points (feasibility form)")
            out = replace(out, reason=f"{first.reason}; then {out.reason}") if out.status is not \
                CertificateStatus.CERTIFIED else out
        if got is None or out.status is not CertificateStatus.CERTIFIED or not got[1] > 0:
            why = out.reason if got is None else f"theta = {got[1]:.3g} ({out.cvxpy_status})"
            return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"point LMIs on {pts.size} points: {why}", tau,
                                  None, None, t, pts, eps, solve_time=time.perf_counter() - t0)
        sol, more = _covered(loop, A, Acl, got[0], tau, t, pts, eps, mu, t0, f"point-LMI ({pts.size} points)")
        if sol.status is CertificateStatus.CERTIFIED or not more:
            return sol
        pts = np.unique(np.concatenate([pts, more]))
    return sol


def _covered(loop, A, Acl, P, tau, t, edges, eps, mu, t0, grid: str) -> tuple[LiftedSolution, tuple]:
    """The cells for a fixed, solved ``P``, refined in numpy (:func:`~._lifted_cover.cover_interval`) from
    ``edges``, and the margins rechecked on them: ``(solution, points where P fails or is tightest)``."""
    a, nacl = float(np.linalg.norm(A, "fro")), float(np.linalg.norm(Acl, "fro"))
    pb = float(np.linalg.eigvalsh(P)[-1]) * (1.0 + LIFTED_MARGIN_REL)
    got = cover_interval(lambda lo, hi: cell_local(A, Acl, lo, hi),
                         lambda emax, his: [cell_c2(a, nacl, float(e), float(h)) for e, h in zip(emax, his)],
                         affine_ends, P, pb, eps, mu, edges, LIFTED_SPLIT_TARGET, LIFTED_MAX_SPLIT)
    if got.edges is None:
        return LiftedSolution(CertificateStatus.NOT_CERTIFIED, f"covering for the P of the {grid} solve: "
                              f"{got.reason}", tau, None, None, t, edges, eps,
                              solve_time=time.perf_counter() - t0), got.failed_at
    margins = lifted_margins(loop, P, pb, t, got.edges, eps / t.unit)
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
    candidates = lifted_coordinates(loop, time_unit(top))     # one unit for the whole bisection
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
