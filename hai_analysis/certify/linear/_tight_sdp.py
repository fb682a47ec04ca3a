"""The tight method's SDP assembled directly for Clarabel (sparse data, built once per loop).

The problem is the one of :mod:`hai_analysis.certify.linear._tight` in balanced, time-normalised coordinates
(``Fn = T^-1 F T / omega``, time ``s = eta / tau`` on ``[0, 1]``, parameter ``tau_n = tau omega``):

* variables: the upper triangles of ``P_0 .. P_N`` (``P_0`` without its ``x``-``e`` block, which is
  structurally zero: ``n p`` fewer variables) and ``s``;
* the claims of :func:`~._tight_claims.tight_family` (``h = tau_n / N``) with the search's strictness
  ``P_k - I >= 0``, flow claim ``- I >= 0`` (times ``tau_n``: ``-(sign N (P_k+1 - P_k) + tau_n (Fn'Q + Q Fn))
  - tau_n I >= 0``), jumps ``(1 - mu_k) P_k - J'P_0 J >= 0`` (elapsed) or ``P_0 - J'P_k J - mu_k P_k >= 0``
  (remaining), ``mu_k = JUMP_MARGIN k / N``;
* the bounds ``s I - P_k >= 0`` and the objective ``min s`` (the condition number of the ``P_k``).

Every cone is a :class:`clarabel.PSDTriangleConeT` in Clarabel's ``svec`` form, written by
:func:`~hai_analysis.certify.core.conic_data` from the claims, so the SDP and the recheck read one list.
The constraint matrix is affine in ``tau_n``, assembled once at two values; a solve at another ``tau`` only
recombines the two.  The data take ``O(N d^3)`` entries for dense ``F``; Clarabel's KKT
system adds a dense block of ``(d (d + 1) / 2)^2`` entries per cone and its fill, which dominates (see the
tight paragraph of ``docs/certify.md``).

A solve is only a candidate: the caller maps the solution back and recomputes every margin in numpy.
The Clarabel status goes through the same table as cvxpy's interface
(:data:`CLARABEL_STATUS_TO_CVXPY`) and then :data:`~hai_analysis.certify.core._status.CVXPY_STATUS_TABLE`,
so statuses map exactly as for a cvxpy solve (inaccurate never certifies).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._tight_claims import TightStrictness, tight_family
from ..core import AFFINE, AffineMatrix, Bound, ConicData, ConicLine, conic_data
from ..core._clarabel import CLARABEL_STATUS_TO_CVXPY, DIRECT_SOLVE_METHOD, solve_clarabel, svec_index
from ..core._status import CertificateStatus, SolveOutcome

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

    The cones are :func:`~._tight_claims.tight_family` read with affine unknowns (the ``P_k`` of
    :class:`_Layout`) and :class:`~._tight_claims.TightStrictness` margins ``I``, ``I`` and
    ``jump_margin``, plus the bounds ``s I - P_k >= 0`` of the objective.  The flow claims carry the weight
    ``tau_n``, so the data are affine in ``tau_n``: assembled at ``tau_n = 1`` and ``2`` and recombined
    (:class:`~hai_analysis.certify.core.ConicLine`).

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
        Timer convention (see :mod:`hai_analysis.certify.linear._tight`).
    jump_margin : float
        ``mu_k = jump_margin k / N``.
    """

    def __init__(self, Fn: np.ndarray, J: np.ndarray, n: int, segments: int, timer: str, jump_margin: float):
        d, N = Fn.shape[0], int(segments)
        self.layout = lay = _Layout(d, n, N)
        P = [AffineMatrix.variable(lay.expand(k), (d, d)) for k in range(N + 1)]
        s = AffineMatrix.scalar(lay.s_index, lay.n_vars)
        bounds = [Bound(f"s I - P({k})", AFFINE.eye(d, s) - P[k]) for k in range(N + 1)]
        strict = TightStrictness(positivity=1.0, flow=1.0, jump=jump_margin)

        def data(tau_n: float) -> ConicData:
            return conic_data([*tight_family(Fn, J, P, tau_n / N, timer, AFFINE, strict), *bounds], lay.n_vars)

        self._line = ConicLine(data(1.0), data(2.0), 1.0, 2.0)
        self.cone_sizes = list(self._line.sizes)
        self._q = np.zeros(lay.n_vars)
        self._q[lay.s_index] = 1.0
        self._P = sp.csc_matrix((lay.n_vars, lay.n_vars))
        self.n_rows = int(sum(k * (k + 1) // 2 for k in self.cone_sizes))

    def solve(self, tau_n: float, block: str) -> tuple[SolveOutcome, list[np.ndarray] | None]:
        """Solve at ``tau_n``; the outcome (mapped status) and the ``P_k`` (normalised coordinates) if optimal."""
        data = self._line.at(tau_n)
        out, x = solve_clarabel(self._P, self._q, data.A, data.b, list(data.cones), block)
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
