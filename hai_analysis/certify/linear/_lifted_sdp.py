"""The lifted method's SDP assembled directly for Clarabel (no cvxpy), in max-theta form.

Variables ``x = [svec-entries of P; theta]``: ``P = sum_l x_l B_l`` over the symmetric basis ``B_l``
(``E_ii``, or ``E_ij + E_ji`` for ``i < j``, in Clarabel's svec order), so ``x_l = P_ij``.  Cones, each
``M(x) = M_0 + sum_l x_l M_l >= 0`` written ``b - A x`` with ``b = svec(M_0)`` and ``A[:, l] = -svec(M_l)``:

* ``I - P >= 0`` (the normalisation ``p_bar = 1``: the LMIs are homogeneous in ``(P, p_bar)``);
* per cell and end, ``-N(P) - (theta c + mu) I >= 0`` with ``N(P) = [[K11'P + P K11 + eps P, K12'P],
  [P K12, -P]]`` and ``c = (w^2/2) c_2`` the cell's Taylor coefficient
  (:func:`~hai_analysis.certify.linear._lifted.cell_ends`).

The Taylor coefficients enter divided by their largest, ``theta_scale`` (the variable is
``theta' = theta theta_scale``): on a coarse grid ``c`` reaches 1e6 and ``theta`` 1e-6, and the unscaled
solve ended ``AlmostSolved`` (``random-019``, 7 states) where the scaled one is ``Solved``.

Objective: maximise ``theta``.  ``theta >= 1`` means that every bounded LMI of
:func:`~hai_analysis.certify.linear._lifted.lifted_lmis` holds with ``p_bar = 1`` and margin ``mu``; ``theta < 1``
says by how much the Taylor terms are too large, and the cells whose own ratio (slack over ``c``) is below 1
are the ones to split.  The lower-right block forces ``P >= (theta c + mu) I > 0``.  Maximising the worst
ratio is better conditioned than minimising ``p_bar`` under ``P >= I`` (the earlier form: its solves ended
``AlmostSolved`` near the feasibility limit, and it needed a second, point-LMI solve to guide the cells).

Both SDPs are read from the claims of :mod:`._lifted_claims` with affine unknowns
(:func:`~hai_analysis.certify.core.conic_data`); nothing here restates an inequality.

A solve is only a candidate: the caller recomputes every margin in numpy
(:func:`~hai_analysis.certify.linear._lifted.lifted_margins`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._lifted_claims import end_claim, point_claim
from ..core import AFFINE, AffineMatrix, Bound, conic_data
from ..core._clarabel import RETRY_SETTINGS, solve_clarabel, svec_pairs
from ..core._status import SolveOutcome

__all__ = ["LiftedSDP", "PointSDP"]


class _Unknowns:
    """``x = [P_ij for (i, j) in svec order; theta']``: ``P`` and the Taylor weight ``theta = theta' / scale``."""

    def __init__(self, n: int, theta_scale: float):
        self.rows, self.cols, _ = svec_pairs(n)
        nb = self.rows.size
        self.n, self.n_vars, self.theta_scale = n, nb + 1, float(theta_scale)
        idx = np.empty((n, n), dtype=np.int64)
        idx[self.rows, self.cols] = idx[self.cols, self.rows] = np.arange(nb)
        vec = idx.reshape(-1, order="F")
        expand = sp.csr_matrix((np.ones(n * n), (np.arange(n * n), vec)), shape=(n * n, self.n_vars))
        self.P = AffineMatrix.variable(expand, (n, n))
        self.theta = AffineMatrix.scalar(nb, self.n_vars, 1.0 / self.theta_scale)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        P = np.zeros((self.n, self.n))
        P[self.rows, self.cols] = x[:-1]
        P[self.cols, self.rows] = x[:-1]
        return P, float(x[-1]) / self.theta_scale


def _scale(cs) -> float:
    return max([float(c) for c in cs if float(c) > 0], default=1.0)


class LiftedSDP:
    """Clarabel data of the lifted LMIs on a set of cells; :meth:`solve` returns ``(outcome, (P, theta))``.

    The cones are ``I - P >= 0`` (a :class:`~hai_analysis.certify.core.Bound`) and, per cell end,
    :func:`~._lifted_claims.end_claim` with the weight ``theta`` and the search's margin ``mu I``.

    Parameters
    ----------
    ends : sequence of (K11, K12, c)
        For every cell end, the matrices of the affine part (:func:`~hai_analysis.certify.linear._lifted._ends`)
        and the Taylor coefficient ``c`` of ``p_bar I``.
    n : int
        State dimension.
    eps : float
        Decay rate of ``V`` at samples.
    mu : float
        Margin of every cell LMI (relative to ``p_bar = 1``).
    """

    def __init__(self, ends, n: int, eps: float, mu: float):
        ends = list(ends)
        u = _Unknowns(n, _scale(c for _, _, c in ends))
        margin = mu * np.eye(2 * n)
        claims = [end_claim(f"end {i}", K11, K12, float(c), u.P, u.theta, eps, AFFINE, margin)
                  for i, (K11, K12, c) in enumerate(ends)]
        self._setup(u, claims)

    def _setup(self, u: _Unknowns, claims) -> None:
        self._u, self.n, self.n_vars, self.theta_scale = u, u.n, u.n_vars, u.theta_scale
        self._data = conic_data([Bound("I - P", np.eye(u.n) - u.P), *claims], u.n_vars)
        self._q = np.zeros(u.n_vars)
        self._q[-1] = -1.0                                          # max theta
        self._P = sp.csc_matrix((u.n_vars, u.n_vars))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """``(P, theta)`` of a solution vector."""
        return self._u.unpack(x)

    def solve(self, block: str, retries: tuple[dict, ...] = RETRY_SETTINGS
              ) -> tuple[SolveOutcome, tuple[np.ndarray, float] | None]:
        """Solve (Clarabel settings tried in turn, :func:`~.core._clarabel.solve_clarabel`); the outcome and
        ``(P, theta)`` when the solver returned a point (optimal or inaccurate)."""
        d = self._data
        out, x = solve_clarabel(self._P, self._q, d.A, d.b, list(d.cones), block, retries)
        if x is None or not np.all(np.isfinite(x)):
            return out, None
        return out, self.unpack(x)

    def solve_feasible(self, theta_min: float, block: str, retries: tuple[dict, ...] = RETRY_SETTINGS
                       ) -> tuple[SolveOutcome, tuple[np.ndarray, float] | None]:
        """The feasibility form: any point with ``theta >= theta_min``, no objective.

        A different formulation for when the max-theta solve ends inaccurate: near its optimum the
        interior-point method can stall just short of the tolerances (``r083-n22m2``, 22 states: duality gap
        1e-7 against 1e-8), while a feasibility problem with ``theta_min`` below the optimum has an interior
        and is solved to full accuracy.  Its point is a candidate like any other (rechecked by the caller).
        """
        d = self._data
        extra = conic_data([Bound("theta >= theta_min", self._u.theta - float(theta_min))], self.n_vars)
        A = sp.vstack([d.A, extra.A], format="csc")
        b = np.concatenate([d.b, extra.b])
        out, x = solve_clarabel(self._P, np.zeros(self.n_vars), A, b, [*d.cones, *extra.cones], block, retries)
        if x is None or not np.all(np.isfinite(x)):
            return out, None
        return out, self.unpack(x)


class PointSDP(LiftedSDP):
    """The max-theta SDP on point LMIs in their ``n x n`` form, no Schur complement (``P`` enters
    ``Gamma' P Gamma`` linearly): per point ``h``, :func:`~._lifted_claims.point_claim` with the weight
    ``theta`` and the margin ``mu I``, and ``I - P >= 0``.

    Only a source of ``P`` for the numpy covering (:mod:`~hai_analysis.certify.linear._lifted_cover`), which proves
    the ``2n``-row bounded LMIs: cones of ``n`` rows instead of ``2n`` cut the solve of the 30-state loop
    of the tests from 95 s to about a second.

    Parameters
    ----------
    points : sequence of (Psi, h, c)
        ``Psi(h)``, ``h`` and the weight ``c`` of ``theta`` at every point.
    n, eps, mu
        As for :class:`LiftedSDP`.
    """

    def __init__(self, points, n: int, eps: float, mu: float):
        points = list(points)
        u = _Unknowns(n, _scale(c for _, _, c in points))
        margin = mu * np.eye(n)
        claims = [point_claim(f"point h = {float(h):.6g}", Psi, float(h), float(c), u.P, u.theta, eps, AFFINE,
                              margin) for Psi, h, c in points]
        self._setup(u, claims)
