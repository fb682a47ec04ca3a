"""Values of the expression evaluator and the limits that keep any file's build small."""

from __future__ import annotations

from typing import Union

import casadi as ca

__all__ = ["Value", "MAX_INT", "MAX_RANGE", "MAX_NODES", "sx", "shape", "dims"]

#: An ``int`` (structural: literals, sizes, index variables, ``+ - * // %`` of these) or a CasADi SX.
Value = Union[int, ca.SX]
#: Largest structural integer (exact in a double).
MAX_INT = 2 ** 53
#: Longest range of a ``sum``/``prod``/``vec`` and largest ``zeros``/``ones`` size.
MAX_RANGE = 100_000
#: Syntax-tree nodes evaluated per model (guards against enormous nested ranges).
MAX_NODES = 2_000_000


def sx(v: Value) -> ca.SX:
    """``v`` as an SX (an ``int`` becomes a constant)."""
    return ca.SX(float(v)) if isinstance(v, int) else v


def shape(v: Value) -> tuple[int, int]:
    """``(rows, columns)``; an ``int`` is 1x1."""
    return (1, 1) if isinstance(v, int) else (v.size1(), v.size2())


def dims(v: Value) -> str:
    """Shape in words, for messages."""
    r, c = shape(v)
    if (r, c) == (1, 1):
        return "a scalar"
    return f"{r}x{c}" + (" (a column vector)" if c == 1 else " (a row vector)" if r == 1 else " (a matrix)")
