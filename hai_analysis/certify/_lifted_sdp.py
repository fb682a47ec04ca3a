"""The lifted method's SDP assembled directly for Clarabel (no cvxpy), in max-theta form.

Variables ``x = [svec-entries of P; theta]``: ``P = sum_l x_l B_l`` over the symmetric basis ``B_l``
(``E_ii``, or ``E_ij + E_ji`` for ``i < j``, in Clarabel's svec order), so ``x_l = P_ij``.  Cones, each
``M(x) = M_0 + sum_l x_l M_l >= 0`` written ``b - A x`` with ``b = svec(M_0)`` and ``A[:, l] = -svec(M_l)``:

* ``I - P >= 0`` (the normalisation ``p_bar = 1``: the LMIs are homogeneous in ``(P, p_bar)``);
* per cell and end, ``-N(P) - (theta c + mu) I >= 0`` with ``N(P) = [[K11'P + P K11 + eps P, K12'P],
  [P K12, -P]]`` and ``c = (w^2/2) c_2`` the cell's Taylor coefficient
  (:func:`~hai_analysis.certify._lifted.cell_ends`).

The Taylor coefficients enter divided by their largest, ``theta_scale`` (the variable is
``theta' = theta theta_scale``): on a coarse grid ``c`` reaches 1e6 and ``theta`` 1e-6, and the unscaled
solve ended ``AlmostSolved`` (``random-019``, 7 states) where the scaled one is ``Solved``.

Objective: maximise ``theta``.  ``theta >= 1`` means that every bounded LMI of
:func:`~hai_analysis.certify._lifted.lifted_lmis` holds with ``p_bar = 1`` and margin ``mu``; ``theta < 1``
says by how much the Taylor terms are too large, and the cells whose own ratio (slack over ``c``) is below 1
are the ones to split.  The lower-right block forces ``P >= (theta c + mu) I > 0``.  Maximising the worst
ratio is better conditioned than minimising ``p_bar`` under ``P >= I`` (the earlier form: its solves ended
``AlmostSolved`` near the feasibility limit, and it needed a second, point-LMI solve to guide the cells).

A solve is only a candidate: the caller recomputes every margin in numpy
(:func:`~hai_analysis.certify._lifted.lifted_margins`).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from ._clarabel import RETRY_SETTINGS, solve_clarabel, svec_pairs
from .core._status import SolveOutcome

__all__ = ["LiftedSDP", "PointSDP"]


def _basis(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(B, rows, cols)``: the symmetric basis ``B_l`` (shape ``(nb, n, n)``) and its svec positions."""
    rows, cols, _ = svec_pairs(n)
    B = np.zeros((rows.size, n, n))
    B[np.arange(rows.size), rows, cols] = 1.0
    B[np.arange(rows.size), cols, rows] = 1.0
    return B, rows, cols


class LiftedSDP:
    """Clarabel data of the lifted LMIs on a set of cells; :meth:`solve` returns ``(outcome, (P, theta))``.

    Parameters
    ----------
    ends : sequence of (K11, K12, c)
        For every cell end, the matrices of the affine part (:func:`~hai_analysis.certify._lifted._ends`)
        and the Taylor coefficient ``c`` of ``p_bar I``.
    n : int
        State dimension.
    eps : float
        Decay rate of ``V`` at samples.
    mu : float
        Margin of every cell LMI (relative to ``p_bar = 1``).
    """

    def __init__(self, ends, n: int, eps: float, mu: float):
        B, self._rows, self._cols = _basis(n)
        nb, two = B.shape[0], 2 * n
        self.n, self.n_vars = n, nb + 1
        r2, c2, w2 = svec_pairs(two)
        eye_2 = np.eye(two)
        cone = self._start(B)

        cs = [float(c) for _, _, c in ends]
        self.theta_scale = max([c for c in cs if c > 0], default=1.0)
        for (K11, K12, _), c in zip(ends, cs):                      # -N(P) - (theta' c / scale + mu) I
            c = c / self.theta_scale
            top = np.einsum("ki,lkj->lij", K11, B)
            top = top + top.transpose(0, 2, 1) + eps * B
            off = np.einsum("ki,lkj->lij", K12, B)                  # K12' B_l
            N = np.empty((nb, two, two))
            N[:, :n, :n], N[:, :n, n:], N[:, n:, :n], N[:, n:, n:] = top, off, off.transpose(0, 2, 1), -B
            cone(-N, -c * eye_2, -mu * eye_2, r2, c2, w2)
        self._finish()

    def _start(self, B: np.ndarray):
        """Begin the data with the cone ``I - P``; returns ``cone(Ml, Mt, M0, rows, cols, weights)``, which
        appends ``M0 + sum_l x_l Ml[l] + theta Mt >= 0`` in svec form."""
        n, nb = self.n, B.shape[0]
        self._blocks, self._rhs, self._cone_list = [], [], []

        def cone(Ml: np.ndarray, Mt: np.ndarray, M0: np.ndarray, rr, cc, ww) -> None:
            A = np.empty((rr.size, self.n_vars))
            A[:, :nb] = -(Ml[:, rr, cc] * ww).T
            A[:, nb] = -Mt[rr, cc] * ww
            self._blocks.append(A)
            self._rhs.append(M0[rr, cc] * ww)
            self._cone_list.append(clarabel.PSDTriangleConeT(int(Mt.shape[0])))

        cone(-B, np.zeros((n, n)), np.eye(n), *svec_pairs(n))      # I - P
        return cone

    def _finish(self) -> None:
        self._A = sp.csc_matrix(np.vstack(self._blocks))
        self._b = np.concatenate(self._rhs)
        self._cones = self._cone_list
        self._q = np.zeros(self.n_vars)
        self._q[-1] = -1.0                                          # max theta
        self._P = sp.csc_matrix((self.n_vars, self.n_vars))
        del self._blocks, self._rhs, self._cone_list

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """``(P, theta)`` of a solution vector."""
        P = np.zeros((self.n, self.n))
        P[self._rows, self._cols] = x[:-1]
        P[self._cols, self._rows] = x[:-1]
        return P, float(x[-1]) / self.theta_scale

    def solve(self, block: str, retries: tuple[dict, ...] = RETRY_SETTINGS
              ) -> tuple[SolveOutcome, tuple[np.ndarray, float] | None]:
        """Solve (Clarabel settings tried in turn, :func:`~._clarabel.solve_clarabel`); the outcome and
        ``(P, theta)`` when the solver returned a point (optimal or inaccurate)."""
        out, x = solve_clarabel(self._P, self._q, self._A, self._b, self._cones, block, retries)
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
        row = sp.csc_matrix(([-1.0], ([0], [self.n_vars - 1])), shape=(1, self.n_vars))
        A = sp.vstack([self._A, row], format="csc")
        b = np.concatenate([self._b, [-float(theta_min) * self.theta_scale]])
        cones = [*self._cones, clarabel.NonnegativeConeT(1)]
        out, x = solve_clarabel(self._P, np.zeros(self.n_vars), A, b, cones, block, retries)
        if x is None or not np.all(np.isfinite(x)):
            return out, None
        return out, self.unpack(x)


class PointSDP(LiftedSDP):
    """The max-theta SDP on point LMIs in their ``n x n`` form, no Schur complement (``P`` enters
    ``Gamma' P Gamma`` linearly): per point ``h``, ``-(Psi'P + P Psi + h Psi'P Psi + eps P) - (theta c + mu) I
    >= 0`` (``= -((Gamma(h)'P Gamma(h) - P)/h + eps P)``), and ``I - P >= 0``.

    Only a source of ``P`` for the numpy covering (:mod:`~hai_analysis.certify._lifted_cover`), which proves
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
        B, self._rows, self._cols = _basis(n)
        self.n, self.n_vars = n, B.shape[0] + 1
        rn, cn, wn = svec_pairs(n)
        eye = np.eye(n)
        cone = self._start(B)
        cs = [float(c) for _, _, c in points]
        self.theta_scale = max([c for c in cs if c > 0], default=1.0)
        for (Psi, h, _), c in zip(points, cs):
            PB = np.einsum("ki,lkj->lij", Psi, B)                   # Psi' B_l
            M = PB + PB.transpose(0, 2, 1) + float(h) * np.einsum("lij,jk->lik", PB, Psi) + eps * B
            cone(-M, -(c / self.theta_scale) * eye, -mu * eye, rn, cn, wn)
        self._finish()
