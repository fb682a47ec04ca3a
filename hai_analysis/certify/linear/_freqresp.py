"""Frequency response: the largest singular value of a transfer matrix on the imaginary axis."""

from __future__ import annotations

import numpy as np

from ..core._status import NumericalError

__all__ = ["sigma_max"]


def sigma_max(A, B, C, D, w) -> np.ndarray:
    """``sigma_max(C (j w I - A)^-1 B + D)`` for each frequency in ``w`` (batched solves)."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    n = A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size,) + B.shape)) + D[None]
    s = np.linalg.svd(G, compute_uv=False)[:, 0]
    if not np.all(np.isfinite(s)):
        raise NumericalError("hinf_norm: non-finite frequency response (sigma_max of C (jwI - A)^-1 B + D)")
    return s
