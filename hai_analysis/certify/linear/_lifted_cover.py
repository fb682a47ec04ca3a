"""Covering ``[0, sqrt(tau)]`` by cells for one fixed ``P``: the lifted method's refinement done in numpy.

The lifted LMIs (:mod:`hai_analysis.certify.linear._lifted`) on a cell ``[lo, hi]`` of ``s = sqrt(h)`` are, for
fixed ``P`` and ``p_bar``, two eigenvalue tests: with ``w`` the half-width and ``c_2`` the cell's
second-derivative bound,

    lambda_min(-(N(m) -/+ w N'(m))) >= ((w^2/2) c_2 + mu) p_bar.

Their *ratio* ``r = (lambda_min - mu p_bar) / ((w^2/2) c_2 p_bar)`` says how much of the Taylor term the
slack covers: ``r >= 1`` proves the cell.  A cell with ``0 < r < 1`` is split into
``ceil(sqrt(LIFTED_SPLIT_TARGET / r))`` cells (the Taylor term shrinks with the square of the width); a cell
whose affine ends are not negative definite is halved if ``P`` still satisfies the point LMI at its
midpoint, and otherwise ``P`` itself fails there and the covering stops.  No SDP is solved: the search
(:func:`~hai_analysis.certify.linear._lifted.lifted_feasible`) solves its max-theta SDP on a coarse grid and asks
this module to cover the interval with the ``P`` found, which needs far fewer and smaller solves than
refining the SDP's own grid (each solve's cost grows with its number of cells).

Refining never loosens a cell already proved: ``c_2`` depends on the running maximum of the cells' bounds
``||e^{A lo^2}||_F e^{||A||_F (hi^2 - lo^2)}`` of ``sup ||e^{Au}||``, and a piece's bound is at most its
parent's (``||e^{A u}||_2 <= e^{||A||_F u}``).  The result is still only a candidate: the caller recomputes
every LMI from the final edges (:func:`~hai_analysis.certify.linear._lifted.lifted_margins`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._lifted_claims import end_claim

__all__ = ["CoverResult", "cover_interval", "LIFTED_COVER_MAX_CELLS", "LIFTED_COVER_PASSES"]

#: Largest number of cells of a covering (each costs two eigenvalue tests here and in ``verify``).
LIFTED_COVER_MAX_CELLS = 2000
#: Refinement passes of one covering.
LIFTED_COVER_PASSES = 16


@dataclass(frozen=True)
class CoverResult:
    """Outcome of :func:`cover_interval`.

    Attributes
    ----------
    edges : numpy.ndarray or None
        Edges of a covering in which every cell's ratio is at least 1, or ``None``.
    failed_at : tuple of float
        Midpoints ``s`` where ``P`` violates the point LMI itself (the SDP's grid must be refined there), or,
        when the covering ran out of cells or passes, the midpoint of the cell of smallest ratio.
    reason : str
        Why there is no covering (empty when there is one).
    """

    edges: np.ndarray | None
    failed_at: tuple = ()
    reason: str = ""


def _lambda_min(K11, K12, P, eps) -> float:
    """``lambda_min(-sym N(P))`` of a cell end (:func:`~._lifted_claims.end_claim` without its Taylor term)."""
    return float(np.linalg.eigvalsh(end_claim("", K11, K12, 0.0, P, 0.0, eps).matrix)[0])


def cover_interval(cell_local, c2_of, ends_of, P, p_bar, eps, mu, edges, split_target, max_split,
                   max_cells: int = LIFTED_COVER_MAX_CELLS, passes: int = LIFTED_COVER_PASSES) -> CoverResult:
    """Refine ``edges`` until every cell's lifted LMIs hold for the fixed ``P`` (module docstring).

    Parameters
    ----------
    cell_local : callable ``(lo, hi) -> (e_bound, Psi, dPsi)``
        A cell's own data (:func:`~hai_analysis.certify.linear._lifted.cell_local`).
    c2_of : callable ``(emax, hi) -> c_2``
        The second-derivative bound from the running maximum of ``e_bound`` (vectorised).
    ends_of : callable ``(lo, hi, Psi, dPsi) -> [(K11, K12), (K11, K12)]``
        The affine part at the cell's two ends.
    P, p_bar, eps, mu
        The Lyapunov matrix, the claimed ``P < p_bar I``, the decay rate and the LMI margin.
    edges : array_like
        Initial edges on ``[0, sqrt(tau)]`` (the last one already covers ``tau``).
    split_target, max_split
        A cell of ratio ``r`` is split into ``min(max_split, ceil(sqrt(split_target / r)))`` cells.
    """
    edges = [float(e) for e in edges]
    cells = [(lo, hi, *cell_local(lo, hi)) for lo, hi in zip(edges[:-1], edges[1:])]
    proved = [False] * len(cells)
    for _ in range(passes):
        emax = np.maximum.accumulate(np.maximum(1.0, np.array([c[2] for c in cells])))
        c2 = c2_of(emax, np.array([c[1] for c in cells]))
        new, new_proved, failed, worst, worst_at = [], [], [], np.inf, 0.0
        for (lo, hi, e, Psi, dPsi), ok, c2k in zip(cells, proved, c2):
            if ok:
                new.append((lo, hi, e, Psi, dPsi))
                new_proved.append(True)
                continue
            w = 0.5 * (hi - lo)
            taylor = 0.5 * w * w * c2k * p_bar
            slack = min(_lambda_min(K11, K12, P, eps) for K11, K12 in ends_of(lo, hi, Psi, dPsi)) - mu * p_bar
            r = slack / taylor if taylor > 0 else (np.inf if slack > 0 else -np.inf)
            if r < worst:
                worst, worst_at = r, 0.5 * (lo + hi)
            if r >= 1.0:
                new.append((lo, hi, e, Psi, dPsi))
                new_proved.append(True)
                continue
            if r <= 0.0:
                m = 0.5 * (lo + hi)
                point = _lambda_min(Psi, m * Psi, P, eps) - mu * p_bar
                if not point > 0:
                    failed.append(m)
                    new.append((lo, hi, e, Psi, dPsi))
                    new_proved.append(False)
                    continue
                k = 2
            else:
                k = int(min(max_split, np.ceil(np.sqrt(split_target / r))))
            pts = np.linspace(lo, hi, k + 1)
            pts[0], pts[-1] = lo, hi
            for a, b in zip(pts[:-1], pts[1:]):
                new.append((float(a), float(b), *cell_local(float(a), float(b))))
                new_proved.append(False)
        cells, proved = new, new_proved
        if failed:
            return CoverResult(None, tuple(failed), f"P violates the point LMI at s = {failed[0]:.6g} "
                                                    f"({len(failed)} cells)")
        if all(proved):
            return CoverResult(np.array([cells[0][0]] + [c[1] for c in cells]))
        if len(cells) > max_cells:
            return CoverResult(None, (worst_at,), f"covering needs more than {max_cells} cells (worst ratio "
                                                  f"{worst:.3g} at s = {worst_at:.6g})")
    return CoverResult(None, (worst_at,), f"covering did not close in {passes} passes (worst ratio {worst:.3g} "
                                          f"at s = {worst_at:.6g})")
