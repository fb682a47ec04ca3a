"""Many missions of one system advanced together: batched chunks, per-mission events.

Every round, each unfinished mission takes its due jumps and asks for its
next chunk (:meth:`Simulator._begin`); the chunks of all missions are then
integrated by the chunk integrator mapped over the batch (CasADi
``Function.map`` with ``"thread"`` parallelisation), and the batch is
screened for events in a few more mapped calls (:meth:`._screen.Screener.batch`:
only the terms of open timer groups, in waves that a mission leaves at its
first event).  Each mission then
records its chunk up to its first event and locates that event alone
(:meth:`Simulator._absorb`), so the Python work per mission is a few
operations per chunk plus the work of its samples, and each member follows
exactly the arc it would follow alone: the batched Functions evaluate the
same compiled code on the same inputs.  On the exact path
(``SimulationSettings.flow_solver``, :mod:`._exact`) each member's chunk is
its propagators applied to its start point, the same call as alone, and
the screen is batched as above.

Missions are grouped in blocks of at most :data:`BATCH_BLOCK` (split evenly,
so blocks differ in size by at most one); the mapped Functions are built
once per block size and cached, at most :data:`BATCH_BLOCK` per system.
"""

from __future__ import annotations

import os
from typing import Mapping, Sequence

import numpy as np

from .._errors import ParameterError
from ._fastcall import FastCall
from ._mission import Mission as _Mission, Stop as _Stop
from ._trajectory import HybridTrajectory

__all__ = ["BATCH_BLOCK", "run_batch"]

#: Most missions integrated by one mapped call.
BATCH_BLOCK = 64
#: Default number of threads of the mapped calls (capped by the CPU count).
DEFAULT_THREADS = 2

ParamSpec = Mapping[str, float] | Sequence[float] | None


def _blocks(ready: list, limit: int = BATCH_BLOCK) -> list[list]:
    """``ready`` split into the fewest blocks of at most ``limit``, of sizes differing by at most one."""
    n_blocks = -(-len(ready) // limit)
    bounds = np.linspace(0, len(ready), n_blocks + 1).round().astype(int)
    return [ready[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


def _chunk_call(sim, size: int, threads: int) -> FastCall:
    """This thread's zero-copy call of the chunk integrator mapped over ``size`` missions."""
    cache = getattr(sim._local, "batch", None)
    if cache is None:
        cache = sim._local.batch = {}
    call = cache.get((size, threads))
    if call is None:
        call = cache[(size, threads)] = FastCall(sim._c.batch_map(size, threads))
    return call


def _param_list(params: ParamSpec | Sequence[ParamSpec] | np.ndarray, n: int) -> list[ParamSpec]:
    if params is None:
        return [None] * n
    if isinstance(params, Mapping):
        return [params] * n
    if isinstance(params, np.ndarray) and params.ndim == 1 and params.dtype != object:
        return [params] * n
    items = list(params)
    if len(items) != n:
        raise ParameterError(f"params must give one entry per mission ({n}); got {len(items)}")
    return items


def _chunk_block(sim, block: list[tuple[_Mission, float]], threads: int) -> list[tuple]:
    """The screened chunks of ``block`` (missions and chunk lengths): one mapped integration, batched screens."""
    c, n_x = sim._c, sim.system.n_x
    n_grid, size = c.grid.size, len(block)
    if sim._affine is not None:  # exact path: each member's propagators (cached per matrix and length)
        exact = sim._exact
        xs_all = np.stack([exact.chunk(m.t, h, m.x, m.p) for m, h in block])
    else:
        chunk_call = _chunk_call(sim, size, threads)
        chunk_call.args[0][:] = np.concatenate([m.x for m, _ in block])
        chunk_call.args[2][:] = np.concatenate([np.r_[m.t, h, m.p] for m, h in block])
        try:
            chunk_call.evaluate()
        except RuntimeError:
            # some member failed: each one alone, with the failure path of the single run
            return [sim._chunk(m.t, h, m.x, m.p) for m, h in block]
        xs_all = chunk_call.res[0].reshape(size, n_grid, n_x)
    grid_all = np.array([m.t + h * c.grid for m, h in block])
    xs_ok = np.where(np.all(np.isfinite(xs_all), axis=2)[:, :, None], xs_all, 0.0)
    psi_all = sim._screener.batch(grid_all, xs_ok, np.array([m.p for m, _ in block]), threads)
    return [
        sim._screen(grid_all[k], xs_all[k].copy(), lambda _xs, k=k: psi_all[k].copy())
        for k in range(size)
    ]


def run_batch(
    sim,
    x0s: Sequence[Sequence[float]] | np.ndarray,
    t_span: float | Sequence[float],
    *,
    params: ParamSpec | Sequence[ParamSpec] | np.ndarray = None,
    threads: int | None = None,
    throw: bool = False,
) -> list[HybridTrajectory]:
    """Simulate the missions ``x0s[i]`` (with ``params[i]``) of ``sim`` together.

    See :func:`simulate_batch` for the parameters.
    """
    x0_rows = [np.asarray(x0, dtype=float) for x0 in x0s]
    if not x0_rows:
        return []
    n_threads = DEFAULT_THREADS if threads is None else int(threads)
    if n_threads < 1:
        raise ParameterError(f"threads must be >= 1; got {threads!r}")
    n_threads = min(n_threads, os.cpu_count() or 1)
    missions = [sim._mission(*sim._inputs(x0, t_span, p)) for x0, p in zip(x0_rows, _param_list(params, len(x0_rows)))]
    active = list(missions)
    while active:
        ready: list[tuple[_Mission, float]] = []
        for m in active:
            try:
                h = sim._begin(m)
            except _Stop as stop:
                m.cause, m.detail = stop.cause, stop.detail
                continue
            if h is not None:  # None: the horizon is reached
                ready.append((m, h))
        for block in _blocks(ready) if ready else ():
            for (m, h), chunk in zip(block, _chunk_block(sim, block, n_threads)):
                try:
                    sim._absorb(m, h, chunk)
                except _Stop as stop:
                    m.cause, m.detail, m.stopped = stop.cause, stop.detail, True
        active = [m for m, _ in ready if not m.stopped]
    return [sim._finish(m, throw) for m in missions]
