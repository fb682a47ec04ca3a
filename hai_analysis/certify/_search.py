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

__all__ = ["Bisection", "geometric_bisection"]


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
                        certified: Callable[[Any], bool] = lambda sol: sol.certified) -> Bisection:
    """The largest value of ``[lo, hi]`` found with ``certified(ok(value))``: ``lo``, then ``hi``, then
    ``steps`` geometric bisection steps.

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
    sol = ok(lo)
    if not certified(sol):
        return Bisection(None, sol, False)
    best, top = (lo, sol), ok(hi)
    if certified(top):
        return Bisection(float(hi), top, True)
    for _ in range(steps):
        mid = float(np.sqrt(lo * hi))
        cand = ok(mid)
        if certified(cand):
            best, lo = (mid, cand), mid
        else:
            hi = mid
    return Bisection(float(best[0]), best[1], False)
