"""Small-gain helpers for two blocks with linear gains (docs/certify.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import ParameterError

__all__ = ["LinearSmallGain", "check_sandwich"]

#: Points of the default grid for :func:`check_sandwich`.
SANDWICH_GRID_POINTS = 200


@dataclass(frozen=True)
class LinearSmallGain:
    """Gains ``chi_p(s) = a s``, ``chi_c(s) = b s`` and the geometric-mean ``rho(s) = sqrt(a/b) s``.

    ``chi_p ∘ chi_c < id`` iff ``a b < 1``; then ``a < sqrt(a/b) < 1/b``, i.e.
    ``chi_p < rho < chi_c^{-1}`` strictly, and ``U = max(V_p, rho(V_c))``
    (Liberzon–Nesic–Teel 2014).

    Examples
    --------
    >>> sg = LinearSmallGain(0.5, 1.0)
    >>> sg.holds, sg.rho_slope
    (True, 0.7071067811865476)
    >>> sg.U(1.0, 2.0)
    1.4142135623730951
    """

    a: float
    b: float

    def __post_init__(self) -> None:
        for name in ("a", "b"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"gain slope {name} must be finite and >= 0; got {v!r}")

    @property
    def holds(self) -> bool:
        """``chi_p(chi_c(s)) = a b s < s`` for all ``s > 0``."""
        return self.a * self.b < 1.0

    @property
    def mean_slope(self) -> float:
        """``sqrt(a/b)``, the geometric mean of the slopes of ``chi_p`` and ``chi_c^{-1}`` (``2a`` if ``b = 0``,
        where ``chi_c^{-1} = inf`` and any slope above ``a`` works; 1 if both are 0), whether or not the
        small-gain condition holds (the record of a negative outcome states it too)."""
        if self.b <= 0:
            return float(2.0 * self.a) if self.a > 0 else 1.0
        return float(np.sqrt(self.a / self.b))

    @property
    def rho_slope(self) -> float:
        """Slope of ``rho``: :attr:`mean_slope`, strictly between ``chi_p`` and ``chi_c^{-1}`` when the condition
        holds.

        Raises
        ------
        ParameterError
            When ``a b >= 1``: no such ``rho`` exists.
        """
        if not self.holds:
            raise ParameterError(f"no rho exists: a*b = {self.a * self.b:.6g} >= 1 (small-gain condition fails)")
        return self.mean_slope

    def rho(self, s):
        """``rho(s)`` (linear)."""
        return self.rho_slope * np.asarray(s, dtype=float)

    def U(self, v_p, v_c):
        """``max(V_p, rho(V_c))`` (a float for scalar inputs)."""
        out = np.maximum(np.asarray(v_p, dtype=float), self.rho(v_c))
        return float(out) if out.ndim == 0 else out

    def rho_between(self, s) -> bool:
        """``chi_p(s) < rho(s) < chi_c^{-1}(s)`` at every ``s > 0`` given."""
        s = np.asarray(s, dtype=float)
        s = s[s > 0]
        return bool(np.all(self.a * s < self.rho(s)) and np.all(self.rho(s) < s / self.b))


def check_sandwich(V, lower, upper, dim: int, radii=None) -> tuple[bool, float | None]:
    """Check ``lower(|z|) <= V(z) <= upper(|z|)`` on sample points, including large radii.

    Parameters
    ----------
    V : callable
        ``V(z)`` for an array ``z`` of shape ``(dim,)``.
    lower, upper : callable
        Class-K-infinity bounds as functions of ``r = |z|``.
    dim : int
        Dimension of ``z``.
    radii : array_like, optional
        Radii to test (default geometric 1e-3 .. 1e3, ``SANDWICH_GRID_POINTS``
        points); at each radius the directions ``±e_i`` and ``±(1,..,1)/sqrt(dim)``
        are tested.  The largest radii act as the asymptotic check.  A grid
        check is evidence, not a proof.

    Returns
    -------
    (bool, float or None)
        Whether it holds, and the first radius where it fails.

    Examples
    --------
    >>> ok, _ = check_sandwich(lambda z: z @ z, lambda r: 0.5 * r**2, lambda r: 2 * r**2, dim=2)
    >>> ok
    True
    """
    if int(dim) != dim or dim < 1:
        raise ParameterError(f"dim must be a positive integer; got {dim!r}")
    radii = np.geomspace(1e-3, 1e3, SANDWICH_GRID_POINTS) if radii is None else np.asarray(radii, dtype=float)
    eye = np.eye(int(dim))
    dirs = np.vstack([eye, -eye, np.ones((1, dim)) / np.sqrt(dim), -np.ones((1, dim)) / np.sqrt(dim)])
    for r in radii:
        for u in dirs:
            v = float(V(r * u))
            if not (lower(r) <= v <= upper(r)):
                return False, float(r)
    return True, None
