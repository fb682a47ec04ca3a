"""The generic hybrid system ``(C, f, D, g)`` the simulator integrates.

A :class:`HybridSystem` is data: named, compiled CasADi Functions and the
names of states, parameters and outputs.  It follows the HyEQ convention

    x' = f(t, x, p)      while x in C
    x+ = g_k(t, x, p)    when  x in D_k,   D = D_1 ∪ ... ∪ D_m

with the sets given by *margins*:

* ``C = {x : c(t, x, p) >= 0 component-wise}`` (``flow_margin``; ``None``
  means ``C`` is the whole space);
* ``D_k = {x : d_k(t, x, p) >= 0}`` for a scalar guard ``d_k``
  (``JumpComponent.guard``).

Priority rule where ``C`` and ``D`` overlap: **jumps have priority** (HyEQ
``rule = 1``).  When several ``D_k`` contain the state, the components jump
one after another in ``jump_order`` (default: the order they are listed),
each guard being re-evaluated after the previous jump, so two samplers due
at once give two successive jumps ``j -> j+1 -> j+2`` at the same ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError

__all__ = ["JumpComponent", "HybridSystem"]


def _check_signature(fun: ca.Function, what: str, n_x: int, n_p: int, n_out: int | None) -> None:
    if not isinstance(fun, ca.Function):
        raise ModelDefinitionError(f"{what} must be a casadi.Function of (t, x, p); got {type(fun).__name__}")
    if fun.n_in() != 3:
        raise ModelDefinitionError(f"{what} '{fun.name()}' must take exactly 3 inputs (t, x, p); it takes {fun.n_in()}")
    sizes = [fun.size1_in(i) * fun.size2_in(i) for i in range(3)]
    if sizes[0] != 1 or sizes[1] != n_x or sizes[2] != n_p:
        raise ModelDefinitionError(
            f"{what} '{fun.name()}' has input sizes (t={sizes[0]}, x={sizes[1]}, p={sizes[2]}); "
            f"expected (1, {n_x}, {n_p}) to match the state and parameter names"
        )
    if n_out is not None and fun.size1_out(0) * fun.size2_out(0) != n_out:
        raise ModelDefinitionError(
            f"{what} '{fun.name()}' returns {fun.size1_out(0) * fun.size2_out(0)} values; expected {n_out}"
        )


@dataclass(frozen=True)
class JumpComponent:
    """One part ``D_k, g_k`` of the jump set and jump map.

    Parameters
    ----------
    name : str
        Name used in the sample log (e.g. ``"plant"``, ``"commander"``).
    guard : casadi.Function
        ``(t, x, p) -> d`` scalar; the component may jump when ``d >= 0``.
    jump_map : casadi.Function
        ``(t, x, p) -> x+``.
    """

    name: str
    guard: ca.Function
    jump_map: ca.Function


@dataclass(frozen=True)
class HybridSystem:
    """A hybrid system ``(C, f, D, g)`` given by compiled CasADi Functions.

    Parameters
    ----------
    name : str
        Name of the system.
    state_names : tuple of str
        One name per state component.
    flow : casadi.Function
        ``(t, x, p) -> dx/dt``.
    jumps : tuple of JumpComponent
        The parts of ``D`` and ``g``; may be empty (a pure flow).
    flow_margin : casadi.Function or None
        ``(t, x, p) -> c`` (a vector); ``C = {c >= 0}``.  ``None``: ``C`` is
        the whole space.
    param_names : tuple of str
        Names of the components of ``p``.
    param_values : numpy.ndarray
        Default values of ``p``.
    outputs : casadi.Function or None
        ``(t, x, p) -> y`` recorded along the arc.
    output_names : tuple of str
        One name per output component.
    jump_order : tuple of int or None
        Order in which jump components due at the same instant are applied;
        ``None`` means the listed order.

    Examples
    --------
    A bouncing ball with restitution 0.8:

    >>> import casadi as ca, numpy as np
    >>> t = ca.SX.sym("t"); x = ca.SX.sym("x", 2); p = ca.SX.sym("p", 1)
    >>> f = ca.Function("f", [t, x, p], [ca.vertcat(x[1], -9.81)])
    >>> d = ca.Function("d", [t, x, p], [ca.fmin(-x[0], -x[1])])
    >>> g = ca.Function("g", [t, x, p], [ca.vertcat(0, -p[0] * x[1])])
    >>> ball = HybridSystem("ball", ("h", "v"), f, (JumpComponent("bounce", d, g),),
    ...                     param_names=("e",), param_values=np.array([0.8]))
    >>> ball.n_x
    2
    """

    name: str
    state_names: tuple[str, ...]
    flow: ca.Function
    jumps: tuple[JumpComponent, ...] = ()
    flow_margin: ca.Function | None = None
    param_names: tuple[str, ...] = ()
    param_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    outputs: ca.Function | None = None
    output_names: tuple[str, ...] = ()
    jump_order: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "param_names", tuple(self.param_names))
        object.__setattr__(self, "output_names", tuple(self.output_names))
        object.__setattr__(self, "jumps", tuple(self.jumps))
        pv = np.asarray(self.param_values, dtype=float).reshape(-1)
        pv.setflags(write=False)
        object.__setattr__(self, "param_values", pv)
        if len(set(self.state_names)) != len(self.state_names):
            raise ModelDefinitionError(f"state names of '{self.name}' must be unique: {self.state_names}")
        if pv.size != len(self.param_names):
            raise ModelDefinitionError(
                f"'{self.name}' has {len(self.param_names)} parameter names but {pv.size} values"
            )
        n_x, n_p = self.n_x, self.n_p
        _check_signature(self.flow, "flow", n_x, n_p, n_x)
        if self.flow_margin is not None:
            _check_signature(self.flow_margin, "flow_margin", n_x, n_p, None)
        for jc in self.jumps:
            _check_signature(jc.guard, f"guard of jump '{jc.name}'", n_x, n_p, 1)
            _check_signature(jc.jump_map, f"jump map of '{jc.name}'", n_x, n_p, n_x)
        if self.outputs is not None:
            _check_signature(self.outputs, "outputs", n_x, n_p, len(self.output_names))
        if self.jump_order is not None:
            order = tuple(int(k) for k in self.jump_order)
            if sorted(order) != list(range(len(self.jumps))):
                raise ModelDefinitionError(
                    f"jump_order {order} must be a permutation of 0..{len(self.jumps) - 1}"
                )
            object.__setattr__(self, "jump_order", order)

    @property
    def n_x(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def n_p(self) -> int:
        """Number of parameters."""
        return len(self.param_names)

    def params(self, overrides: dict[str, float] | None = None) -> np.ndarray:
        """Parameter vector with named overrides.

        Parameters
        ----------
        overrides : dict, optional
            ``{name: value}``; unknown names raise :class:`~hai_analysis.ParameterError`.

        Returns
        -------
        numpy.ndarray
            A fresh copy of the default values with the overrides applied.
        """
        from .._errors import ParameterError

        p = np.array(self.param_values, dtype=float)
        for key, value in (overrides or {}).items():
            if key not in self.param_names:
                raise ParameterError(
                    f"'{key}' is not a parameter of '{self.name}'; known parameters: {', '.join(self.param_names)}"
                )
            p[self.param_names.index(key)] = float(value)
        return p

    def with_jump_order(self, order: tuple[int, ...]) -> "HybridSystem":
        """Return a copy whose simultaneous jumps are applied in ``order``."""
        from dataclasses import replace

        return replace(self, jump_order=tuple(order))
