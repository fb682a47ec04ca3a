"""Emulation bound on the maximum allowable sampling interval (docs/certify.md, closed form).

For ``<dW/de, g> <= L W + H`` and ``<dV/dx, f> <= -alpha - H^2 + gamma^2 W^2``,
``U = V + gamma phi(eta) W^2`` decreases while ``phi`` runs from ``1/lambda``
down to ``lambda`` along ``phi' = -2 L phi - gamma (phi^2 + 1)``.  That run
time is ``T(gamma, L, lambda)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..._errors import ParameterError

__all__ = ["closed_form_tau", "phi_ode_tau"]

#: |gamma/L - 1| below this is treated as the case gamma = L.
EQUAL_CASE_TOL = 1e-12
#: Tolerances of the phi-ODE integration (time normalised by gamma + L; the absolute one is scaled by
#: gamma / (gamma + L), the slowest speed of psi and phi near 0).
ODE_RTOL = 1e-11
ODE_ATOL = 1e-13


def _check(gamma: float, L: float, lam: float) -> None:
    for name, val in (("gamma", gamma), ("L", L), ("lam", lam)):
        if not np.isfinite(val) or val < 0:
            raise ParameterError(f"{name} must be a finite number >= 0; got {val!r}")
    if lam >= 1:
        raise ParameterError(f"lam must be in [0, 1) (W(e+) <= lam W(e)); got {lam!r}")


def closed_form_tau(gamma: float, L: float, lam: float = 0.0) -> float:
    """Closed-form bound ``T(gamma, L, lambda)`` of docs/certify.md, closed form.

    Parameters
    ----------
    gamma : float
        L2 gain from ``W(e)`` to ``H(x)`` (>= 0).
    L : float
        Growth constant of ``W`` along the error dynamics (>= 0).
    lam : float
        Jump contraction ``W(e+) <= lam W(e)``, ``0 <= lam < 1`` (0 for ZOH).

    Returns
    -------
    float
        The bound; ``inf`` when ``gamma = 0`` and ``lam = 0``.

    Notes
    -----
    Three cases, with ``r = sqrt(|(gamma/L)^2 - 1|)``: ``gamma > L`` uses
    ``arctan``, ``gamma = L`` gives ``(1 - lam)/((1 + lam) L)``, ``gamma < L``
    uses ``artanh``.  ``L = 0`` (not covered by the notes' formula) is
    computed from the same integral, ``2 (pi/4 - arctan lam)/gamma``.

    Examples
    --------
    >>> round(closed_form_tau(7.25616, 4.12311), 5)
    0.16186
    """
    _check(gamma, L, lam)
    if gamma == 0.0:
        return math.inf if lam == 0.0 else math.log(1.0 / lam) / L
    if L == 0.0:
        return 2.0 * (math.pi / 4.0 - math.atan(lam)) / gamma
    ratio = gamma / L
    if abs(ratio - 1.0) <= EQUAL_CASE_TOL:
        return (1.0 - lam) / ((1.0 + lam) * L)
    if ratio > 1.0:      # r = sqrt(ratio^2 - 1) written so that it cannot overflow; L r = gamma sqrt(1 - 1/ratio^2)
        q = math.sqrt((1.0 - 1.0 / ratio) * (1.0 + 1.0 / ratio))
        r, Lr = ratio * q, gamma * q
    else:
        r = math.sqrt((1.0 - ratio) * (1.0 + ratio))
        Lr = L * r
    if lam == 0.0:       # arg = r; artanh(r) = ln((1 + r) / ratio) = ln(1 + r) - ln(gamma) + ln(L), exactly
        return (math.atan(r) if ratio > 1.0 else math.log1p(r) - math.log(gamma) + math.log(L)) / Lr
    arg = r * (1.0 - lam) / (2.0 * (lam / (1.0 + lam)) * (ratio - 1.0) + 1.0 + lam)
    if ratio > 1.0:
        return math.atan(arg) / Lr
    return math.atanh(arg) / Lr


def phi_ode_tau(gamma: float, L: float, lam: float = 0.0) -> float:
    """The same bound by integrating the phi ODE (independent check of :func:`closed_form_tau`).

    ``phi`` starts at ``1/lam`` (``+inf`` for ``lam = 0``).  The first half,
    from ``1/lam`` to 1, is integrated in ``psi = 1/phi``, which obeys
    ``psi' = gamma psi^2 + 2 L psi + gamma`` from ``psi = lam`` to 1; the second
    half, ``phi`` from 1 down to ``lam``, obeys ``-phi' = gamma phi^2 + 2 L phi
    + gamma``.  Both are integrated (RK45 with a terminal event), not assumed
    equal.  Time is normalised by ``gamma + L`` (the ODEs are integrated for
    ``gamma / (gamma + L)``, ``L / (gamma + L)`` and the time scaled back), so
    the tolerances are relative whatever the units of the loop.

    Examples
    --------
    >>> round(phi_ode_tau(7.25616, 4.12311), 5)
    0.16186
    """
    _check(gamma, L, lam)
    if gamma == 0.0 and lam == 0.0:
        return math.inf
    k = gamma + L                     # 0 only for gamma = L = 0 (lam > 0): nothing grows, the bound is inf
    if k == 0.0:
        return math.inf
    gamma, L = gamma / k, L / k
    atol = ODE_ATOL * gamma           # psi, phi move at speed >= gamma near 0: keeps the end-time error relative

    def run(rhs, start: float, target: float, sign: float) -> float:
        def hit(_t, y):
            return y[0] - target
        hit.terminal = True
        t_max = 1.0
        while True:
            sol = solve_ivp(rhs, (0.0, t_max), [start], events=hit, rtol=ODE_RTOL, atol=atol)
            if sol.t_events[0].size:
                return float(sol.t_events[0][0])
            t_max *= 10.0
            if t_max > 1e12:
                raise ParameterError("phi ODE did not reach its end point; check gamma and L")

    def g(s):
        return gamma * s * s + 2.0 * L * s + gamma

    first = run(lambda _t, y: [g(y[0])], lam, 1.0, 1.0)          # psi: lam -> 1
    second = run(lambda _t, y: [-g(y[0])], 1.0, lam, -1.0)        # phi: 1 -> lam
    return (first + second) / k
