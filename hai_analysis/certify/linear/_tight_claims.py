"""The tight method's inequalities, stated once (:mod:`hai_analysis.certify.linear._tight` for their meaning).

:func:`tight_family` is the list for a flow matrix ``F`` and jump ``J``; the SDP reads it with affine
unknowns (:class:`~._tight_sdp.TightSDP`, balanced and time-normalised ``F``), the recheck and the verifier
with the loop's own matrices (:func:`tight_claims`, floats or exact rationals).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..core import FLOAT, Algebra, MatrixClaim

__all__ = ["TightStrictness", "tight_family", "tight_claims"]


@dataclass(frozen=True)
class TightStrictness:
    """What the search subtracts from each claim before asking ``>= 0`` (the recheck reads the claims alone).

    ``positivity``: ``P_k - positivity I``; ``flow``: the flow claim minus ``flow I``; ``jump``: the jump claim
    at ``eta_k`` minus ``jump (k / N) P_k`` (elapsed timer) or ``jump (k / N) P_k`` (remaining).
    """

    positivity: float = 0.0
    flow: float = 0.0
    jump: float = 0.0


def tight_family(F, J, P, h, timer: str = "elapsed", alg: Algebra = FLOAT,
                 strict: TightStrictness | None = None) -> list[MatrixClaim]:
    """Every inequality of a tight certificate on the grid ``eta_k = k h``, in the algebra ``alg``.

    ``P_k > 0``; ``-(+-dP/deta + F'P + PF)`` at both ends of each segment (written so that every claim reads
    ``> 0``; the search scales it by ``tau = N h``, which makes its data affine in ``tau``); the jump matrices
    ``P_k - J'P_0 J`` (elapsed) or ``P_0 - J'P_k J`` (remaining), ``k = 1..N``.
    """
    F, J = alg.mat(F), alg.mat(J)
    N = len(P) - 1
    d = F.shape[0]
    st = strict or TightStrictness()

    def margin(c: float, M: Any = None):
        if not c:
            return None
        return c * M if M is not None else alg.eye(d, c)

    out = [MatrixClaim(f"P({k}) > 0", P[k], sdp_margin=margin(st.positivity)) for k in range(N + 1)]
    for k in range(N):
        dP = (P[k + 1] - P[k]) / h
        if timer != "elapsed":
            dP = -dP
        for end, Q in (("start", P[k]), ("end", P[k + 1])):
            out.append(MatrixClaim(f"flow segment {k} {end}", -(dP + F.T @ Q + Q @ F), sdp_margin=margin(st.flow),
                                   weight=N * h))
    for k in range(1, N + 1):
        jm = P[k] - J.T @ P[0] @ J if timer == "elapsed" else P[0] - J.T @ P[k] @ J
        out.append(MatrixClaim(f"jump at eta_{k}", jm, sdp_margin=margin(st.jump * k / N, P[k])))
    return out


def tight_claims(loop, P, h, timer: str = "elapsed", alg: Algebra = FLOAT) -> list[MatrixClaim]:
    """:func:`tight_family` of a :class:`~._loop.LinearLoop` (``F``, ``J`` the loop's; exact in ``EXACT``)."""
    return tight_family(loop.flow_matrix(alg), loop.jump_matrix(), P, h, timer, alg)
