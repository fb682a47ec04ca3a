"""Outputs of a system evaluated on request, on blocks of arc points.

A :class:`HybridTrajectory` from the simulator holds no outputs until they
are read: :attr:`~HybridTrajectory.y` evaluates every output at every arc
point, :meth:`~HybridTrajectory.output` only the one asked for, and
:meth:`~HybridTrajectory.outputs_at` only at the points asked for.  The
mapped Functions (all outputs, or one output, over :data:`OUTPUT_BLOCK`
points with ``p`` shared) are built once per system and cached.
"""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from ._system import HybridSystem

__all__ = ["OUTPUT_BLOCK", "OutputEvaluator", "output_evaluator"]

#: Points per call of a mapped outputs Function (the last block is padded).
OUTPUT_BLOCK = 256

# id(system) -> OutputEvaluator; dropped by a weakref finalizer with the system.
_CACHE: dict[int, "OutputEvaluator"] = {}


class OutputEvaluator:
    """The outputs Function of one system, mapped over blocks of points, whole or per output.

    Parameters
    ----------
    outputs : casadi.Function
        ``(t, x, p) -> y``.
    name : str
        Name stem of the mapped Functions.
    """

    def __init__(self, outputs: ca.Function, name: str) -> None:
        self._outputs, self._name = outputs, name
        self.n_y = int(outputs.nnz_out(0))
        self._maps: dict[int | None, ca.Function] = {}

    def _map(self, column: int | None) -> ca.Function:
        fun = self._maps.get(column)
        if fun is None:
            base = self._outputs
            if column is not None:
                sym = ca.SX if base.is_a("SXFunction") else ca.MX
                args = [sym.sym(base.name_in(i), base.sparsity_in(i)) for i in range(base.n_in())]
                base = ca.Function(f"{self._name}_output_{column}", args, [ca.vec(base.call(args)[0])[column]])
            fun = self._maps[column] = base.map(f"{base.name()}_map", "serial", OUTPUT_BLOCK, [2], [])
        return fun

    def evaluate(self, t: np.ndarray, x: np.ndarray, p: np.ndarray, column: int | None = None) -> np.ndarray:
        """Outputs at the points ``(t[i], x[i])``: shape ``(N, n_y)``, or ``(N,)`` for one ``column``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.asarray(x, dtype=float).reshape(t.size, -1)
        block, n_out = self._map(column), (1 if column is not None else self.n_y)
        y = np.empty((t.size, n_out))
        tb, xb = np.zeros((1, OUTPUT_BLOCK)), np.zeros((x.shape[1], OUTPUT_BLOCK))
        for start in range(0, t.size, OUTPUT_BLOCK):
            stop = min(start + OUTPUT_BLOCK, t.size)
            n = stop - start
            tb[0, :n], xb[:, :n] = t[start:stop], x[start:stop].T
            tb[0, n:], xb[:, n:] = tb[0, n - 1], xb[:, n - 1 : n]  # pad a short last block
            y[start:stop] = np.asarray(block(tb, xb, p), dtype=float).reshape(n_out, OUTPUT_BLOCK)[:, :n].T
        return y[:, 0] if column is not None else y


def output_evaluator(system: HybridSystem) -> OutputEvaluator | None:
    """The cached :class:`OutputEvaluator` of ``system`` (``None`` without outputs)."""
    if system.outputs is None or not system.output_names:
        return None
    key = id(system)
    evaluator = _CACHE.get(key)
    if evaluator is None:
        evaluator = _CACHE[key] = OutputEvaluator(system.outputs, system.name)
        weakref.finalize(system, _CACHE.pop, key, None)
    return evaluator
