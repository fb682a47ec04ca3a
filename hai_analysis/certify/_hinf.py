"""H-infinity norm by Hamiltonian bisection (Boyd, Balakrishnan, Kabamba 1989)."""

from __future__ import annotations

import numpy as np

from .._errors import ParameterError

__all__ = ["hinf_norm"]

#: Relative width at which the bisection stops.
HINF_REL_TOL = 1e-10
#: An eigenvalue with |Re| below this (relative to the Hamiltonian's norm) counts as imaginary.
IMAG_AXIS_TOL = 1e-8


def _has_imag_eig(A, B, C, D, g) -> bool:
    n = A.shape[0]
    m = B.shape[1]
    R = g * g * np.eye(m) - D.T @ D
    Ri = np.linalg.inv(R)
    Ah = A + B @ Ri @ D.T @ C
    H = np.block([
        [Ah, B @ Ri @ B.T],
        [-C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C, -Ah.T],
    ])
    ev = np.linalg.eigvals(H)
    scale = max(1.0, np.linalg.norm(H, 2))
    return bool(np.any(np.abs(ev.real) <= IMAG_AXIS_TOL * scale)) if n else False


def hinf_norm(A, B, C, D=None) -> float:
    """H-infinity norm of ``(A, B, C, D)`` for Hurwitz ``A``.

    Bisection on ``g``: ``g`` exceeds the norm iff the Hamiltonian
    ``H(g)`` has no eigenvalue on the imaginary axis (``g > sigma_max(D)``).

    Parameters
    ----------
    A, B, C : array_like
        State-space data, ``A`` Hurwitz.
    D : array_like, optional
        Feedthrough (zero if omitted).

    Returns
    -------
    float
        Upper end of the final bisection interval (relative width ``HINF_REL_TOL``).

    Examples
    --------
    >>> import numpy as np
    >>> acl = np.array([[0., 1.], [-1., -1.]]); bk = np.array([[0., 0.], [1., -4.]])
    >>> round(hinf_norm(acl, bk, acl), 5)
    7.25616
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(np.asarray(D, dtype=float))
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise ParameterError("hinf_norm needs a Hurwitz A (the norm is infinite otherwise); stabilise the loop first")
    sig_d = np.linalg.norm(D, 2) if D.size else 0.0
    # lower bound: largest singular value at a few frequencies (incl. 0 and the poles' moduli)
    freqs = np.concatenate([[0.0], np.abs(np.linalg.eigvals(A))])
    lo = sig_d
    for w in freqs:
        G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        lo = max(lo, np.linalg.norm(G, 2))
    if lo == 0.0:
        return 0.0
    hi = 2.0 * lo
    while _has_imag_eig(A, B, C, D, hi):
        lo, hi = hi, 2.0 * hi
    while hi - lo > HINF_REL_TOL * hi:
        mid = 0.5 * (lo + hi)
        if _has_imag_eig(A, B, C, D, mid):
            lo = mid
        else:
            hi = mid
    return float(hi)
