"""Diagonal change of units of the two blocks of a small-gain certificate.

With ``xi_p~ = D_p xi_p`` and ``xi_c~ = D_c xi_c`` (positive diagonals) the
blocks of :mod:`._two_block` become

    F_i~ = D_i F_i D_i^-1,   N_i~ = D_i N_i D_j^-1,   E_ik~ = D_i E_ik,
    G_ik~ = G_ik blkdiag(D_i^-1, D_j^-1),                 J_i~ = J_i,

the same system, so every solution is the same; but the small-gain bound
``V_i' <= -a_i V_i + beta_i |xi_j|^2`` measures the other block in its own
units, and ``c_p c_c`` depends on them.  The units go into the block
coordinates (:attr:`BlockCoordinates.scale`), so the certificate's ``V_i``
is a function of the offsets ``q`` as before and the verifier recomputes the
scaled blocks.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._errors import ParameterError
from ._two_block import LinearBlock, UncertainInput

__all__ = ["rescale_blocks"]


def _diag(d, n: int, name: str) -> np.ndarray:
    d = np.ones(n) if d is None else np.asarray(d, dtype=float).ravel()
    if d.shape != (n,) or not np.all(np.isfinite(d)) or not np.all(d > 0):
        raise ParameterError(f"{name} scale must be {n} positive finite numbers; got {d!r}")
    return d


def rescale_blocks(plant: LinearBlock, commander: LinearBlock, d_plant=None, d_commander=None):
    """``(plant~, commander~)`` in the units ``xi_i~ = diag(d_i) xi_i`` (``None``: unchanged).

    Examples
    --------
    >>> import numpy as np
    >>> p = LinearBlock("p", np.array([[-1.0]]), np.array([[10.0]]), np.eye(1), ("x",))
    >>> c = LinearBlock("c", np.array([[-1.0]]), np.array([[0.1]]), np.eye(1), ("y",))
    >>> ps, cs = rescale_blocks(p, c, [0.1])
    >>> float(ps.N[0, 0]), float(cs.N[0, 0])
    (1.0, 1.0)
    """
    dp, dc = _diag(d_plant, plant.n, "plant"), _diag(d_commander, commander.n, "commander")

    def one(block: LinearBlock, di: np.ndarray, dj: np.ndarray) -> LinearBlock:
        right = 1.0 / np.concatenate([di, dj])
        unc = tuple(UncertainInput(u.name, di[:, None] * u.E, u.G * right[None, :], u.delta) for u in block.uncertain)
        return replace(block, F=di[:, None] * block.F / di[None, :], N=di[:, None] * block.N / dj[None, :],
                       uncertain=unc)

    return one(plant, dp, dc), one(commander, dc, dp)
