"""The Lyapunov data of a stored certificate of the example, as functions on states and as triggers.

From a :class:`~hai_analysis.certify.SmallGainCertificate` of the example:

* ``V_p(q) = [rho, e]' P_p(eta_p) [rho, e] + P_p,ss(eta_p) |x_perp|^2`` with
  ``rho = d̂ · x_p``, ``x_perp = x_p - rho d̂``, ``e = e_m,cohesion``
  (the decoupled representative ``s`` lifted isotropically);
* ``V_c(q) = xi_c' P_c(eta_c) xi_c``, ``xi_c = [P - P*, T - T*, e_u]``;
* ``U = max(V_p, rho V_c)`` and the exponential rate ``kappa`` it is certified
  to decrease with: where ``U = V_p``, ``V_p' <= -(a_p - beta_p/(mu_c rho)) V_p``;
  where ``U = rho V_c``, ``V_c' <= -(a_c - beta_c rho/mu_p) V_c``; samples do not
  increase it.  So ``U(t) <= U(0) exp(-kappa t)`` on every solution in the region.
* the design-mode trigger rules: sampler ``i`` samples when ``eta_i >= tau_i``
  and ``xi_i' Gamma_i xi_i >= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..blocks import TriggerRule

__all__ = ["CertificateLyapunov", "certificate_lyapunov", "certificate_triggers"]


def _interp(P: np.ndarray, eta: np.ndarray, tau: float) -> np.ndarray:
    """``P(min(eta, tau))`` for a grid ``P`` (N+1, n, n) and timers ``eta`` (M,) -> (M, n, n)."""
    N = P.shape[0] - 1
    s = np.clip(np.asarray(eta, float) / tau, 0.0, 1.0) * N
    k = np.minimum(np.floor(s).astype(int), N - 1)
    w = (s - k)[:, None, None]
    return (1 - w) * P[k] + w * P[k + 1]


@dataclass(frozen=True)
class CertificateLyapunov:
    """Numpy evaluation of ``V_p``, ``V_c``, ``U`` on rows of offset coordinates ``q``."""

    slices: dict
    direction: np.ndarray
    n_survivors: int
    P_p: np.ndarray
    P_c: np.ndarray
    tau_p: float
    tau_c: float
    rho: float
    kappa: float

    def parts(self, q: np.ndarray) -> dict:
        """Reduced coordinates of each row of ``q``."""
        q = np.atleast_2d(q)
        s = self.slices
        x = q[:, s["x_p"]]
        r = x @ self.direction
        perp2 = np.sum((x - r[:, None] * self.direction) ** 2, axis=1)
        e = q[:, s["e_m"].start + self.n_survivors]
        xi_c = np.column_stack([q[:, s["x_c"]], q[:, s["e_u"]]])
        return {"rho": r, "perp2": perp2, "e": e, "xi_c": xi_c, "x_norm": np.linalg.norm(x, axis=1),
                "eta_p": q[:, s["eta_p"]][:, 0], "eta_c": q[:, s["eta_c"]][:, 0]}

    def V(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(V_p, V_c)`` of each row."""
        c = self.parts(q)
        Pp = _interp(self.P_p, c["eta_p"], self.tau_p)
        Pc = _interp(self.P_c, c["eta_c"], self.tau_c)
        Vp = Pp[:, 0, 0] * c["rho"] ** 2 + 2 * Pp[:, 0, 2] * c["rho"] * c["e"] + Pp[:, 2, 2] * c["e"] ** 2 \
            + Pp[:, 1, 1] * c["perp2"]
        Vc = np.einsum("mi,mij,mj->m", c["xi_c"], Pc, c["xi_c"])
        return Vp, Vc

    def U(self, q: np.ndarray) -> np.ndarray:
        """``max(V_p, rho V_c)`` of each row."""
        Vp, Vc = self.V(q)
        return np.maximum(Vp, self.rho * Vc)


def certificate_lyapunov(cert, oc, n_survivors: int) -> CertificateLyapunov:
    """Build :class:`CertificateLyapunov` from a certified example certificate and its offset coordinates."""
    bp, bc = cert.blocks["plant"], cert.blocks["commander"]
    P_p, P_c = np.asarray(bp["P"], float), np.asarray(bc["P"], float)
    mu_p = min(np.linalg.eigvalsh(M)[0] for M in P_p)
    mu_c = min(np.linalg.eigvalsh(M)[0] for M in P_c)
    rho = float(cert.small_gain["rho"])
    kappa = min(bp["a"] - bp["beta"] / (mu_c * rho), bc["a"] - bc["beta"] * rho / mu_p)
    n_x = oc.slices["x_p"].stop - oc.slices["x_p"].start
    direction = np.asarray(cert.blocks["basis"], float)[:n_x, 0]
    return CertificateLyapunov(dict(oc.slices), direction, n_survivors, P_p, P_c, float(bp["tau"]), float(bc["tau"]),
                               rho, float(kappa))


def certificate_triggers(cert, operating_point, n_survivors: int):
    """``triggers(params) -> (plant_rule, commander_rule)`` implementing the certificate's trigger forms."""
    Gp = np.asarray(cert.blocks["plant"]["trigger"], float)
    Gc = np.asarray(cert.blocks["commander"]["trigger"], float)
    n_x = np.asarray(cert.blocks["basis"]).shape[0] - 1 - Gc.shape[0]
    dh = ca.DM(np.asarray(cert.blocks["basis"], float)[:n_x, 0])
    P_star, T_star = float(operating_point.P[0]), float(operating_point.T[0])

    def plant_V(s):
        x = s.X - operating_point.X(s.t, s.params.symbol)
        r = ca.dot(dh, x)
        perp2 = ca.sumsqr(x - r * dh)
        e = s.e_m[n_survivors]
        form = Gp[0, 0] * r ** 2 + 2 * Gp[0, 2] * r * e + Gp[2, 2] * e ** 2 + Gp[1, 1] * perp2
        return -form                      # sample when -form <= 0, i.e. xi' Gamma xi >= 0

    def commander_V(s):
        xi = ca.vertcat(s.P[0] - P_star, s.T[0] - T_star, s.e_u[0])
        return -ca.bilin(ca.DM(Gc), xi, xi)

    def triggers(params):
        return (TriggerRule(plant_V, lambda e: ca.SX(0), tau="tau_p", name="plant"),
                TriggerRule(commander_V, lambda e: ca.SX(0), tau="tau_c", name="commander"))

    return triggers
