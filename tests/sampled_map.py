"""The exact sampled map of a ZOH loop, for tests that check a claim independently of the method's code."""

import numpy as np
from scipy.linalg import expm


def sampled_map(loop, h):
    """``Gamma(h) = e^{Ah} + (int_0^h e^{As} ds) B K C`` from one exponential of ``[[A, B], [0, 0]] h``."""
    n, m = loop.n_states, loop.B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = loop.A, loop.B
    E = expm(M * h)
    return E[:n, :n] + E[:n, n:] @ loop.K @ loop.C


def balanced_sampled_map(loop, h, coords):
    """``S^-1 Gamma(h) S`` for :class:`~hai_analysis.certify.linear._lifted_coords.LiftedCoordinates` ``coords``
    (``S = diag(left) D diag(right)``), factor by factor: ``S`` itself may be conditioned far worse than
    its dense factor, so the claim is checked in the certificate's coordinates ``x_b``."""
    G = sampled_map(loop, h) * coords.left[None, :]
    if coords.dense is not None:
        G = G @ coords.dense
    if coords.right is not None:
        G = G * coords.right[None, :]
    return coords.to_balanced(G.T).T


def lifted_claim_gap(cert, loop, samples=60):
    """``max_h lambda_max(G_b' P G_b - (1 - eps h) P) / ||P||`` over sampled ``h`` in ``(0, tau*]``, with
    ``G_b = S^-1 Gamma(h) S`` and ``V = x_b' P x_b`` as stored: at most rounding if the claim holds."""
    from hai_analysis.certify.linear._lifted_coords import LiftedCoordinates

    coords = LiftedCoordinates.from_constants(cert.constants, loop.n_states)
    P, eps, worst = np.array(cert.lyapunov["P"]), cert.constants["eps"], -np.inf
    w = np.linalg.eigvalsh(P)
    assert w[0] >= 1e-6 * w[-1], "P too ill-conditioned for a relative tolerance of 1e-9 to mean anything"
    for h in np.linspace(cert.tau_star * 1e-6, cert.tau_star, samples):
        G = balanced_sampled_map(loop, h, coords)
        gap = G.T @ P @ G - (1.0 - eps * h) * P
        worst = max(worst, float(np.linalg.eigvalsh(0.5 * (gap + gap.T))[-1]) / np.linalg.norm(P, 2))
    return worst
