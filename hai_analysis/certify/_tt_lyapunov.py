"""``U = xi' P(eta_p, eta_c) xi`` of a two-timer certificate, evaluated on offset coordinates ``q``.

``xi = [xi_p; xi_c]`` is read off ``q`` with each block's coordinates
(:class:`~hai_analysis.certify.BlockCoordinates`: ``r = L' y``, a decoupled
state stands for ``|y - L r|``, each times the coordinates' scale); ``P`` is interpolated on the certificate's
triangulation of ``[0, tau_p] x [0, tau_c]`` (timers clipped to the grid: the
claim covers intervals up to ``tau_i``, where a sample is due).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._problem import BlockCoordinates

__all__ = ["TwoTimerLyapunov", "interp_triangulated"]


def interp_triangulated(P: np.ndarray, eta_p, eta_c, tau_p: float, tau_c: float) -> np.ndarray:
    """``P(eta_p, eta_c)`` (M, n, n) on the grid ``P`` (N_p+1, N_c+1, n, n), affine on each triangle.

    The cell ``(i, j)`` is cut along its diagonal: below it (``u >= w`` in cell units) the vertices
    ``(i,j), (i+1,j), (i+1,j+1)``, above it ``(i,j), (i,j+1), (i+1,j+1)``, as in
    :func:`~hai_analysis.certify._two_timer.triangles`.
    """
    n_p, n_c = P.shape[0] - 1, P.shape[1] - 1
    sp = np.clip(np.asarray(eta_p, float) / tau_p, 0.0, 1.0) * n_p
    sc = np.clip(np.asarray(eta_c, float) / tau_c, 0.0, 1.0) * n_c
    i = np.minimum(np.floor(sp).astype(int), n_p - 1)
    j = np.minimum(np.floor(sc).astype(int), n_c - 1)
    u, w = (sp - i)[:, None, None], (sc - j)[:, None, None]
    lower = u >= w
    low = P[i, j] + u * (P[i + 1, j] - P[i, j]) + w * (P[i + 1, j + 1] - P[i + 1, j])
    up = P[i, j] + w * (P[i, j + 1] - P[i, j]) + u * (P[i + 1, j + 1] - P[i, j + 1])
    return np.where(lower, low, up)


@dataclass(frozen=True)
class _Block:
    coords: BlockCoordinates
    n: int

    def xi(self, q: np.ndarray) -> np.ndarray:
        return self.coords.xi(q[:, list(self.coords.q_index)])

    def y(self, q: np.ndarray) -> np.ndarray:
        return q[:, list(self.coords.q_index)]


@dataclass(frozen=True)
class TwoTimerLyapunov:
    """``U``, the certified rate ``kappa`` and the sandwich ``U >= |y|^2`` of a :class:`TwoTimerCertificate`."""

    P: np.ndarray
    tau_p: float
    tau_c: float
    plant: _Block
    commander: _Block
    timers: tuple[int, int]
    kappa: float

    @classmethod
    def from_certificate(cls, cert) -> "TwoTimerLyapunov":
        """From a certified two-timer certificate."""
        n_p = int(cert.system["n_plant"])
        n = len(cert.system["F"])
        blocks = [_Block(BlockCoordinates.from_dict(cert.coordinates[k]), m)
                  for k, m in (("plant", n_p), ("commander", n - n_p))]
        return cls(np.asarray(cert.P, float), float(cert.taus["plant"]), float(cert.taus["commander"]),
                   blocks[0], blocks[1], (int(cert.timers["plant"]), int(cert.timers["commander"])),
                   float(cert.decay_rate))

    def xi(self, q: np.ndarray) -> np.ndarray:
        """Rows of ``xi = [xi_p; xi_c]``."""
        q = np.atleast_2d(q)
        return np.hstack([self.plant.xi(q), self.commander.xi(q)])

    def U(self, q: np.ndarray) -> np.ndarray:
        """``xi' P(eta_p, eta_c) xi`` of each row of ``q``."""
        q = np.atleast_2d(q)
        x = self.xi(q)
        Pe = interp_triangulated(self.P, q[:, self.timers[0]], q[:, self.timers[1]], self.tau_p, self.tau_c)
        return np.einsum("mi,mij,mj->m", x, Pe, x)

    def sandwich_gap(self, q: np.ndarray) -> np.ndarray:
        """``U - |xi_p|^2 - |xi_c|^2`` per row (``P >= I`` claims it is ``>= 0``; ``|xi| = |y|`` without a scale)."""
        q = np.atleast_2d(q)
        return self.U(q) - np.sum(self.plant.xi(q) ** 2, axis=1) - np.sum(self.commander.xi(q) ** 2, axis=1)
