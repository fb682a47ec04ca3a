"""Check mode: does the model's own trigger rule keep every claim of the certificate?

After ``tau_i`` the sampler ``i`` lets the flow continue while
``V_i(q) >= W_i(e_i)`` (the flow set ``C_i``); the certificate's dissipation
inequality holds there when ``xi_i' Gamma_i xi_i <= 0`` (``Gamma_i``: the
Schur complement of the frozen LMI).  For a trigger whose ``V_i - W_i`` is
exactly the quadratic form ``xi_i' Q_i xi_i`` in the block's own states
(checked structurally: its Hessian in ``q`` is constant and vanishes outside
the block; value and gradient vanish on the set), the S-lemma gives the
sufficient condition

    exists s >= 0 :  Gamma_i + s Q_i <= 0,

searched by minimising ``lambda_max(Gamma_i + s Q_i)`` over ``s`` (a convex
function of ``s``).  A trigger that is not of this form is refused with its
reason; periodic triggers (``V = W = 0``, ``Q = 0``) pass only if
``Gamma_i <= 0``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.optimize import minimize_scalar

from .._errors import CertificateError

__all__ = ["trigger_quadratic_form", "s_lemma", "S_LEMMA_MARGIN", "S_MAX"]

#: ``lambda_max(Gamma + s Q)`` must be below ``-S_LEMMA_MARGIN * max(1, ||Gamma||)``.
S_LEMMA_MARGIN = 1e-9
#: Upper end of the search for ``s`` (relative to ``||Gamma|| / ||Q||``).
S_MAX = 1e6


def trigger_quadratic_form(loop, oc, params, sampler, coords, t: float) -> np.ndarray:
    """``Q`` with ``V - W = xi' Q xi`` exactly, in the block's coordinates ``xi = q[q_index]``.

    Raises
    ------
    CertificateError
        If ``V - W`` is not exactly such a quadratic form (naming why).
    """
    if coords.decoupled is not None or coords.scale is not None \
            or not np.allclose(coords.lift, np.eye(len(coords.q_index))):
        raise CertificateError("check mode needs block coordinates that are components of q (no reduction hook)")
    n_q = len(oc.names)
    q, ts = ca.SX.sym("q", n_q), ca.SX.sym("t")
    z = oc.from_q(ts, q, params)
    g = loop.functions[sampler.V](ts, z, params) - loop.functions[sampler.W](ts, z, params)
    H, grad = ca.hessian(g, q)
    if ca.depends_on(H, ca.vertcat(ts, q)):
        raise CertificateError(f"the {sampler.name} trigger's V - W is not a quadratic form in the offset "
                               "coordinates (its Hessian varies); check mode covers quadratic triggers")
    Hn = np.asarray(ca.Function("H", [ts, q], [H])(t, np.zeros(n_q)), dtype=float)
    g0 = np.asarray(ca.Function("g", [ts, q], [ca.vertcat(g, grad)])(t, np.zeros(n_q)), dtype=float).ravel()
    if np.max(np.abs(g0), initial=0.0) > 1e-12:
        raise CertificateError(f"the {sampler.name} trigger's V - W or its gradient does not vanish on the set")
    idx = list(coords.q_index)
    outside = Hn.copy()
    outside[np.ix_(idx, idx)] = 0.0
    if np.max(np.abs(outside), initial=0.0) > 0.0:
        raise CertificateError(f"the {sampler.name} trigger's V - W reads states outside its block")
    return 0.5 * Hn[np.ix_(idx, idx)]


def s_lemma(Gamma: np.ndarray, Q: np.ndarray) -> tuple[bool, float, float]:
    """``(holds, s, lambda_max(Gamma + s Q))`` for the best ``s >= 0`` found."""
    Gamma, Q = 0.5 * (Gamma + Gamma.T), 0.5 * (Q + Q.T)

    def lam(s):
        return float(np.linalg.eigvalsh(Gamma + s * Q)[-1])

    nq = float(np.linalg.norm(Q, 2))
    if nq == 0.0:
        s_best = 0.0
    else:
        hi = S_MAX * max(1.0, float(np.linalg.norm(Gamma, 2))) / nq
        res = minimize_scalar(lam, bounds=(0.0, hi), method="bounded", options={"xatol": 1e-12 * hi})
        s_best = float(res.x) if lam(res.x) < lam(0.0) else 0.0
    value = lam(s_best)
    return value < -S_LEMMA_MARGIN * max(1.0, float(np.linalg.norm(Gamma, 2))), s_best, value
