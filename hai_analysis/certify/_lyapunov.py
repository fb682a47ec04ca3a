"""The Lyapunov functions a two-block certificate claims, evaluated on offset coordinates ``q``.

One definition, two evaluators (numpy on rows of states for the validator;
CasADi expressions for the verifier's automatic differentiation):

* ``P_i(eta)`` is piecewise linear on the grid ``eta_k = k tau_i / N`` and
  frozen at ``P_i(tau_i)`` for ``eta >= tau_i`` (``P(min(eta, tau))``);
* ``y_i = q[q_index]``, ``r_i = L_i' y_i`` (the non-decoupled reduced
  coordinates) and, if block ``i`` has a decoupled state ``s``, ``|y_i - L_i r_i|``
  stands for it, each multiplied by the coordinates' scale ``c``:
  ``V_i = (c r)' P_rr (c r) + P_ss c_s^2 |y - L r|^2``
  (:class:`~hai_analysis.certify.BlockCoordinates`);
* ``U = max(V_p, rho V_c)``, certified to decrease at least as
  ``U(t) <= U(0) exp(-kappa t)`` on every solution in the sublevel set.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._problem import BlockCoordinates

__all__ = ["BlockLyapunov", "CertificateLyapunov", "interp_grid"]


def interp_grid(P: np.ndarray, eta, tau: float) -> np.ndarray:
    """``P(min(eta, tau))`` for a grid ``P`` (N+1, n, n) and timers ``eta`` (M,) -> (M, n, n)."""
    N = P.shape[0] - 1
    s = np.clip(np.asarray(eta, float) / tau, 0.0, 1.0) * N
    k = np.minimum(np.floor(s).astype(int), N - 1)
    w = (s - k)[:, None, None]
    return (1 - w) * P[k] + w * P[k + 1]


@dataclass(frozen=True)
class BlockLyapunov:
    """``V_i`` of one block: grid ``P`` (N+1, n, n), ``tau``, coordinates and the timer's index in ``q``."""

    P: np.ndarray
    tau: float
    coords: BlockCoordinates
    timer: int

    @property
    def mu(self) -> float:
        """``min_k lambda_min(P_k)``."""
        return float(min(np.linalg.eigvalsh(M)[0] for M in self.P))

    def _split(self):
        n = self.P.shape[1]
        dec = self.coords.decoupled
        lin = [k for k in range(n) if k != dec]
        return lin, dec

    def y(self, q: np.ndarray) -> np.ndarray:
        """Rows of ``y_i = q[q_index]``."""
        return np.atleast_2d(q)[:, list(self.coords.q_index)]

    def V(self, q: np.ndarray) -> np.ndarray:
        """``V_i`` of each row of ``q``."""
        q = np.atleast_2d(q)
        y = self.y(q)
        L = self.coords.lift
        r = y @ L
        Pe = interp_grid(self.P, q[:, self.timer], self.tau)
        lin, dec = self._split()
        s = self.coords.scales()
        Prr = Pe[:, lin][:, :, lin]
        rs = r * s[lin]
        V = np.einsum("mi,mij,mj->m", rs, Prr, rs)
        if dec is not None:
            V = V + Pe[:, dec, dec] * s[dec] ** 2 * np.sum((y - r @ L.T) ** 2, axis=1)
        return V

    def V_sym(self, q: ca.SX) -> ca.SX:
        """``V_i`` as a CasADi expression of the symbol ``q`` (same interpolation)."""
        y = ca.vertcat(*[q[i] for i in self.coords.q_index])
        L = ca.DM(self.coords.lift)
        r = ca.mtimes(L.T, y)
        N = self.P.shape[0] - 1
        sN = ca.fmin(ca.fmax(q[self.timer] / self.tau, 0), 1) * N
        Pe = ca.DM(self.P[0])
        for k in range(N):
            Pe = Pe + ca.fmin(ca.fmax(sN - k, 0), 1) * ca.DM(self.P[k + 1] - self.P[k])
        lin, dec = self._split()
        s = self.coords.scales()
        rs = r * ca.DM(s[lin]) if self.coords.scale is not None else r
        V = ca.bilin(Pe[lin, lin], rs, rs)
        if dec is not None:
            weight = s[dec] ** 2 if self.coords.scale is not None else 1.0
            V = V + Pe[dec, dec] * weight * ca.sumsqr(y - ca.mtimes(L, r))
        return V


@dataclass(frozen=True)
class CertificateLyapunov:
    """``V_p``, ``V_c``, ``U = max(V_p, rho V_c)`` and the certified rate ``kappa`` of a certificate."""

    plant: BlockLyapunov
    commander: BlockLyapunov
    rho: float
    kappa: float

    @classmethod
    def from_certificate(cls, cert, offsets) -> "CertificateLyapunov":
        """From a certified :class:`SmallGainCertificate` and the offset coordinates it is about."""
        blocks = []
        for name, timer in (("plant", "eta_p"), ("commander", "eta_c")):
            rec = cert.blocks[name]
            blocks.append(BlockLyapunov(np.asarray(rec["P"], float), float(rec["tau"]),
                                        BlockCoordinates.from_dict(rec["coordinates"]), offsets.names.index(timer)))
        return cls(blocks[0], blocks[1], float(cert.small_gain["rho"]), float(cert.small_gain["kappa"]))

    def V(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(V_p, V_c)`` of each row."""
        return self.plant.V(q), self.commander.V(q)

    def U(self, q: np.ndarray) -> np.ndarray:
        """``max(V_p, rho V_c)`` of each row."""
        Vp, Vc = self.V(q)
        return np.maximum(Vp, self.rho * Vc)

    def sandwich_gap(self, q: np.ndarray) -> np.ndarray:
        """``min(V_p - |xi_p|^2, V_c - |xi_c|^2)`` per row (the lower bounds ``P >= I`` claim it is ``>= 0``).

        ``|xi|^2 = |y|^2`` for unscaled coordinates (``L`` orthonormal); with a scale each state counts in
        its units (:class:`~hai_analysis.certify.BlockCoordinates`).
        """
        Vp, Vc = self.V(q)
        xp = self.plant.coords.xi(self.plant.y(q))
        xc = self.commander.coords.xi(self.commander.y(q))
        return np.minimum(Vp - np.sum(xp ** 2, axis=1), Vc - np.sum(xc ** 2, axis=1))
