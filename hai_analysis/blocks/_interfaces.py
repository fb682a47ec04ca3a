"""Interface protocols: how a sampler holds and reshapes what it samples.

A protocol is a flow/jump pair acting on the interface state ``s`` (the
reference ``R`` of the commander intervention interface, or the status ``S``
of the system status interface), driven by the sampled input ``y``
(``Yc`` or ``Ya``), with optional extra *memory* states ``m``:

    s' = f(y, s, m, t, p),   m' = f_m(...)        between samples
    s+ = g(y, s, m, t, p),   m+ = g_m(...)        at a sample

**How the sampling error is formed** (docs/model.md).  The paper
defines the error as *held value minus current value*, ``e = s - y`` in
offset coordinates; that only makes sense when ``s`` and ``y`` are the
same kind of signal (ZOH, FOH).  For a jump map that *processes* the
sample, such as the example's ``S1+ = S1 ⊙ Ya_1`` (a running product of
non-detection likelihoods), ``s - y`` does not vanish after a sample.  Two
readings are therefore supported, chosen per protocol by ``error``:

``"state"``
    ``e = s - y`` (the paper's literal definition; needs ``dim s == dim y``).
``"held"``
    the interface keeps the last sample ``ŷ`` as memory and
    ``e = ŷ - y``: the staleness of the information the interface acted
    on.  A sample resets it to exactly zero (jump factor ``lambda = 0``),
    whatever ``g`` does with the sample.  Default for custom protocols.

ZOH and FOH use ``"state"``, where both readings coincide for ZOH.

``"direct"`` (only :func:`direct`) is no sampler at all: the interface has no
state and passes its input through continuously.  A loop whose commander
interface is direct has one sampler (the classical event-triggered loop is
this case: the controller is the "commander" and acts on the held status).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import casadi as ca

from .._errors import ModelDefinitionError, ModelDimensionError
from ._freeze import as_column, empty, freeze, require_symbol
from ._parameters import ParameterSet

__all__ = ["InterfaceProtocol", "zoh", "foh", "custom_protocol", "direct", "ErrorReading"]

ErrorReading = Literal["state", "held"]
_ERROR_READINGS = ("state", "held")


@dataclass(frozen=True)
class InterfaceProtocol:
    """A frozen flow/jump pair of a sampler interface.

    Do not construct directly; use :func:`zoh`, :func:`foh` or
    :func:`custom_protocol`.

    Attributes
    ----------
    name : str
        Protocol name (``"ZOH"``, ``"FOH"`` or the user's).
    n_state, n_input : int
        Dimensions of the interface state ``s`` and sampled input ``y``.
    memory_names : tuple of str
        Names of the memory states ``m`` (the held sample ``ŷ`` of the
        ``"held"`` reading is included, named ``held_0, held_1, ...``).
    error : {"state", "held"}
        How the sampling error is formed (module docstring).
    flow : casadi.Function
        ``(y, s, m, t, p) -> (ds, dm)``.
    jump : casadi.Function
        ``(y, s, m, t, p) -> (s_plus, m_plus)``.
    sampling_error : casadi.Function
        ``(y, s, m) -> e``.
    initial_memory : casadi.Function
        ``(s0, y0, t0) -> m0``: memory consistent with a sample at ``t0``.
    params : ParameterSet or None
        Parameters used in the expressions.
    """

    name: str
    n_state: int
    n_input: int
    memory_names: tuple[str, ...]
    error: str
    flow: ca.Function
    jump: ca.Function
    sampling_error: ca.Function
    initial_memory: ca.Function
    params: ParameterSet | None = None

    @property
    def n_memory(self) -> int:
        """Number of memory states."""
        return len(self.memory_names)

    @property
    def n_error(self) -> int:
        """Dimension of the sampling error (0 for a direct interface)."""
        if self.error == "direct":
            return 0
        return self.n_state if self.error == "state" else self.n_input

    @property
    def is_direct(self) -> bool:
        """Whether the interface passes its input through without sampling (:func:`direct`)."""
        return self.error == "direct"


def _build(
    name: str,
    y: ca.SX,
    s: ca.SX,
    m: ca.SX,
    t: ca.SX,
    params: ParameterSet | None,
    ds,
    dm,
    s_plus,
    m_plus,
    m0_of: Callable[[ca.SX, ca.SX, ca.SX], ca.SX],
    memory_names: tuple[str, ...],
    error: str,
) -> InterfaceProtocol:
    if error not in _ERROR_READINGS:
        raise ModelDefinitionError(f"error reading must be one of {_ERROR_READINGS}; got {error!r}")
    n_y, n_s = y.numel(), s.numel()
    if error == "state" and n_s != n_y:
        raise ModelDimensionError(
            f"protocol '{name}': the 'state' error reading needs dim(s) == dim(y); got {n_s} and {n_y}. "
            "Use error='held' for a jump map that processes the sample."
        )
    p = params.symbol if params is not None else empty()
    ds, s_plus = as_column(ds, f"{name} flow"), as_column(s_plus, f"{name} jump")
    dm = as_column(dm, f"{name} memory flow") if m.numel() else empty()
    m_plus = as_column(m_plus, f"{name} memory jump") if m.numel() else empty()
    for expr, size, what in ((ds, n_s, "flow"), (s_plus, n_s, "jump")):
        if expr.numel() != size:
            raise ModelDimensionError(f"protocol '{name}': {what} has {expr.numel()} entries; the state has {n_s}")
    if error == "held":  # append the held sample yhat to the memory
        yhat = ca.SX.sym("yhat", n_y)
        m_all = ca.vertcat(m, yhat)
        dm, m_plus = ca.vertcat(dm, ca.SX.zeros(n_y)), ca.vertcat(m_plus, y)
        memory_names = memory_names + tuple(f"held_{k}" for k in range(n_y))
        e_expr = yhat - y
    else:
        m_all = m
        e_expr = s - y
    ins, names = [y, s, m_all, t, p], ["y", "s", "m", "t", "p"]
    flow = freeze(f"{name}_flow", ins, names, [ds, dm], ["ds", "dm"])
    jump = freeze(f"{name}_jump", ins, names, [s_plus, m_plus], ["s_plus", "m_plus"])
    err = freeze(f"{name}_error", [y, s, m_all], ["y", "s", "m"], [e_expr], ["e"])
    s0, y0, t0 = ca.SX.sym("s0", n_s), ca.SX.sym("y0", n_y), ca.SX.sym("t0")
    m0 = as_column(m0_of(s0, y0, t0), f"{name} initial memory") if m.numel() else empty()
    if error == "held":
        m0 = ca.vertcat(m0, y0)
    init = freeze(f"{name}_initial_memory", [s0, y0, t0], ["s0", "y0", "t0"], [m0], ["m0"])
    return InterfaceProtocol(name, n_s, n_y, memory_names, error, flow, jump, err, init, params)


def zoh(n: int, name: str = "ZOH") -> InterfaceProtocol:
    """Zero-order hold: ``s' = 0``, ``s+ = y``.

    Parameters
    ----------
    n : int
        Dimension of the held signal.
    name : str
        Protocol name.

    Examples
    --------
    >>> z = zoh(2)
    >>> z.jump([1.0, 2.0], [0.0, 0.0], [], 0.0, [])[0]
    DM([1, 2])
    """
    n = _positive(n, "zoh dimension")
    y, s, t = ca.SX.sym("y", n), ca.SX.sym("s", n), ca.SX.sym("t")
    return _build(name, y, s, empty(), t, None, ca.SX.zeros(n), empty(), y, empty(),
                  lambda s0, y0, t0: empty(), (), "state")


def foh(n: int, name: str = "FOH") -> InterfaceProtocol:
    """First-order hold: extrapolate the slope of the last two samples.

    ``s' = (y_k - y_{k-1}) / (t_k - t_{k-1})`` between samples and
    ``s+ = y``; the memory holds the slope, the last sample ``y_k`` and its
    time ``t_k``.  Before the second sample the slope is zero.  Samples are
    at least ``tau > 0`` apart, so the division is well defined on every
    solution.

    Parameters
    ----------
    n : int
        Dimension of the held signal.
    name : str
        Protocol name.
    """
    n = _positive(n, "foh dimension")
    y, s, t = ca.SX.sym("y", n), ca.SX.sym("s", n), ca.SX.sym("t")
    slope, y_k, t_k = ca.SX.sym("slope", n), ca.SX.sym("y_k", n), ca.SX.sym("t_k")
    m = ca.vertcat(slope, y_k, t_k)
    names = tuple(f"slope_{k}" for k in range(n)) + tuple(f"last_{k}" for k in range(n)) + ("t_last",)
    m_plus = ca.vertcat((y - y_k) / (t - t_k), y, t)
    return _build(name, y, s, m, t, None, slope, ca.SX.zeros(m.numel()), y, m_plus,
                  lambda s0, y0, t0: ca.vertcat(ca.SX.zeros(n), s0, t0), names, "state")


def direct(n: int, name: str = "direct") -> InterfaceProtocol:
    """No sampler: the interface output is its input at every instant.

    Only the commander interface may be direct; the loop then has a single
    sampler (the status interface) and no commander timer or error.

    Parameters
    ----------
    n : int
        Dimension of the passed-through signal.
    name : str
        Protocol name.

    Examples
    --------
    >>> d = direct(2)
    >>> d.is_direct, d.n_state, d.n_input, d.n_error
    (True, 0, 2, 0)
    """
    n = _positive(n, "direct dimension")
    y, t = ca.SX.sym("y", n), ca.SX.sym("t")
    s, m, p = empty(), empty(), empty()
    ins, names = [y, s, m, t, p], ["y", "s", "m", "t", "p"]
    flow = freeze(f"{name}_flow", ins, names, [empty(), empty()], ["ds", "dm"])
    jump = freeze(f"{name}_jump", ins, names, [empty(), empty()], ["s_plus", "m_plus"])
    err = freeze(f"{name}_error", [y, s, m], ["y", "s", "m"], [empty()], ["e"])
    s0, y0, t0 = empty(), ca.SX.sym("y0", n), ca.SX.sym("t0")
    init = freeze(f"{name}_initial_memory", [s0, y0, t0], ["s0", "y0", "t0"], [empty()], ["m0"])
    return InterfaceProtocol(name, 0, n, (), "direct", flow, jump, err, init, None)


def custom_protocol(
    name: str,
    y: ca.SX,
    s: ca.SX,
    flow,
    jump,
    *,
    t: ca.SX | None = None,
    memory: ca.SX | None = None,
    memory_flow=None,
    memory_jump=None,
    initial_memory: Callable[[ca.SX, ca.SX, ca.SX], ca.SX] | None = None,
    params: ParameterSet | None = None,
    error: ErrorReading = "held",
) -> InterfaceProtocol:
    """A user-defined flow/jump pair.

    Parameters
    ----------
    name : str
        Protocol name.
    y, s : casadi.SX
        Symbols of the sampled input and of the interface state.
    flow, jump : casadi.SX
        Expressions of ``s'`` and ``s+`` in ``y, s, memory, t`` and parameters.
    t : casadi.SX, optional
        Time symbol, if the expressions use time.
    memory, memory_flow, memory_jump : casadi.SX, optional
        Extra memory states and their flow and jump expressions.
    initial_memory : callable, optional
        ``(s0, y0, t0) -> m0``; required when ``memory`` is given.
    params : ParameterSet, optional
        The parameter set whose symbols the expressions use.
    error : {"held", "state"}
        How the sampling error is formed (module docstring).

    Examples
    --------
    The paper's status interface (product of non-detection likelihoods):

    >>> import casadi as ca
    >>> y, s = ca.SX.sym("y", 3), ca.SX.sym("s", 3)
    >>> pr = custom_protocol("product", y, s, ca.SX.zeros(3), s * y)
    >>> pr.error, pr.memory_names
    ('held', ('held_0', 'held_1', 'held_2'))
    """
    y, s = require_symbol(y, f"{name}: y"), require_symbol(s, f"{name}: s")
    t = require_symbol(t, f"{name}: t") if t is not None else ca.SX.sym("t")
    if memory is None:
        memory = empty()
        if memory_flow is not None or memory_jump is not None:
            raise ModelDefinitionError(f"protocol '{name}': memory_flow/memory_jump given without memory")
    else:
        memory = require_symbol(memory, f"{name}: memory")
        if initial_memory is None or memory_jump is None:
            raise ModelDefinitionError(f"protocol '{name}': memory needs memory_jump and initial_memory")
        memory_flow = ca.SX.zeros(memory.numel()) if memory_flow is None else memory_flow
    names = tuple(f"mem_{k}" for k in range(memory.numel()))
    return _build(name, y, s, memory, t, params, flow, memory_flow if memory.numel() else empty(), jump,
                  memory_jump if memory.numel() else empty(),
                  initial_memory or (lambda s0, y0, t0: empty()), names, error)


def _positive(n, what: str) -> int:
    if int(n) != n or n < 1:
        raise ModelDimensionError(f"{what} must be a positive integer; got {n!r}")
    return int(n)
