"""The lifted method's coordinates: a change of state coordinates and a unit of time, both stored.

The claim of :mod:`hai_analysis.certify.linear._lifted` is the same in every coordinates and every unit of time,
but its Taylor bound is built from norms and is not: the search and ``verify`` work with

    A_b = u S^-1 A S,   A_cl_b = u S^-1 (A + BKC) S,   S = diag(left) D diag(right),

intervals ``h / u`` and decay rate ``u eps`` (``eps`` per second, as stored).  ``left`` and ``right`` are
positive diagonal scalings (each entry of ``A_b`` rounded once, whatever their condition number), ``D`` a
dense factor (rounding relative to its condition number, so at most :data:`LIFTED_MAX_SIMILARITY_COND`) or
none, ``u`` a power of two (``u A`` and ``h / u`` are exact).

*Why the unit.*  ``N(s)`` has the blocks ``Psi'P + P Psi`` (a rate, order ``||A_cl||``) and ``-P`` (order
1), and one Taylor term ``c p I`` for both.  After ``A, B -> 1e6 A, 1e6 B`` the remainder grows with the
rate while the ``-P`` block's slack does not, so the cells had to be about 1e3 times narrower
(``r009-n4m1-t1e+06`` of the completeness corpus: 35 s for 0.18 of its limit).  In the unit
:func:`time_unit` of the bisection's top value every time-scaled copy is the same problem as its base
loop, up to a power of two.

*Why the factors.*  A coordinate-scaled copy ``x = T x~`` (``T`` diagonal, condition number 1e6) of a loop
that needs a dense factor made the whole ``S`` worse conditioned than the limit, while only ``D`` needs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from ._hinf import balance_diagonal

__all__ = ["LIFTED_MAX_SIMILARITY_COND", "LIFTED_PARTIAL_MARGIN", "LiftedCoordinates", "balanced_data",
           "lifted_coordinates", "lifted_similarity", "time_unit"]

#: Largest condition number of the dense factor ``D`` of the similarity (rounding of ``D^-1 A D``).
LIFTED_MAX_SIMILARITY_COND = 1e6
#: The partial Lyapunov factor of :func:`lifted_coordinates` aims at this fraction of the condition limit's
#: logarithm.
LIFTED_PARTIAL_MARGIN = 0.95


@dataclass(frozen=True)
class LiftedCoordinates:
    """``x = S x_b`` with ``S = diag(left) dense diag(right)`` and time measured in units of ``unit`` s.

    Attributes
    ----------
    left : numpy.ndarray
        Positive diagonal, applied first (the balancing of ``A + BKC``).
    dense : numpy.ndarray or None
        Dense factor (condition number at most :data:`LIFTED_MAX_SIMILARITY_COND`), or none.
    right : numpy.ndarray or None
        Positive diagonal after ``dense`` (a second balancing), or none.
    unit : float
        A power of two: the LMIs see ``u A`` and intervals ``h / u``.
    """

    left: np.ndarray
    dense: np.ndarray | None = None
    right: np.ndarray | None = None
    unit: float = 1.0

    @property
    def matrix(self) -> np.ndarray:
        """The similarity ``S`` as one matrix (for users; the method never forms it)."""
        S = np.diag(self.left) if self.dense is None else self.left[:, None] * self.dense
        return S if self.right is None else S * self.right[None, :]

    def to_balanced(self, x: np.ndarray) -> np.ndarray:
        """``x_b = S^-1 x`` for the rows of ``x`` (states as columns), factor by factor (``S`` itself may be
        far worse conditioned than its dense factor)."""
        y = np.asarray(x, float) / self.left[None, :]
        if self.dense is not None:
            y = np.linalg.solve(self.dense, y.T).T
        return y if self.right is None else y / self.right[None, :]

    def to_constants(self) -> dict:
        """The certificate's entries: ``balance``, and ``similarity``, ``balance_right``, ``time_unit`` when
        present (a certificate of a diagonal balancing in unit time reads as before)."""
        out = {"balance": self.left.tolist()}
        if self.dense is not None:
            out["similarity"] = self.dense.tolist()
        if self.right is not None:
            out["balance_right"] = self.right.tolist()
        if self.unit != 1.0:
            out["time_unit"] = self.unit
        return out

    @classmethod
    def from_constants(cls, c: dict, n: int) -> "LiftedCoordinates":
        """Read :meth:`to_constants` (or an earlier certificate's ``balance`` or ``similarity`` alone).

        Raises
        ------
        ValueError
            Wrong shapes, a diagonal that is not positive and finite, a dense factor worse conditioned than
            :data:`LIFTED_MAX_SIMILARITY_COND` or a time unit that is not a positive power of two.
        """
        left = np.array(c.get("balance", np.ones(n)), dtype=float)
        dense = np.array(c["similarity"], dtype=float) if "similarity" in c else None
        right = np.array(c["balance_right"], dtype=float) if "balance_right" in c else None
        unit = float(c.get("time_unit", 1.0))
        for name, d in (("balance", left), ("balance_right", right)):
            if d is not None and not (d.shape == (n,) and np.all(np.isfinite(d)) and np.all(d > 0)):
                raise ValueError(f"{name} must be {n} positive finite numbers")
        if dense is not None and not (dense.shape == (n, n) and np.all(np.isfinite(dense))
                                      and np.linalg.cond(dense) <= LIFTED_MAX_SIMILARITY_COND):
            raise ValueError(f"similarity must be a finite {n}x{n} matrix of condition number at most "
                             f"{LIFTED_MAX_SIMILARITY_COND:g}")
        if not (np.isfinite(unit) and unit > 0 and math.frexp(unit)[0] == 0.5):
            raise ValueError(f"time_unit must be a positive power of two, not {unit!r}")
        return cls(left, dense, right, unit)


def _normalised(D: np.ndarray) -> np.ndarray:
    """``D`` times the power of two that brings its largest entry into ``[1/2, 1)``: ``D^-1 M D`` is the same
    (exactly: a power of two), but ``M @ D`` cannot underflow for a stored ``D`` of extreme size."""
    return np.ldexp(D, -math.frexp(float(np.max(np.abs(D))))[1])


def _transform(M: np.ndarray, c: LiftedCoordinates) -> np.ndarray:
    """``u S^-1 M S`` factor by factor.

    Raises
    ------
    ValueError
        When ``u`` times the result under- or overflows (then ``u M`` would not be exact).
    """
    M = M * (c.left[None, :] / c.left[:, None])
    if c.dense is not None:
        D = _normalised(c.dense)
        M = np.linalg.solve(D, M @ D)
    if c.right is not None:
        M = M * (c.right[None, :] / c.right[:, None])
    out = c.unit * M
    if not np.array_equal(out / c.unit, M):
        raise ValueError(f"time_unit {c.unit!r} under- or overflows the loop's matrices: u A is not exact")
    return out


def balanced_data(loop, coords: LiftedCoordinates | None = None):
    """``(A_b, A_cl_b, coords)``: ``u S^-1 A S`` and ``u S^-1 (A + BKC) S`` (module docstring); ``None``
    chooses the coordinates (:func:`lifted_similarity`, unit time)."""
    coords = lifted_similarity(loop) if coords is None else coords
    return _transform(loop.A, coords), _transform(loop.closed_loop_matrix, coords), coords


def time_unit(tau: float) -> float:
    """The power of two nearest to ``tau`` (in log scale): in that unit the interval is about 1."""
    return float(2.0 ** round(math.log2(tau))) if np.isfinite(tau) and tau > 0 else 1.0


def taylor_scale(A: np.ndarray, Acl: np.ndarray) -> float:
    """``||A||_F ||A_cl||_F (1 + ||A||_F)``: how the Taylor coefficient ``c_2`` grows with the coordinates."""
    a = float(np.linalg.norm(A, "fro"))
    return a * float(np.linalg.norm(Acl, "fro")) * (1.0 + a)


def lifted_coordinates(loop, unit: float = 1.0) -> list[LiftedCoordinates]:
    """Candidate coordinates of the search, the smaller Taylor scale (:func:`taylor_scale`) first.

    * ``diag(t)``, the diagonal balancing of ``A + BKC`` (:func:`~._hinf.balance_diagonal`);
    * ``diag(t) R^-1 diag(t2)``: with ``X = R'R`` the solution of ``A_d'X + X A_d = -I`` for the balanced
      ``A_d``, ``z = R x_d`` makes ``A + BKC`` contractive (``d|z|^2/dt = -|x_d|^2``), then balanced again.
      For a strongly non-normal ``A + BKC`` (``random-007``: ``||A_cl||_F`` 87.7 balanced, 8.9 here) the
      Taylor bound, built from norms, shrinks by as much, and the cells needed with it.  Only when ``R^-1``
      has condition number at most :data:`LIFTED_MAX_SIMILARITY_COND`.
    * when ``R^-1`` is worse conditioned, ``diag(t) X^(-alpha/2) diag(t2)`` with
      ``alpha = 0.95 * 2 ln(1e6) / ln(cond X)`` (condition number about ``cond(X)^(alpha/2)``, below the
      limit): part of the way to contractive coordinates.  A quadratic ``V`` that decreases along the flow
      has ``cond(P) >= sup_t ||e^{A_cl t}||^2``; on ``r082-n13m1`` and ``r086-n26m1`` of the completeness
      corpus (``||K||`` about 5e5, transient growth about 1e5 in balanced coordinates) no solver reaches such
      a ``P``, while these coordinates leave ``P`` and ``D`` about 1e5 each.

    The Taylor scale is only a heuristic ranking (``random-005``: the balanced coordinates go first and
    reach 0.976 of the limit; the Lyapunov ones certify 0.999), so :func:`~._lifted_search.lifted_tau` tries
    every candidate.  ``unit`` is the time unit of all of them.
    """
    acl = loop.closed_loop_matrix
    t = balance_diagonal(acl)
    out = [LiftedCoordinates(t, unit=unit)]
    try:
        Ad = acl * (t[None, :] / t[:, None])
        X = solve_continuous_lyapunov(Ad.T, -np.eye(Ad.shape[0]))
        X = 0.5 * (X + X.T)
        D = np.linalg.inv(np.linalg.cholesky(X).T)
        if not _usable(D):            # too ill-conditioned: part of the way, X^(-alpha/2) (see the docstring)
            w, U = np.linalg.eigh(X)
            D = None
            if w[0] > 0:
                alpha = min(1.0, LIFTED_PARTIAL_MARGIN * 2.0 * np.log(LIFTED_MAX_SIMILARITY_COND)
                            / np.log(w[-1] / w[0]))
                D = (U * w ** (-0.5 * alpha)) @ U.T
        if D is not None and _usable(D):
            right = balance_diagonal(np.linalg.solve(D, Ad @ D))
            out.append(LiftedCoordinates(t, D, right, unit))
    except (np.linalg.LinAlgError, ValueError):
        pass
    ranked = sorted(enumerate(out), key=lambda e: (taylor_scale(*balanced_data(loop, e[1])[:2]), e[0]))
    return [c for _, c in ranked]


def _usable(D: np.ndarray) -> bool:
    """Finite, with condition number at most :data:`LIFTED_MAX_SIMILARITY_COND` (what ``verify`` accepts)."""
    return bool(np.all(np.isfinite(D))) and np.linalg.cond(D) <= LIFTED_MAX_SIMILARITY_COND


def lifted_similarity(loop, unit: float = 1.0) -> LiftedCoordinates:
    """The first of :func:`lifted_coordinates` (the smaller Taylor scale)."""
    return lifted_coordinates(loop, unit)[0]
