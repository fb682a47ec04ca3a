"""Named model parameters as CasADi symbols (python-control's ``params=`` habit).

A :class:`ParameterSet` holds an ordered collection of scalar parameters,
each with a default value and a description.  Blocks write their equations
with the symbols (``params["k_p"]``); the compiled closed loop takes the
whole vector as an input, so a parameter can be changed per run without
recompiling (``--set k_p=40`` on the command line).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Iterable, Mapping

import casadi as ca
import numpy as np

from .._errors import ParameterError

__all__ = ["Parameter", "ParameterSet"]


@dataclass(frozen=True)
class Parameter:
    """One named scalar parameter.

    Parameters
    ----------
    name : str
        Identifier (letters, digits, underscores).
    default : float
        Default value.
    description : str
        What the parameter means, with its unit.
    """

    name: str
    default: float
    description: str = ""


class ParameterSet:
    """An ordered, frozen set of named scalar parameters with CasADi symbols.

    Parameters
    ----------
    parameters : iterable of Parameter
        The parameters, in vector order.

    Examples
    --------
    >>> ps = ParameterSet([Parameter("k_p", 4.0, "controller gain [1/s]")])
    >>> ps["k_p"]
    SX(k_p)
    >>> ps.values({"k_p": 40})
    array([40.])
    """

    def __init__(self, parameters: Iterable[Parameter]):
        params = tuple(parameters)
        names = [p.name for p in params]
        for name in names:
            if not name.isidentifier():
                raise ParameterError(f"parameter name {name!r} must be a Python identifier")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ParameterError(f"parameter names must be unique; repeated: {sorted(dup)}")
        self._params = params
        self._names = tuple(names)
        self._symbols = {p.name: ca.SX.sym(p.name) for p in params}
        self._vector = ca.vertcat(*[self._symbols[n] for n in names]) if names else ca.SX(0, 1)
        self._index = MappingProxyType({n: i for i, n in enumerate(names)})

    def __getitem__(self, name: str) -> ca.SX:
        try:
            return self._symbols[name]
        except KeyError:
            raise ParameterError(
                f"unknown parameter {name!r}; known parameters: {', '.join(self._names) or '(none)'}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._symbols

    def __len__(self) -> int:
        return len(self._params)

    def __iter__(self):
        return iter(self._params)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in vector order."""
        return self._names

    @property
    def symbol(self) -> ca.SX:
        """Column vector of all parameter symbols, in order."""
        return self._vector

    @property
    def defaults(self) -> np.ndarray:
        """Default values as a read-only array."""
        arr = np.array([p.default for p in self._params], dtype=float)
        arr.setflags(write=False)
        return arr

    def index(self, name: str) -> int:
        """Position of ``name`` in the parameter vector."""
        self[name]
        return self._index[name]

    def values(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter vector: defaults with named overrides.

        Raises
        ------
        ParameterError
            If an override names an unknown parameter or is not a finite number.
        """
        vec = np.array(self.defaults, dtype=float)
        for key, value in (overrides or {}).items():
            try:
                val = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"value of parameter {key!r} must be a number; got {value!r}") from None
            if not np.isfinite(val):
                raise ParameterError(f"value of parameter {key!r} must be finite; got {val}")
            vec[self.index(key)] = val
        return vec

    def merged(self, other: "ParameterSet") -> "ParameterSet":
        """Union of two sets that keeps this set's symbols (names must not clash)."""
        clash = set(self._names) & set(other.names)
        if clash:
            raise ParameterError(f"parameter names appear in two blocks: {sorted(clash)}")
        merged = ParameterSet(())
        merged._params = self._params + tuple(other)
        merged._names = self._names + other.names
        merged._symbols = {**self._symbols, **{n: other[n] for n in other.names}}
        merged._vector = ca.vertcat(self._vector, other.symbol)
        merged._index = MappingProxyType({n: i for i, n in enumerate(merged._names)})
        return merged

    def describe(self) -> str:
        """One line per parameter: name, default and description."""
        return "\n".join(f"{p.name} = {p.default:g}  {p.description}" for p in self._params)
