"""The one bisection of the two-sampler searches: the largest ``tau`` (or rate) that certifies, and whether
the search reached its ceiling.

Used by the common-``tau`` search and the front of both two-sampler methods (:mod:`~._pipeline`,
:mod:`~._tt_pipeline`) and by the two-timer's rate search.  ``lo`` is tried first, then ``hi``: when ``hi``
certifies the search ends there and the value is marked as *at the ceiling*, a lower bound (``>=``) of what
the method could certify with a larger bracket; otherwise geometric bisection on ``[lo, hi]``, whose result
lies below a value that failed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["Bisection", "geometric_bisection", "expanding_search", "steps_for_precision"]


@dataclass(frozen=True)
class Bisection:
    """Outcome of :func:`geometric_bisection`.

    Attributes
    ----------
    value : float or None
        The largest value found to certify (``None``: ``lo`` failed).
    solution : Any
        The solution at ``value`` (at ``lo`` when ``lo`` failed).
    at_ceiling : bool
        ``value`` is ``hi``, the end of the bracket: a lower bound, larger values were not tried.
    """

    value: float | None
    solution: Any
    at_ceiling: bool


def geometric_bisection(ok: Callable[[float], Any], lo: float, hi: float, steps: int,
                        certified: Callable[[Any], bool] = lambda sol: sol.certified,
                        known: Any = None) -> Bisection:
    """The largest value of ``[lo, hi]`` found with ``certified(ok(value))``: ``lo``, then ``hi``, then
    ``steps`` geometric bisection steps.

    ``known``: a solution already known to certify at ``lo`` (e.g. from a coarser grid whose every
    certificate is one of this search's); ``lo`` is then not solved again, and ``known`` is the result when
    nothing larger certifies.

    Examples
    --------
    >>> class S:
    ...     def __init__(self, v): self.certified = v <= 3.0
    >>> b = geometric_bisection(S, 1.0, 8.0, 20)
    >>> round(b.value, 4), b.at_ceiling
    (3.0, False)
    >>> geometric_bisection(S, 1.0, 2.0, 5).at_ceiling
    True
    """
    sol = ok(lo) if known is None else known
    if not certified(sol):
        return Bisection(None, sol, False)
    best, top = (lo, sol), ok(hi)
    if certified(top):
        return Bisection(float(hi), top, True)
    return _bisect(ok, lo, hi, steps, best, certified)


def _bisect(ok, lo: float, hi: float, steps: int, best: tuple, certified) -> Bisection:
    """``steps`` geometric bisection steps of a bracket whose ``lo`` certified (``best``) and ``hi`` failed."""
    for _ in range(steps):
        mid = float(np.sqrt(lo * hi))
        cand = ok(mid)
        if certified(cand):
            best, lo = (mid, cand), mid
        else:
            hi = mid
    return Bisection(float(best[0]), best[1], False)


def expanding_search(ok: Callable[[float], Any], lo: float, hi: float, factor: float, steps: int, known: Any,
                     certified: Callable[[Any], bool] = lambda sol: sol.certified) -> Bisection:
    """The largest value of ``[lo, hi]`` found to certify, from ``lo`` (certified: ``known``) upwards: probes at
    ``lo * factor**k`` (capped at ``hi``) until one fails, then ``steps`` geometric bisection steps between the
    last that certified and the first that failed.

    Cheaper than :func:`geometric_bisection` when the answer is near ``lo`` (one failed probe, then
    ``steps``); its precision is the ratio ``factor ** (1 / 2**steps)``.

    Examples
    --------
    >>> class S:
    ...     def __init__(self, v): self.certified = v <= 3.0
    >>> b = expanding_search(S, 1.0, 100.0, 8.0, 6, S(1.0))
    >>> 2.9 < b.value <= 3.0, b.at_ceiling
    (True, False)
    >>> expanding_search(S, 1.0, 2.5, 8.0, 6, S(1.0)).at_ceiling
    True
    """
    best, x = (lo, known), lo
    while True:
        nxt = min(x * factor, hi)
        cand = ok(nxt)
        if not certified(cand):
            break
        best, x = (nxt, cand), nxt
        if nxt >= hi:
            return Bisection(float(hi), cand, True)
    return _bisect(ok, x, nxt, steps, best, certified)      # x certified (best), nxt failed


def steps_for_precision(lo: float, hi: float, ratio: float) -> int:
    """Bisection steps after which a geometric bracket ``[lo, hi]`` is at most ``ratio`` wide (``hi/lo``).

    >>> steps_for_precision(1.0, 2.0, 2.0 ** (1 / 4))
    2
    """
    if hi <= lo * ratio:
        return 0
    return int(np.ceil(np.log2(np.log(hi / lo) / np.log(ratio)) - 1e-12))
