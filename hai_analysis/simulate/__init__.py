"""Compiled simulation of hybrid systems ``(C, f, D, g)`` with located events.

The flow is integrated by a CasADi integrator compiled once per system
(CVODES by default, fixed-step Runge-Kutta as a fallback) on a grid of
spacing ``max_step``; guards and flow margins are evaluated on whole chunks
of the grid by mapped CasADi Functions, and each crossing is located to
``event_tol`` in time before the jump.  See :func:`simulate`.
"""

from ._settings import SimulationSettings
from ._simulator import Simulator, simulate
from ._system import HybridSystem, JumpComponent
from ._trajectory import HybridTrajectory, TerminationCause

__all__ = [
    "HybridSystem",
    "JumpComponent",
    "SimulationSettings",
    "Simulator",
    "simulate",
    "HybridTrajectory",
    "TerminationCause",
]
