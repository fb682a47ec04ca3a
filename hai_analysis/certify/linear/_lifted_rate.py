"""The lifted method's decay rate: the largest ``eps`` certified at a given ``tau``.

The lifted claim (:mod:`hai_analysis.certify.linear._lifted`) is ``V(x(t_k+1)) <= (1 - eps h_k) V(x(t_k))`` for
every interval ``h_k in (0, tau]``.  The search for ``tau`` certifies a small fixed ``eps``
(:data:`~._lifted.LIFTED_DECAY_FRACTION` of the decay rate of ``A + BKC``), which says little about how
fast the loop converges; :func:`lifted_max_rate` maximises it for the certified ``tau``, so that
``validate`` compares the observed decay with a rate that is as large as this ``V`` can prove.

``M(h) + eps P <= 0`` at ``h = 0`` reads ``A_cl'P + P A_cl <= -eps P``, so ``eps <= 2 alpha`` with ``alpha``
the decay rate of ``A_cl`` (``-max Re lambda``): the bisection is geometric on ``[eps_0, 2 alpha]`` and
feasibility is monotone in ``eps`` (a ``P`` for ``eps`` is one for every smaller ``eps``).  Every step is
a full :func:`~._lifted_search.lifted_feasible` in the coordinates and time unit of the given solution,
with its margins rechecked; the result is the last certified step.
"""

from __future__ import annotations

import numpy as np

from ._lifted_search import LiftedSolution, lifted_feasible
from ..core._status import CertificateStatus

__all__ = ["LIFTED_RATE_STEPS", "lifted_max_rate", "rate_bound"]

#: Geometric bisection steps on eps between the certified eps and its bound 2 alpha.
LIFTED_RATE_STEPS = 8


def rate_bound(loop) -> float:
    """``2 alpha``, with ``alpha = -max Re eig(A + BKC)``: no quadratic ``V`` decays faster along the loop at
    ``h -> 0`` (0 for a loop that is not Hurwitz)."""
    return 2.0 * max(-float(np.max(np.linalg.eigvals(loop.closed_loop_matrix).real)), 0.0)


def lifted_max_rate(loop, sol: LiftedSolution, steps: int = LIFTED_RATE_STEPS) -> tuple[LiftedSolution, list]:
    """The largest ``eps`` certified at ``sol.tau`` (module docstring): ``(solution, trace)``.

    Parameters
    ----------
    loop : LinearLoop
    sol : LiftedSolution
        A certified solution (of :func:`~._lifted_search.lifted_feasible` or ``lifted_tau``); its coordinates,
        time unit and last SDP grid are reused.  An uncertified one is returned unchanged.
    steps : int
        Bisection steps (:data:`LIFTED_RATE_STEPS`): the result is within a factor
        ``(2 alpha / eps_0)^(2^-steps)`` of the largest ``eps`` this search can certify.

    Returns
    -------
    tuple
        The certified solution with the largest ``eps`` found (``sol`` itself when no larger one certifies)
        and the solutions of every step.
    """
    if sol.status is not CertificateStatus.CERTIFIED:
        return sol, []
    best, lo, hi, trace = sol, float(sol.eps), rate_bound(loop), []
    if not hi > lo:
        return sol, []
    for _ in range(int(steps)):
        mid = float(np.sqrt(lo * hi))
        got = lifted_feasible(loop, sol.tau, best.sdp_edges, t=sol.t, refine=False, eps=mid)
        trace.append(got)
        if got.status is CertificateStatus.CERTIFIED:
            best, lo = got, mid
        else:
            hi = mid
    return best, trace
