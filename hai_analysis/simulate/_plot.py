"""Plotting of hybrid trajectories (matplotlib is imported lazily)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._errors import ParameterError

__all__ = ["plot_arc", "plot_samples"]

#: Style used inside ``plt.rc_context``; global rcParams are never changed.
_STYLE = {"lines.linewidth": 1.2, "axes.grid": True}
#: Height of one component's row of event lines in :func:`plot_samples`.
_EVENT_LINE_LENGTH = 0.8


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots()
    return ax


def _broken_at_jumps(t: np.ndarray, j: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN between ``(t, j)`` and ``(t, j+1)`` so jumps are not drawn as lines."""
    cut = np.flatnonzero(np.diff(j) != 0) + 1
    return np.insert(t, cut, np.nan), np.insert(v.astype(float), cut, np.nan)


def plot_arc(traj: Any, names: Any, ax: Any) -> list[Any]:
    """Implementation of :meth:`HybridTrajectory.plot`."""
    import matplotlib.pyplot as plt

    names = list(traj.state_names if names is None else ([names] if isinstance(names, str) else names))
    columns = []
    for name in names:
        if name in traj.state_names:
            columns.append(traj.state(name))
        elif name in traj.output_names:
            columns.append(traj.output(name))
        else:
            known = ", ".join(traj.state_names + traj.output_names)
            raise ParameterError(f"'{name}' is neither a state nor an output; known: {known}")
    with plt.rc_context(_STYLE):
        ax = _axes(ax)
        lines = []
        for name, col in zip(names, columns):
            tt, vv = _broken_at_jumps(traj.t, traj.j, col)
            (line,) = ax.plot(tt, vv, label=name)
            lines.append(line)
        ax.set_xlabel("t")
        if lines:
            ax.legend()
    return lines


def plot_samples(traj: Any, ax: Any) -> list[Any]:
    """Implementation of :meth:`HybridTrajectory.plot_samples`."""
    import matplotlib.pyplot as plt

    with plt.rc_context(_STYLE):
        ax = _axes(ax)
        collections = []
        for k, name in enumerate(traj.component_names):
            times = traj.sample_times(k)
            (coll,) = ax.eventplot(
                [times], lineoffsets=[k], linelengths=[_EVENT_LINE_LENGTH], colors=[f"C{k}"], label=name
            )
            collections.append(coll)
        ax.set_yticks(range(len(traj.component_names)), list(traj.component_names))
        ax.set_xlabel("t")
    return collections
