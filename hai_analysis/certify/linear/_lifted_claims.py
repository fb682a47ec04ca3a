"""The lifted method's matrix inequalities, stated once (:mod:`hai_analysis.certify.linear._lifted` for their meaning).

* :func:`end_claim`: at one end of a cell of ``s = sqrt(h)``, ``-sym N(P) - c t I > 0`` with
  ``N(P) = [[K11'P + P K11 + eps P, K12'P], [P K12, -P]]`` (:func:`end_matrix`), ``c`` the cell's Taylor
  coefficient and ``t`` its weight (the claimed ``p_bar`` in a certificate, the maximised ``theta`` in the
  search);
* :func:`point_claim`: the sampled condition at one interval ``h``,
  ``-(Psi'P + P Psi + h Psi'P Psi + eps P) - c t I > 0`` (``= -((Gamma(h)'P Gamma(h) - P) / h + eps P)``),
  necessary for the cell claims; only the search's source of ``P`` reads it.

The search reads them with affine unknowns (:mod:`._lifted_sdp`), the covering and the recheck with floats
(:mod:`._lifted_cover`, :func:`~._lifted.lifted_claims`).
"""

from __future__ import annotations

from ..core import FLOAT, Algebra, MatrixClaim

__all__ = ["end_matrix", "end_claim", "point_claim"]


def end_matrix(K11, K12, P, eps, alg: Algebra = FLOAT):
    """``N(P) = [[K11'P + P K11 + eps P, K12'P], [P K12, -P]]`` (not symmetrised)."""
    top = K11.T @ P + P @ K11 + eps * P
    off = K12.T @ P
    return alg.block([[top, off], [off.T, -P]])


def end_claim(name: str, K11, K12, c, P, weight, eps, alg: Algebra = FLOAT, sdp_margin=None) -> MatrixClaim:
    """``-sym N(P) - c weight I > 0`` at one cell end (module docstring)."""
    M = -alg.sym(end_matrix(K11, K12, P, eps, alg))
    return MatrixClaim(name, M - alg.eye(M.shape[0], c * weight), sdp_margin=sdp_margin)


def point_claim(name: str, Psi, h, c, P, weight, eps, alg: Algebra = FLOAT, sdp_margin=None) -> MatrixClaim:
    """``-(Psi'P + P Psi + h Psi'P Psi + eps P) - c weight I > 0`` at one interval ``h`` (module docstring)."""
    PsiP = Psi.T @ P
    M = -alg.sym(PsiP + PsiP.T + float(h) * (PsiP @ Psi) + eps * P)
    return MatrixClaim(name, M - alg.eye(M.shape[0], c * weight), sdp_margin=sdp_margin)
