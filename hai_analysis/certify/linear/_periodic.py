"""Exact stability limit of the periodically sampled ZOH loop."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from ._loop import LinearLoop

__all__ = ["exact_periodic_limit", "discretised_loop_matrix", "periodic_scan_end"]

#: Number of scan points on (0, h_max].
PERIODIC_SCAN_POINTS = 2000
#: Default scan end: this factor over the fastest mode of A + BKC (or of A).
PERIODIC_SCAN_FACTOR = 20.0
#: Bisection iterations after the scan has bracketed the first loss.
PERIODIC_BISECTION_STEPS = 60


def discretised_loop_matrix(loop: LinearLoop, h: float) -> np.ndarray:
    """``Phi(h) + Gamma(h) K C``: the state map over one period ``h`` of the ZOH loop.

    ``Phi, Gamma`` are read from ``expm([[A, B], [0, 0]] h)`` (exact discretisation).
    """
    n, m = loop.n_states, loop.B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = loop.A
    M[:n, n:] = loop.B
    E = expm(M * h)
    return E[:n, :n] + E[:n, n:] @ loop.K @ loop.C


def _rho(loop: LinearLoop, h: float) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(discretised_loop_matrix(loop, h)))))


def periodic_scan_end(loop: LinearLoop) -> float:
    """The default end of the scan of :func:`exact_periodic_limit`: :data:`PERIODIC_SCAN_FACTOR` over the
    fastest mode of ``A + BKC`` or of ``A`` (the largest eigenvalue modulus)."""
    speed = max(np.max(np.abs(np.linalg.eigvals(loop.closed_loop_matrix))), np.max(np.abs(np.linalg.eigvals(loop.A))),
                1e-12)
    return float(PERIODIC_SCAN_FACTOR / speed)


def exact_periodic_limit(loop: LinearLoop, h_max: float | None = None) -> float:
    """Largest ``h`` with the periodic ZOH loop stable for every period in ``(0, h]``.

    Scans ``PERIODIC_SCAN_POINTS`` periods on ``(0, h_max]`` for the first
    spectral radius ``>= 1``, then bisects between the last stable and the
    first unstable scan point.

    Notes
    -----
    The loop may become stable again at larger periods (stability windows
    are not monotone in ``h``); this returns the **first** loss.  A loss
    between two scan points that is regained before the next one can be
    missed; the scan density makes this unlikely but not impossible.
    Returns 0.0 when ``A + BKC`` is not Hurwitz and ``inf`` when no loss is
    found up to ``h_max``.

    Examples
    --------
    >>> from hai_analysis.certify import LinearLoop
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> round(exact_periodic_limit(loop), 3)
    0.595
    """
    acl = loop.closed_loop_matrix
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        return 0.0
    if h_max is None:
        h_max = periodic_scan_end(loop)
    grid = np.linspace(h_max / PERIODIC_SCAN_POINTS, h_max, PERIODIC_SCAN_POINTS)
    prev = 0.0
    for h in grid:
        if _rho(loop, h) >= 1.0:
            lo, hi = prev, float(h)
            break
        prev = float(h)
    else:
        return math.inf
    for _ in range(PERIODIC_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if _rho(loop, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo
