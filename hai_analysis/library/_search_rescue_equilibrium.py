"""The commander equilibrium ``A_c = (P*, T*, R*)`` of the paper's example.

The paper draws ``P*`` and ``T*`` in its Figs. 3, 4 and 6 but never defines
them; :func:`commander_equilibrium` is our reading (every survivor found,
formation settled at ``R* = g T*``).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.optimize import brentq

from .._errors import ParameterError
from ..loop import ClosedLoop

__all__ = ["commander_equilibrium"]

#: Search interval of the trust fixed point starts at [0, this] and doubles until it brackets a root.
_EQ_BRACKET_START = 1.0
#: Doublings allowed when bracketing the trust fixed point.
_EQ_BRACKET_DOUBLINGS = 20
#: Absolute tolerance of the fixed-point solve.
_EQ_XTOL = 1e-13
#: A block equation counts as satisfied at the equilibrium below this residual.
_EQ_CHECK_TOL = 1e-9


def _formation(radius: float, n_agents: int) -> np.ndarray:
    """Agent positions ``[x1, y1, x2, y2, ...]`` of the rigid ring of ``radius`` centred at 0."""
    theta = 2.0 * np.pi * np.arange(n_agents) / n_agents
    return np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1).ravel()


def _root_of_affine(fun, lo: float = 0.0, hi: float = 1.0) -> float:
    """Root of a function that is affine in its argument (two evaluations)."""
    f0, f1 = fun(lo), fun(hi)
    if f1 == f0:
        raise ParameterError("the performance or trust equation does not depend on its own state; "
                             "the commander block has no isolated equilibrium")
    return lo - f0 * (hi - lo) / (f1 - f0)


def commander_equilibrium(loop: ClosedLoop, params: Mapping[str, float] | None = None) -> tuple[float, float, float]:
    """The equilibrium ``(P*, T*, R*)`` of the commander block once every survivor is found.

    The paper draws ``P*`` and ``T*`` in its Figs. 3, 4 and 6 but never
    names them; this is our reading.  When every survivor is found
    (``S1 = 0``) and the formation has settled into the rigid ring of
    radius ``R*`` (the reference radius the commander holds), the sampled
    status is ``S = [0, ..., 0, cohesion(R*)]`` and the commander block
    ``P' = f_p(Ys, P)``, ``T' = f_c(P, T)``, ``Yc = h_c(Ys, T)`` is at rest
    when ``f_p = 0``, ``f_c = 0`` and ``R* = Yc``.  For the paper's blocks
    this is the scalar fixed point

        ``T* = P* = (w_f (a - 0) + w_c cohesion(g T*)) / r_P``,  ``R* = g T*``

    (``a = 1`` under the default found-fraction reading).  It is solved
    with :func:`scipy.optimize.brentq` on the loop's own compiled Functions
    ``h_a`` (cohesion of the ring), ``h_s``, ``f_p``, ``f_c`` and ``h_c``, so
    no formula of the model is written again here.  The point does not
    depend on the mission; each run's own end-of-horizon value
    ``P_end = w·Ys(S_end)/r_P`` (which differs when a survivor is missed)
    is given by the report.

    Parameters
    ----------
    loop : ClosedLoop
        A loop built by :func:`~hai_analysis.library.search_and_rescue`.
    params : mapping, optional
        Parameter overrides (the point depends on ``weight_*``,
        ``performance_rate``, ``intervention_gain``, ``sigma_*`` and
        ``found_offset``, not on ``tau`` or ``k_p``).

    Returns
    -------
    tuple of float
        ``(P*, T*, R*)``.

    Raises
    ------
    ParameterError
        If no fixed point is bracketed or the blocks have no isolated equilibrium.

    Examples
    --------
    >>> from hai_analysis.library import search_and_rescue
    >>> P, T, R = commander_equilibrium(search_and_rescue())
    >>> round(P, 3), round(T, 3), round(R, 3)  # doctest: +SKIP
    """
    p = loop.param_values(params)
    n_x = loop.slices["X"].stop - loop.slices["X"].start
    n_s = loop.slices["S"].stop - loop.slices["S"].start
    dyn, st, pe, tr = loop.dynamics, loop.status, loop.performance, loop.trust
    n_ec = tr.f_c.size1_in(1)
    no_env = np.zeros(n_ec)

    def blocks(T: float) -> tuple[np.ndarray, float, float]:
        Ys_guess = np.asarray(st.h_s(np.zeros(n_s), p)).ravel()
        R = float(tr.h_c(Ys_guess, T, p))  # h_c reads T only for the paper's blocks
        Ya = np.asarray(dyn.h_a(_formation(R, n_x // 2), p)).ravel()
        S = np.concatenate([np.zeros(n_s - 1), Ya[n_s - 1:]])
        Ys = np.asarray(st.h_s(S, p)).ravel()
        P = _root_of_affine(lambda P_: float(pe.f_p(Ys, P_, p)))
        T_new = _root_of_affine(lambda T_: float(tr.f_c(P, no_env, T_, p)))
        return Ys, P, T_new

    def gap(T: float) -> float:
        return blocks(T)[2] - T

    lo, hi = 0.0, _EQ_BRACKET_START
    g_lo = gap(lo)
    for _ in range(_EQ_BRACKET_DOUBLINGS):
        if np.sign(gap(hi)) != np.sign(g_lo) or gap(hi) == 0.0:
            break
        lo, g_lo, hi = hi, gap(hi), 2.0 * hi
    else:
        raise ParameterError(f"no commander equilibrium found in T ∈ [0, {hi:g}]; check the trust and "
                             "performance parameters (performance_rate > 0, trust_rate > 0)")
    T_star = float(brentq(gap, lo, hi, xtol=_EQ_XTOL))
    Ys, P_star, _ = blocks(T_star)
    R_star = float(tr.h_c(Ys, T_star, p))
    check = max(abs(float(pe.f_p(Ys, P_star, p))), abs(float(tr.f_c(P_star, no_env, T_star, p))))
    if check > _EQ_CHECK_TOL:
        raise ParameterError(f"the commander equilibrium solve left a residual {check:.2e}")
    return float(P_star), T_star, R_star
