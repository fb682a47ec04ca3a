"""Loop: closed-loop assembly under asynchronous event-triggered sampling, offsets, assumption checks."""

from ._assumptions import AssumptionReport, AssumptionResult, CheckStatus, check_assumptions
from ._dwell import DwellTimeCheck, check_dwell_time, loop_dwell_time
from ._closed_loop import SAMPLERS, ClosedLoop, assemble
from ._samplers import Sampler, SamplerSet
from ._offsets import OffsetCoordinates, OperatingPoint, find_operating_point, offset_coordinates

__all__ = [
    "SAMPLERS",
    "AssumptionReport",
    "AssumptionResult",
    "CheckStatus",
    "ClosedLoop",
    "DwellTimeCheck",
    "check_dwell_time",
    "loop_dwell_time",
    "Sampler",
    "SamplerSet",
    "OffsetCoordinates",
    "OperatingPoint",
    "assemble",
    "check_assumptions",
    "find_operating_point",
    "offset_coordinates",
]
