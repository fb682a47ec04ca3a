"""Compiled simulation of hybrid systems ``(C, f, D, g)`` with located events.

The flow is integrated by a CasADi integrator compiled once per system
(CVODES by default, fixed-step Runge-Kutta as a fallback) on a grid of
spacing ``max_step``; guards and flow margins are screened on blocks of the
grid by mapped CasADi Functions (only those whose timers have expired), and
each crossing is located to ``event_tol`` in time before the jump, on the
dense output by default.  A flow affine in the state and independent of
time is not integrated but propagated exactly by matrix exponentials
(``SimulationSettings.flow_solver``, recorded as
``HybridTrajectory.flow_solver``; docs/simulate.md).  See :func:`simulate`;
:func:`simulate_batch` advances many missions together.
"""

from ._settings import SimulationSettings
from ._simulator import Simulator, simulate, simulate_batch
from ._system import HybridSystem, JumpComponent
from ._trajectory import HybridTrajectory, TerminationCause
from ._settings import DEFAULT_MAX_STEP

__all__ = [
    "HybridSystem",
    "JumpComponent",
    "SimulationSettings",
    "Simulator",
    "simulate",
    "simulate_batch",
    "HybridTrajectory",
    "TerminationCause", "DEFAULT_MAX_STEP",
]
