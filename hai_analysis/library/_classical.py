"""A classical event-triggered loop: plant, state-feedback controller, one sampler.

``x' = A x + B K x̂`` with the held state ``x̂`` (ZOH), error ``e = x̂ - x``
and the time-regularised Tabuada rule: sample when ``eta >= tau`` and
``|e|^2 >= sigma^2 |x|^2`` (``V = sigma^2 |x|^2``, ``W = |e|^2``).  With
``sigma = 0`` it samples periodically with period ``tau``.  It is the same
``(C, f, D, g)`` structure as the HAI loop with one sampler, and the linear
setting of the certificate corpus.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._errors import ModelDimensionError
from ..blocks import freeze
from ..simulate import HybridSystem, JumpComponent

__all__ = ["classical_etc_loop"]


def classical_etc_loop(A, B, K, *, tau: float = 0.1, sigma: float = 0.0, name: str = "classical_etc") -> HybridSystem:
    """Build the classical event-triggered loop as a hybrid system.

    Parameters
    ----------
    A, B, K : array_like
        Plant ``(n, n)``, input ``(n, m)`` and feedback ``(m, n)`` matrices.
    tau : float
        Minimum inter-sample time (parameter ``tau``).
    sigma : float
        Relative threshold of the trigger (parameter ``sigma``); 0 gives
        periodic sampling.
    name : str
        System name.

    Returns
    -------
    HybridSystem
        States ``x_1..x_n, xhat_1..xhat_n, eta``; outputs ``e_1..e_n``.

    Examples
    --------
    >>> sys = classical_etc_loop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], tau=0.05)
    >>> sys.state_names
    ('x_1', 'x_2', 'xhat_1', 'xhat_2', 'eta')
    """
    A, B, K = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, K))
    n, m = A.shape[0], B.shape[1]
    if A.shape != (n, n) or B.shape[0] != n or K.shape != (m, n):
        raise ModelDimensionError(f"A must be n x n, B n x m and K m x n; got {A.shape}, {B.shape}, {K.shape}")
    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", 2 * n + 1), ca.SX.sym("p", 2)
    x, xh, eta = z[:n], z[n:2 * n], z[2 * n]
    tau_s, sigma_s = p[0], p[1]
    e = xh - x
    V, W = sigma_s ** 2 * ca.sumsqr(x), ca.sumsqr(e)
    ins, nm = [t, z, p], ["t", "z", "p"]
    flow = freeze("flow", ins, nm, [ca.vertcat(ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B @ K), xh),
                                               ca.SX.zeros(n), 1)], ["dz"])
    guard = freeze("guard", ins, nm, [ca.fmin(eta - tau_s, W - V)], ["d"])
    jump = freeze("jump", ins, nm, [ca.vertcat(x, x, 0)], ["z_plus"])
    margin = freeze("margin", ins, nm, [ca.fmax(tau_s - eta, V - W)], ["c"])
    outputs = freeze("outputs", ins, nm, [e], ["e"])
    names = tuple(f"x_{i + 1}" for i in range(n)) + tuple(f"xhat_{i + 1}" for i in range(n)) + ("eta",)
    return HybridSystem(name, names, flow, (JumpComponent("sampler", guard, jump),), flow_margin=margin,
                        param_names=("tau", "sigma"), param_values=np.array([tau, sigma]), outputs=outputs,
                        output_names=tuple(f"e_{i + 1}" for i in range(n)))
