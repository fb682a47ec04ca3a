"""Zero-copy calls of compiled CasADi Functions from numpy.

Calling a ``casadi.Function`` with numpy arrays converts every argument to a
``DM`` and every result back, which costs 50–100 µs a call, for functions
whose evaluation takes 0.2–10 µs.  A :class:`FastCall` binds preallocated,
contiguous numpy arrays to the Function's evaluation buffer
(``Function.buffer()``, CasADi >= 3.6) once; a call then copies the inputs
into those arrays and runs the evaluation in place.

A FastCall owns mutable buffers, so it is neither re-entrant nor thread
safe: each :class:`~hai_analysis.simulate.Simulator` makes its own.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._errors import SimulationError

__all__ = ["FastCall"]

#: CasADi's evaluation flag for success (``Function.buffer`` returns it).
_EVAL_OK = 0


class FastCall:
    """A compiled Function evaluated in place on preallocated numpy arrays.

    Parameters
    ----------
    fun : casadi.Function
        Any Function; inputs and outputs are taken as dense column-major
        vectors of ``nnz`` entries.
    check : bool, default True
        Check the evaluation's return flag.  Integrators raise on failure
        anyway; functions that report failure by a flag (MX graphs with
        embedded calls) need the check; pure SX graphs never fail, so the
        simulator skips it for them (it costs about 3 µs a call).

    Attributes
    ----------
    args, res : list of numpy.ndarray
        The bound input and output arrays (1-D, length ``nnz``).  The result
        arrays are overwritten by the next call: copy what must be kept.

    Examples
    --------
    >>> import casadi as ca, numpy as np
    >>> x = ca.SX.sym("x", 2)
    >>> call = FastCall(ca.Function("f", [x], [2 * x]))
    >>> call(np.array([1.0, 2.0]))[0].tolist()
    [2.0, 4.0]
    """

    def __init__(self, fun: ca.Function, check: bool = True) -> None:
        self.fun, self._check = fun, check
        self.args = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self.res = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        self._buffer, self._eval = fun.buffer()
        for i, arr in enumerate(self.args):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self.res):
            self._buffer.set_res(i, memoryview(arr))

    def __call__(self, *values: Any) -> list[np.ndarray]:
        """Evaluate with ``values`` for the leading inputs (the others keep their content).

        Each value is a scalar or a flat array of the input's ``nnz``
        (matrices column-major, as CasADi stores them).

        Raises
        ------
        RuntimeError
            When the evaluation fails (e.g. an integrator's step failure),
            like a plain call of the Function.
        """
        for arr, value in zip(self.args, values):
            arr[:] = value
        self.evaluate()
        return self.res

    def evaluate(self) -> None:
        """Evaluate on the current content of :attr:`args`."""
        self._eval()
        if self._check and self._buffer.ret() != _EVAL_OK:
            raise RuntimeError(f"evaluation of '{self.fun.name()}' failed (return flag {self._buffer.ret()})")


def fast_calls(funs: dict[str, ca.Function], unchecked: frozenset[str] = frozenset()) -> dict[str, FastCall]:
    """One :class:`FastCall` per named Function (``unchecked``: names whose return flag is not checked).

    Raises
    ------
    SimulationError
        If this CasADi has no ``Function.buffer`` (CasADi < 3.6).
    """
    try:
        return {name: FastCall(fun, check=name not in unchecked) for name, fun in funs.items()}
    except AttributeError as err:  # pragma: no cover - depends on the installed CasADi
        raise SimulationError(f"the simulator needs casadi >= 3.6 (Function.buffer); got {ca.__version__}") from err
