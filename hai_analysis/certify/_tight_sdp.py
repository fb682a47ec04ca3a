"""The tight method's SDP assembled directly for Clarabel (sparse data, built once per loop).

The problem is the one of :mod:`hai_analysis.certify._tight` in balanced, time-normalised coordinates
(``Fn = T^-1 F T / omega``, time ``s = eta / tau`` on ``[0, 1]``, parameter ``tau_n = tau omega``):

* variables: the upper triangles of ``P_0 .. P_N`` (``P_0`` without its ``x``-``e`` block, which is
  structurally zero: ``n p`` fewer variables and ``P_0`` is block diagonal) and ``s``;
* ``P_k - I >= 0`` and ``s I - P_k >= 0`` (for ``P_0`` one cone per diagonal block);
* on each segment, at both ends ``Q``: ``-(sign N (P_k+1 - P_k) + tau_n (Fn'Q + Q Fn)) - tau_n I >= 0``;
* jumps: ``(1 - mu_k) P_k - J'P_0 J >= 0`` (elapsed) or ``P_0 - J'P_k J - mu_k P_k >= 0`` (remaining),
  ``mu_k = JUMP_MARGIN k / N``;
* objective ``min s`` (the condition number of the ``P_k``).

Every cone is a :class:`clarabel.PSDTriangleConeT` in Clarabel's ``svec`` form (upper triangle by
columns, off-diagonal entries times ``sqrt 2``).  The constraint matrix is ``A0 + tau_n A1``,
assembled once from Kronecker forms with :mod:`scipy.sparse`; a solve at another
``tau`` only recombines the two.  The data take ``O(N d^3)`` entries for dense ``F``; Clarabel's KKT
system adds a dense block of ``(d (d + 1) / 2)^2`` entries per cone and its fill, which dominates (see the
tight paragraph of ``docs/certify.md``).

A solve is only a candidate: the caller maps the solution back and recomputes every margin in numpy.
The Clarabel status goes through the same table as cvxpy's interface
(:data:`CLARABEL_STATUS_TO_CVXPY`) and then :data:`~hai_analysis.certify.core._status.CVXPY_STATUS_TABLE`,
so statuses map exactly as for a cvxpy solve (inaccurate never certifies).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from ._clarabel import CLARABEL_STATUS_TO_CVXPY, DIRECT_SOLVE_METHOD, solve_clarabel, svec_index
from ._clarabel import svec_rows as _svec_rows
from .core._status import CertificateStatus, SolveOutcome

__all__ = ["TightSDP", "CLARABEL_STATUS_TO_CVXPY", "DIRECT_SOLVE_METHOD", "svec_index", "cascade_basis"]

#: Relative singular-value threshold below which an ``e`` direction is taken not to feed back (cascade).
CASCADE_RANK_RTOL = 1e-11


class _Layout:
    """Variable layout: the free upper-triangle entries of every ``P_k`` and the bound ``s`` (last)."""

    def __init__(self, d: int, n: int, segments: int):
        self.d, self.n, self.N = d, n, segments
        self.offsets, self.maps = [], []           # maps[k]: (d*d,) variable index of vec entry, -1 if zero
        pos = 0
        for k in range(segments + 1):
            m = -np.ones((d, d), dtype=np.int64)
            for j in range(d):
                for i in range(j + 1):
                    if k == 0 and i < n <= j:       # structural zero x-e block of P(0)
                        continue
                    m[i, j] = m[j, i] = pos
                    pos += 1
            self.maps.append(m.reshape(-1, order="F"))
            self.offsets.append(pos)
        self.s_index = pos
        self.n_vars = pos + 1

    def expand(self, k: int) -> sp.csr_matrix:
        """Sparse ``E_k`` with ``vec(P_k) = E_k x``."""
        m = self.maps[k]
        keep = np.flatnonzero(m >= 0)
        return sp.csr_matrix((np.ones(keep.size), (keep, m[keep])), shape=(m.size, self.n_vars))

    def unpack(self, x: np.ndarray) -> list[np.ndarray]:
        """The matrices ``P_k`` of a solution vector (``P_0``'s x-e block exactly zero)."""
        out = []
        for m in self.maps:
            v = np.where(m >= 0, x[np.maximum(m, 0)], 0.0)
            out.append(v.reshape(self.d, self.d, order="F"))
        return out


class TightSDP:
    """Clarabel data of the tight SDP for one normalised loop; :meth:`solve` at any ``tau_n``.

    Parameters
    ----------
    Fn : ndarray, shape (d, d)
        Flow matrix in balanced coordinates, time-normalised (``||Fn||_2 = 1``).
    J : ndarray, shape (d, d)
        Jump matrix (``J = diag(I_n, 0)``; diagonal, so unchanged by the balancing).
    n : int
        Number of plant states (the ``x`` block of ``xi``).
    segments : int
        Grid segments ``N``.
    timer : {"elapsed", "remaining"}
        Timer convention (see :mod:`hai_analysis.certify._tight`).
    jump_margin : float
        ``mu_k = jump_margin k / N``.
    """

    def __init__(self, Fn: np.ndarray, J: np.ndarray, n: int, segments: int, timer: str, jump_margin: float):
        d, N = Fn.shape[0], int(segments)
        self.layout = _Layout(d, n, N)
        self._rows0, self._rows1, self._c0, self._c1, self._cones, self.cone_sizes = [], [], [], [], [], []
        E = [self.layout.expand(k) for k in range(N + 1)]
        self._add_bounds(E, d, n)
        S = _svec_rows(d)
        sI = S @ np.eye(d).reshape(-1, order="F")
        zero = np.zeros_like(sI)
        eye_d, Ft = sp.identity(d, format="csr"), sp.csr_matrix(Fn.T)
        lyap = (sp.kron(eye_d, Ft) + sp.kron(Ft, eye_d)).tocsr()           # vec(Fn'Q + Q Fn)
        jtj = sp.kron(sp.csr_matrix(J.T), sp.csr_matrix(J.T)).tocsr()       # vec(J'Q J)
        sign = 1.0 if timer == "elapsed" else -1.0
        for k in range(N):                  # -(sign N (P_k+1 - P_k) + tau_n L(Q)) - tau_n I >= 0, Q at both ends
            dP = S @ (sign * N * (E[k + 1] - E[k]))
            for idx in (k, k + 1):
                self._add(dP, S @ (lyap @ E[idx]), zero, -sI, d)
        for k in range(1, N + 1):
            mu = jump_margin * k / N
            jm = (1.0 - mu) * E[k] - jtj @ E[0] if timer == "elapsed" else E[0] - jtj @ E[k] - mu * E[k]
            self._add(-(S @ jm), None, zero, zero, d)
        self._A0 = sp.vstack(self._rows0, format="csc")
        self._A1 = sp.vstack(self._rows1, format="csc")
        self._b0, self._b1 = np.concatenate(self._c0), np.concatenate(self._c1)
        del self._rows0, self._rows1, self._c0, self._c1
        self._q = np.zeros(self.layout.n_vars)
        self._q[self.layout.s_index] = 1.0
        self._P = sp.csc_matrix((self.layout.n_vars, self.layout.n_vars))
        self.n_rows = self._b0.size

    def _add(self, M0, M1, c0, c1, size: int) -> None:
        """Cone ``b - A x`` in ``PSDTriangleConeT(size)`` with ``A = M0 + tau_n M1``, ``b = c0 + tau_n c1``."""
        z = sp.csr_matrix((size * (size + 1) // 2, self.layout.n_vars))
        self._rows0.append(z if M0 is None else sp.csr_matrix(M0))
        self._rows1.append(z if M1 is None else sp.csr_matrix(M1))
        self._c0.append(c0)
        self._c1.append(c1)
        self._cones.append(clarabel.PSDTriangleConeT(size))
        self.cone_sizes.append(size)

    def _add_bounds(self, E: list, d: int, n: int) -> None:
        """``P_k - I >= 0`` and ``s I - P_k >= 0``; for ``P_0`` one pair per diagonal block."""
        e_s = sp.csr_matrix(([1.0], ([0], [self.layout.s_index])), shape=(1, self.layout.n_vars))
        for k, Ek in enumerate(E):
            parts = [np.arange(n), np.arange(n, d)] if k == 0 else [np.arange(d)]
            for sel in parts:
                size = sel.size
                if size == 0:
                    continue
                Ssub = _svec_rows(size)
                vec_sel = (sel[:, None] + sel[None, :] * d).reshape(-1, order="F")
                Pk = Ssub @ Ek[vec_sel]
                vI = Ssub @ np.eye(size).reshape(-1, order="F")
                zero = np.zeros_like(vI)
                self._add(-Pk, None, -vI, zero, size)                                   # P - I
                self._add(Pk - sp.csr_matrix(vI[:, None]) @ e_s, None, zero, zero, size)   # s I - P

    def solve(self, tau_n: float, block: str) -> tuple[SolveOutcome, list[np.ndarray] | None]:
        """Solve at ``tau_n``; the outcome (mapped status) and the ``P_k`` (normalised coordinates) if optimal."""
        A = (self._A0 + float(tau_n) * self._A1).tocsc()
        b = self._b0 + float(tau_n) * self._b1
        out, x = solve_clarabel(self._P, self._q, A, b, self._cones, block)
        if out.status is CertificateStatus.CERTIFIED:
            return out, self.layout.unpack(x)
        return out, None


def cascade_basis(Fn: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """Orthogonal ``V`` (``p x p``) and rank ``r`` of the ``e`` columns of ``Fn`` (``p = d - n``).

    With ``e = V [a; b]`` and ``b`` in the null space of ``Fn[:, n:]`` (``r`` = number of singular values
    above :data:`CASCADE_RANK_RTOL` times the largest), ``b`` feeds into nothing: the flow of ``(x, a)``
    does not depend on it and a sample resets it.  For ``u = K (C x + e)`` that null space is ``ker(BK)``,
    of dimension ``p - rank(BK)`` (22 for 30 states, 30 outputs and 8 inputs).
    """
    G = Fn[:, n:]
    p = G.shape[1]
    if p == 0:
        return np.eye(0), 0
    _, sv, Vt = np.linalg.svd(G)
    top = sv[0] if sv.size else 0.0
    r = int(np.sum(sv > CASCADE_RANK_RTOL * top)) if top > 0 else 0
    return Vt.T, r
