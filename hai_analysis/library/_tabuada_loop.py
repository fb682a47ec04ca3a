"""The classical one-sampler event-triggered loop (Tabuada 2007) as a :class:`ClosedLoop`.

Built from the public blocks only: the plant is the system dynamics
``X' = A X + B R``, the status interface holds the sampled state with a ZOH
(``S+ = X``, ``e = S - X``), and the "commander" is the state-feedback
controller ``Yc = K Ys`` with ``Ys = S``, passed to the plant without a
second sampler (:func:`~hai_analysis.blocks.direct`).  Performance and trust
have no states.  The loop is therefore ``x' = A x + B K (x + e)`` with one
time-regularised trigger: sample when ``eta >= tau`` and
``|e|^2 >= sigma^2 |x|^2`` (``V = sigma^2 |X|^2``, ``W = |e|^2``); with
``sigma = 0`` it samples periodically.

Its tau parameter is called ``tau`` (not ``tau_p``): the toolkit reads
sampler names from :attr:`ClosedLoop.samplers`.  Defaults: Tabuada's example
``A = [[0, 1], [-2, 3]]``, ``B = [0; 1]``, ``K = [1, -4]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._errors import ModelDimensionError, ParameterError
from ._config import replace_checked
from ..blocks import (CommanderInterface, CommanderTrust, Parameter, ParameterSet, PerformanceEstimation,
                      StatusInterface, SystemDynamics, TriggerRule, direct, zoh)
from ..loop import ClosedLoop, assemble

__all__ = ["TabuadaConfig", "tabuada_loop", "tabuada_initial_state", "TABUADA_MISSIONS"]

#: Named initial plant states (the sampler has just sampled: e = 0).
TABUADA_MISSIONS = {"unit_x1": (1.0, 0.0), "unit_x2": (0.0, 1.0), "diagonal": (1.0, -1.0)}


@dataclass(frozen=True)
class TabuadaConfig:
    """Matrices and trigger settings of the classical loop.

    Attributes
    ----------
    A, B, K : tuple of tuples
        Plant, input and feedback matrices (rows); Tabuada (2007), also ETCetera's example.
    tau : float
        Default minimum inter-sample time [s] (parameter ``tau``).
    sigma : float
        Relative trigger threshold (parameter ``sigma``); 0 gives periodic sampling.
    """

    A: tuple = ((0.0, 1.0), (-2.0, 3.0))
    B: tuple = ((0.0,), (1.0,))
    K: tuple = ((1.0, -4.0),)
    tau: float = 0.1
    sigma: float = 0.0

    def with_overrides(self, **overrides) -> "TabuadaConfig":
        """A copy with fields replaced (unknown names raise :class:`ParameterError`)."""
        return replace_checked(self, overrides)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, K)`` as arrays, dimensions checked."""
        A, B, K = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (self.A, self.B, self.K))
        n, m = A.shape[0], B.shape[1]
        if A.shape != (n, n) or B.shape[0] != n or K.shape != (m, n):
            raise ModelDimensionError(f"A must be n x n, B n x m and K m x n; got {A.shape}, {B.shape}, {K.shape}")
        return A, B, K


def tabuada_loop(config: TabuadaConfig | None = None) -> ClosedLoop:
    """Build the classical one-sampler loop as a :class:`ClosedLoop`.

    Parameters
    ----------
    config : TabuadaConfig, optional
        Matrices and trigger settings (Tabuada's example when omitted).

    Returns
    -------
    ClosedLoop
        One sampler, ``"plant"``, with tau parameter ``tau``.

    Examples
    --------
    >>> loop = tabuada_loop()
    >>> loop.samplers.names, loop.samplers["plant"].tau, loop.state_names
    (('plant',), 'tau', ('x_1', 'x_2', 'S_0', 'S_1', 'eta_p'))
    """
    cfg = config or TabuadaConfig()
    A, B, K = cfg.matrices()
    n, m = A.shape[0], B.shape[1]
    ps = ParameterSet([Parameter("tau", cfg.tau, "minimum inter-sample time of the sampler [s]"),
                       Parameter("sigma", cfg.sigma, "relative threshold of the trigger |e| >= sigma |x|")])
    X, R = ca.SX.sym("X", n), ca.SX.sym("R", m)
    dynamics = SystemDynamics.define(X, R, ca.mtimes(ca.DM(A), X) + ca.mtimes(ca.DM(B), R), X, params=ps,
                                     state_names=[f"x_{i + 1}" for i in range(n)])
    S = ca.SX.sym("S", n)
    status = StatusInterface.define(zoh(n), S, S, params=ps)
    Ys = ca.SX.sym("Ys", n)
    P, T = ca.SX.sym("P", 0), ca.SX.sym("T", 0)
    performance = PerformanceEstimation.define(P, Ys, ca.SX(0, 1), params=ps)
    trust = CommanderTrust.define(T, ca.SX.sym("P_in", 0), Ys, ca.SX(0, 1), ca.mtimes(ca.DM(K), Ys), params=ps,
                                  output_names=[f"u_{i + 1}" for i in range(m)])
    rule = TriggerRule(lambda s: s.params["sigma"] ** 2 * ca.sumsqr(s.X), lambda e: ca.sumsqr(e), tau="tau",
                       name="plant")
    return assemble("tabuada2007", commander=CommanderInterface(direct(m)), dynamics=dynamics, status=status,
                    performance=performance, trust=trust, plant_trigger=rule, commander_trigger=None, params=ps)


def tabuada_initial_state(loop: ClosedLoop, mission: str, params=None) -> np.ndarray:
    """Initial state of a named mission (:data:`TABUADA_MISSIONS`), just sampled."""
    if mission not in TABUADA_MISSIONS:
        raise ParameterError(f"unknown mission {mission!r}; choose one of {', '.join(TABUADA_MISSIONS)}")
    x0 = np.asarray(TABUADA_MISSIONS[mission], dtype=float)
    n = loop.slices["X"].stop - loop.slices["X"].start
    if x0.size != n:
        x0 = np.resize(x0, n)
    return loop.initial_state(x0, [], [], params=params)
