"""The paper's five subsystems (§II), each frozen into named CasADi Functions.

=====================================  ==========  =========================================
block                                  state       Functions
=====================================  ==========  =========================================
:class:`CommanderInterface` (sampler 2) ``R``      protocol ``f_r``, ``g_r``
:class:`SystemDynamics`                ``X``       ``f_a(R, E_a, X, p)``, ``h_a(X, p)``, ``E_a(t, p)``
:class:`StatusInterface` (sampler 1)   ``S``       protocol ``f_s``, ``g_s``; ``h_s(S, p)``
:class:`PerformanceEstimation`         ``P``       ``f_p(Ys, P, p)``
:class:`CommanderTrust`                ``T``       ``f_c(P, E_c, T, p)``, ``h_c(Ys, T, p)``, ``E_c(t, p)``
=====================================  ==========  =========================================

The per-commander vector ``kappa`` of the paper is a named subset of the
model's :class:`~hai_analysis.blocks.ParameterSet` (``kappa_names`` of
:class:`CommanderTrust`): the Functions receive it inside ``p``, so a sweep
over a commander population changes parameter values, never the graphs.

Each block is built with ``define(...)`` from CasADi SX symbols and
expressions; a stray symbol raises :class:`~hai_analysis.ModelDefinitionError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .._errors import ModelDefinitionError, ModelDimensionError
from ._freeze import as_column, empty, freeze, require_symbol
from ._interfaces import InterfaceProtocol
from ._parameters import ParameterSet

__all__ = [
    "CommanderInterface",
    "SystemDynamics",
    "StatusInterface",
    "PerformanceEstimation",
    "CommanderTrust",
]


def _pvec(params: ParameterSet | None) -> ca.SX:
    return params.symbol if params is not None else empty()


def _names(given, n: int, stem: str) -> tuple[str, ...]:
    if given is None:
        return tuple(f"{stem}_{k}" for k in range(n)) if n != 1 else (stem,)
    given = tuple(given)
    if len(given) != n:
        raise ModelDimensionError(f"{len(given)} names given for the {n} components of {stem}")
    return given


def _env(name: str, sym, env, t, params) -> tuple[ca.SX, ca.Function]:
    """The input symbol (or an empty slot) and its frozen signal ``E(t, p)``, dimensions checked."""
    sym = require_symbol(sym, name) if sym is not None else empty()
    t = require_symbol(t, f"{name}: t") if t is not None else ca.SX.sym("t")
    e = as_column(env, name) if env is not None else empty()
    if e.numel() != sym.numel():
        raise ModelDimensionError(f"{name} has {sym.numel()} components but its signal env has {e.numel()}")
    return sym, freeze(name, [t, _pvec(params)], ["t", "p"], [e], [name])


def _derivative(expr, state: ca.SX, name: str, state_name: str) -> ca.SX:
    """``expr`` as a column with one entry per component of ``state``."""
    d = as_column(expr, name)
    if d.numel() != state.numel():
        raise ModelDimensionError(f"{name} has {d.numel()} components; {state_name} has {state.numel()}")
    return d


@dataclass(frozen=True)
class CommanderInterface:
    """Commander intervention interface: samples ``Yc`` into the reference ``R``.

    Parameters
    ----------
    protocol : InterfaceProtocol
        Flow/jump pair ``f_r, g_r`` (e.g. :func:`~hai_analysis.blocks.zoh`).
    names : tuple of str, optional
        Names of the components of ``R``.
    """

    protocol: InterfaceProtocol
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", _names(self.names or None, self.protocol.n_state, "R"))

    @property
    def n_r(self) -> int:
        """Dimension of ``R`` (the passed-through ``Yc`` for a direct interface)."""
        return self.protocol.n_input if self.protocol.is_direct else self.protocol.n_state


@dataclass(frozen=True)
class SystemDynamics:
    """System controller and dynamics ``X' = f_a(R, E_a, X)``, ``Ya = h_a(X)``."""

    f_a: ca.Function
    h_a: ca.Function
    env: ca.Function
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    n_r: int
    params: ParameterSet | None

    @classmethod
    def define(cls, X, R, f_a, h_a, *, E_a=None, env=None, t=None, params=None,
               state_names=None, output_names=None) -> "SystemDynamics":
        """Build from symbols and expressions.

        Parameters
        ----------
        X, R : casadi.SX
            Symbols of the state and of the reference input.
        f_a, h_a : casadi.SX
            Expressions of ``X'`` (in ``R, E_a, X, p``) and ``Ya`` (in ``X, p``).
        E_a : casadi.SX, optional
            Symbol of the environmental input used in ``f_a``.
        env : casadi.SX, optional
            Expression of ``E_a`` in the time symbol ``t`` and parameters.
        t : casadi.SX, optional
            Time symbol used in ``env``.
        params : ParameterSet, optional
            The model's parameter set.
        state_names, output_names : sequence of str, optional
            Component names.

        Examples
        --------
        >>> import casadi as ca
        >>> X, R = ca.SX.sym("X"), ca.SX.sym("R")
        >>> dyn = SystemDynamics.define(X, R, 2 * (R - X), X)
        >>> float(dyn.f_a(1.0, [], 0.0, []))
        2.0
        """
        X, R = require_symbol(X, "X"), require_symbol(R, "R")
        E_a, env_fun = _env("E_a", E_a, env, t, params)
        p = _pvec(params)
        dX, Ya = _derivative(f_a, X, "f_a", "X"), as_column(h_a, "h_a")
        fa = freeze("f_a", [R, E_a, X, p], ["R", "E_a", "X", "p"], [dX], ["dX"])
        ha = freeze("h_a", [X, p], ["X", "p"], [Ya], ["Ya"])
        return cls(fa, ha, env_fun, _names(state_names, X.numel(), "X"),
                   _names(output_names, Ya.numel(), "Ya"), R.numel(), params)

    @property
    def n_x(self) -> int:
        """Dimension of ``X``."""
        return len(self.state_names)

    @property
    def n_y(self) -> int:
        """Dimension of ``Ya``."""
        return len(self.output_names)


@dataclass(frozen=True)
class StatusInterface:
    """System status interface: samples ``Ya`` into ``S``; ``Ys = h_s(S)``."""

    protocol: InterfaceProtocol
    h_s: ca.Function
    names: tuple[str, ...]
    output_names: tuple[str, ...]
    params: ParameterSet | None

    @classmethod
    def define(cls, protocol: InterfaceProtocol, S, h_s, *, params=None, names=None,
               output_names=None) -> "StatusInterface":
        """Build from a protocol and the output expression ``h_s`` in the symbol ``S``."""
        S = require_symbol(S, "S")
        if S.numel() != protocol.n_state:
            raise ModelDimensionError(f"S has {S.numel()} components; protocol '{protocol.name}' has {protocol.n_state}")
        Ys = as_column(h_s, "h_s")
        hs = freeze("h_s", [S, _pvec(params)], ["S", "p"], [Ys], ["Ys"])
        return cls(protocol, hs, _names(names, S.numel(), "S"), _names(output_names, Ys.numel(), "Ys"), params)

    @property
    def n_s(self) -> int:
        """Dimension of ``S``."""
        return self.protocol.n_state


@dataclass(frozen=True)
class PerformanceEstimation:
    """Performance estimation ``P' = f_p(kappa, Ys, P)``."""

    f_p: ca.Function
    names: tuple[str, ...]
    params: ParameterSet | None

    @classmethod
    def define(cls, P, Ys, f_p, *, params=None, names=None) -> "PerformanceEstimation":
        """Build from the symbols ``P``, ``Ys`` and the expression of ``P'``."""
        P, Ys = require_symbol(P, "P"), require_symbol(Ys, "Ys")
        dP = _derivative(f_p, P, "f_p", "P")
        fp = freeze("f_p", [Ys, P, _pvec(params)], ["Ys", "P", "p"], [dP], ["dP"])
        return cls(fp, _names(names, P.numel(), "P"), params)

    @property
    def n_ys(self) -> int:
        """Dimension of the ``Ys`` input."""
        return self.f_p.size1_in(0)


@dataclass(frozen=True)
class CommanderTrust:
    """Commander trust and intervention ``T' = f_c(kappa, P, E_c, T)``, ``Yc = h_c(kappa, Ys, T)``."""

    f_c: ca.Function
    h_c: ca.Function
    env: ca.Function
    names: tuple[str, ...]
    output_names: tuple[str, ...]
    kappa_names: tuple[str, ...]
    params: ParameterSet | None

    @classmethod
    def define(cls, T, P, Ys, f_c, h_c, *, E_c=None, env=None, t=None, params=None,
               kappa_names=(), names=None, output_names=None) -> "CommanderTrust":
        """Build from symbols and expressions.

        ``kappa_names`` lists the parameters (in ``params``) that make up the
        per-commander vector ``kappa``.
        """
        T, P, Ys = require_symbol(T, "T"), require_symbol(P, "P"), require_symbol(Ys, "Ys")
        E_c, env_fun = _env("E_c", E_c, env, t, params)
        for k in kappa_names:
            if params is None or k not in params:
                raise ModelDefinitionError(f"kappa component {k!r} is not a parameter of the model")
        p = _pvec(params)
        dT, Yc = _derivative(f_c, T, "f_c", "T"), as_column(h_c, "h_c")
        fc = freeze("f_c", [P, E_c, T, p], ["P", "E_c", "T", "p"], [dT], ["dT"])
        hc = freeze("h_c", [Ys, T, p], ["Ys", "T", "p"], [Yc], ["Yc"])
        return cls(fc, hc, env_fun, _names(names, T.numel(), "T"), _names(output_names, Yc.numel(), "Yc"),
                   tuple(kappa_names), params)
