"""The record of one mission being simulated: its growing arc and current point."""

from __future__ import annotations

import numpy as np

from ._events import EventCalls
from ._trajectory import TerminationCause

__all__ = ["Arc", "Mission", "Stop"]


class Stop(Exception):
    """Ends the main loop of a mission with a termination cause (internal)."""

    def __init__(self, cause: TerminationCause, detail: str = "") -> None:
        super().__init__(cause.name)
        self.cause, self.detail = cause, detail


class Arc:
    """Growing record of the hybrid arc and of the sample log."""

    def __init__(self, t0: float, x0: np.ndarray) -> None:
        self.t: list[np.ndarray] = [np.array([t0])]
        self.j: list[np.ndarray] = [np.array([0])]
        self.x: list[np.ndarray] = [x0[None, :]]
        self.jumps: list[tuple[int, float, int, np.ndarray, np.ndarray]] = []

    def flow(self, t: np.ndarray, x: np.ndarray, j: int) -> None:
        if t.size:
            self.t.append(t)
            self.j.append(np.full(t.size, j))
            self.x.append(x)

    def jump(self, k: int, t: float, j: int, x_before: np.ndarray, x_after: np.ndarray) -> None:
        self.jumps.append((k, t, j, x_before, x_after))
        self.flow(np.array([t]), x_after[None, :], j + 1)


class Mission:
    """One mission being advanced: its arc, current point ``(t, x, j)``, ``p`` and horizon."""

    __slots__ = ("arc", "t", "x", "j", "p", "tf", "cause", "detail", "events", "stopped")

    def __init__(self, x0: np.ndarray, t0: float, tf: float, p: np.ndarray, events: EventCalls) -> None:
        self.arc, self.t, self.x, self.j, self.p, self.tf = Arc(t0, x0), t0, x0, 0, p, tf
        self.cause, self.detail, self.events = TerminationCause.END_OF_HORIZON, "", events
        self.stopped = False
