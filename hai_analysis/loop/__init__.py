"""Loop: closed-loop assembly under asynchronous event-triggered sampling, offsets, assumption checks."""

from ._closed_loop import SAMPLERS, ClosedLoop, assemble

__all__ = ["SAMPLERS", "ClosedLoop", "assemble"]
