"""hai_analysis: certified, simulation-checked stability of human-autonomy interaction.

Layers (lower never import higher): :mod:`~hai_analysis.blocks` (the five
subsystems) -> :mod:`~hai_analysis.simulate` (hybrid systems and the compiled
simulator) -> :mod:`~hai_analysis.loop` (closed loop under two event-triggered
samplers) -> :mod:`~hai_analysis.certify` -> :mod:`~hai_analysis.library`
(ready models) -> :mod:`~hai_analysis.reporting` (the paper's figures and
numbers) -> :mod:`~hai_analysis.validate` (sweeps, boundaries).

The simulator function is ``hai_analysis.simulate.simulate`` (the name
``hai_analysis.simulate`` is the subpackage).
"""

from ._errors import (
    HaiError,
    ModelDefinitionError,
    ModelDimensionError,
    ParameterError,
    SimulationError,
)
from .loop import ClosedLoop, assemble, check_assumptions, check_dwell_time
from .simulate import HybridSystem, HybridTrajectory, SimulationSettings, TerminationCause

__version__ = "0.1.0"

__all__ = [
    "ClosedLoop",
    "HaiError",
    "HybridSystem",
    "HybridTrajectory",
    "ModelDefinitionError",
    "ModelDimensionError",
    "ParameterError",
    "SimulationError",
    "SimulationSettings",
    "TerminationCause",
    "assemble",
    "check_assumptions",
    "check_dwell_time",
]
