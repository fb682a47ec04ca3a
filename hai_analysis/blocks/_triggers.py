"""Trigger rules of the two samplers: ``V_i``, ``W_i`` and ``tau_i``.

Sampler ``i`` samples when its timer has reached the minimum inter-sample
time **and** the error has become large relative to the state:
``eta_i >= tau_i`` and ``V_i(q_i) <= W_i(e_i)`` (paper §III).  The toolkit
uses the closed, time-regularised sets of docs/model.md, flow and jump sets:

    C_i = {eta_i <= tau_i} ∪ {V_i >= W_i},   D_i = {eta_i >= tau_i} ∩ {V_i <= W_i}.

The paper's typeset sets (``D = {V <= W and eta = tau}``, ``C`` with a
strict inequality) are not closed, and a solution whose timer passes
``tau`` with ``V > W`` could never sample later; they are not offered as a
simulation mode because no solution semantics makes them meaningful.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca

__all__ = ["TriggerRule", "Signals"]


@dataclass(frozen=True)
class Signals:
    """Named symbolic signals of the closed loop, handed to trigger and output rules.

    Every field is a CasADi SX expression in the closed-loop state ``z``,
    time ``t`` and the parameter vector; ``params`` gives the parameter
    symbols by name (``signals.params["k_p"]``).
    """

    t: ca.SX
    X: ca.SX
    S: ca.SX
    P: ca.SX
    T: ca.SX
    R: ca.SX
    eta_p: ca.SX
    eta_c: ca.SX
    Ya: ca.SX
    Ys: ca.SX
    Yc: ca.SX
    E_a: ca.SX
    E_c: ca.SX
    e_m: ca.SX
    e_u: ca.SX
    params: Any


@dataclass(frozen=True)
class TriggerRule:
    """Trigger functions of one sampler.

    Parameters
    ----------
    V : callable
        ``V(signals) -> SX`` scalar, the state function ``V_i(q_i)``.
    W : callable
        ``W(e) -> SX`` scalar, the error function ``W_i(e_i)``.
    tau : str
        Name of the model parameter that holds ``tau_i``.
    name : str
        Label (``"plant"`` or ``"commander"``).

    Examples
    --------
    The paper's commander trigger, ``V_c = (Yc - 1.41)^2 + 0.01 e_u^2``,
    ``W_u = 10.01 e_u^2`` (constants named, not inline, in the library
    model):

    >>> rule = TriggerRule(lambda s: (s.Yc[0] - 1.41) ** 2 + 0.01 * s.e_u[0] ** 2,
    ...                    lambda e: 10.01 * e[0] ** 2, tau="h_commander", name="commander")
    """

    V: Callable[[Signals], ca.SX]
    W: Callable[[ca.SX], ca.SX]
    tau: str
    name: str = ""
