"""The lifted method's SDP assembled directly for Clarabel (no cvxpy), in max-theta form.

Variables ``x = [svec-entries of P; theta]``: ``P = sum_l x_l B_l`` over the symmetric basis ``B_l``
(``E_ii``, or ``E_ij + E_ji`` for ``i < j``, in Clarabel's svec order), so ``x_l = P_ij``.  Cones, each
``M(x) = M_0 + sum_l x_l M_l >= 0`` written ``b - A x`` with ``b = svec(M_0)`` and ``A[:, l] = -svec(M_l)``:

* ``I - P >= 0`` (the normalisation ``p_bar = 1``: the LMIs are homogeneous in ``(P, p_bar)``);
* per cell and end, ``-N(P) - (theta c + mu) I >= 0`` with ``N(P) = [[K11'P + P K11 + eps P, K12'P],
  [P K12, -P]]`` and ``c = (w^2/2) c_2`` the cell's Taylor coefficient
  (:func:`~hai_analysis.certify._lifted.cell_ends`).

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
from ._status import SolveOutcome

__all__ = ["LiftedSDP"]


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
        rn, cn, wn = svec_pairs(n)
        eye_n, eye_2 = np.eye(n), np.eye(two)
        blocks, rhs, cones = [], [], []

        def cone(Ml: np.ndarray, Mt: np.ndarray, M0: np.ndarray, rr, cc, ww) -> None:
            # Ml: (nb, d, d) coefficients of the x_l; Mt: coefficient of theta; M0: constant
            A = np.empty((rr.size, self.n_vars))
            A[:, :nb] = -(Ml[:, rr, cc] * ww).T
            A[:, nb] = -Mt[rr, cc] * ww
            blocks.append(A)
            rhs.append(M0[rr, cc] * ww)
            cones.append(clarabel.PSDTriangleConeT(int(Mt.shape[0])))

        cone(-B, np.zeros((n, n)), eye_n, rn, cn, wn)               # I - P
        for K11, K12, c in ends:                                    # -N(P) - (theta c + mu) I
            top = np.einsum("ki,lkj->lij", K11, B)
            top = top + top.transpose(0, 2, 1) + eps * B
            off = np.einsum("ki,lkj->lij", K12, B)                  # K12' B_l
            N = np.empty((nb, two, two))
            N[:, :n, :n], N[:, :n, n:], N[:, n:, :n], N[:, n:, n:] = top, off, off.transpose(0, 2, 1), -B
            cone(-N, -c * eye_2, -mu * eye_2, r2, c2, w2)
        self._A = sp.csc_matrix(np.vstack(blocks))
        self._b = np.concatenate(rhs)
        self._cones = cones
        self._q = np.zeros(self.n_vars)
        self._q[nb] = -1.0                                          # max theta
        self._P = sp.csc_matrix((self.n_vars, self.n_vars))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """``(P, theta)`` of a solution vector."""
        P = np.zeros((self.n, self.n))
        P[self._rows, self._cols] = x[:-1]
        P[self._cols, self._rows] = x[:-1]
        return P, float(x[-1])

    def solve(self, block: str, retries: tuple[dict, ...] = RETRY_SETTINGS
              ) -> tuple[SolveOutcome, tuple[np.ndarray, float] | None]:
        """Solve (Clarabel settings tried in turn, :func:`~._clarabel.solve_clarabel`); the outcome and
        ``(P, theta)`` when the solver returned a point (optimal or inaccurate)."""
        out, x = solve_clarabel(self._P, self._q, self._A, self._b, self._cones, block, retries)
        if x is None or not np.all(np.isfinite(x)):
            return out, None
        return out, self.unpack(x)
