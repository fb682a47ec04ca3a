"""Many runs of the validation layer on the batched engine: one ``run_batch`` call per simulator.

The validations, the boundary search and the sweep's tasks each prepare a list of runs
``(simulator, initial state, parameters)`` (drawing their random numbers in the order they always
did) and simulate the whole list with :func:`run_grouped`: the runs are grouped by simulator
(one compiled system and jump order) and each group is one
:meth:`~hai_analysis.simulate.Simulator.run_batch` call.  A batch member gives exactly the arc
the same run gives alone (same compiled code on the same inputs), so the results do not depend on
the grouping.
"""

from __future__ import annotations

from typing import Any, Sequence

__all__ = ["run_grouped", "VALIDATION_THREADS"]

#: Threads of the mapped calls of a batch (capped by the CPU count).  One: measured on the shared 2-core
#: machine, two threads cost about 10 % more CPU and wall time on validation arcs (the mapped integration is
#: a third of an arc's work; its event location is per member, in Python), and a sweep's worker processes
#: already fill the cores.
VALIDATION_THREADS = 1


def run_grouped(runs: Sequence[tuple[Any, Any, Any]], t_span, *, threads: int | None = None) -> list:
    """Simulate ``runs`` (``(simulator, x0, params)`` each) with one batch call per simulator.

    Parameters
    ----------
    runs : sequence of tuple
        ``(Simulator, x0, params)``; ``params`` as for :meth:`Simulator.run` (a dict of
        overrides, a full vector or ``None``).
    t_span : float or (float, float)
        Shared by every run.
    threads : int, optional
        Threads of the mapped calls; default :data:`VALIDATION_THREADS`.

    Returns
    -------
    list of HybridTrajectory
        In the order of ``runs``.
    """
    threads = VALIDATION_THREADS if threads is None else threads
    groups: dict[int, tuple[Any, list[int]]] = {}
    for k, (sim, _x0, _p) in enumerate(runs):
        groups.setdefault(id(sim), (sim, []))[1].append(k)
    out: list = [None] * len(runs)
    for sim, members in groups.values():
        trajs = sim.run_batch([runs[k][1] for k in members], t_span, params=[runs[k][2] for k in members],
                              threads=threads)
        for k, traj in zip(members, trajs):
            out[k] = traj
    return out
