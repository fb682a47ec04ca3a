"""The whitelist of functions an expression may call, each mapped to one CasADi function.

Nothing outside this table can be called (besides the file's own
``[functions]``, which are expressions too).  Comparisons and branches
(``if_else``, ``sign``, ``floor``) are deliberately absent: every map of a
model file is built from smooth pieces (and ``abs``, ``min``, ``max``,
``norm_*``, which are continuous), as the certificate engine needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca

__all__ = ["FUNCTIONS", "FunctionSpec"]


@dataclass(frozen=True)
class FunctionSpec:
    """One whitelisted function.

    Attributes
    ----------
    kind : str
        ``"map"`` (elementwise, one argument), ``"map2"`` (elementwise, two or
        more arguments with scalar broadcast, folded left), ``"reduce"`` (a
        vector to a scalar), ``"dot"``, ``"transpose"``, ``"fill"`` (integer
        sizes to a constant matrix), ``"numel"`` (number of entries, an integer).
    fun : callable
        The CasADi function.
    doc : str
        One line for the documentation and error messages.
    """

    kind: str
    fun: Callable
    doc: str


def _fill(value: float):
    def make(n: int, m: int = 1) -> ca.SX:
        return ca.SX.zeros(n, m) if value == 0 else ca.SX.ones(n, m)
    return make


FUNCTIONS: dict[str, FunctionSpec] = {
    "sin": FunctionSpec("map", ca.sin, "sine"),
    "cos": FunctionSpec("map", ca.cos, "cosine"),
    "tan": FunctionSpec("map", ca.tan, "tangent"),
    "asin": FunctionSpec("map", ca.asin, "arc sine"),
    "acos": FunctionSpec("map", ca.acos, "arc cosine"),
    "atan": FunctionSpec("map", ca.atan, "arc tangent"),
    "sinh": FunctionSpec("map", ca.sinh, "hyperbolic sine"),
    "cosh": FunctionSpec("map", ca.cosh, "hyperbolic cosine"),
    "tanh": FunctionSpec("map", ca.tanh, "hyperbolic tangent"),
    "exp": FunctionSpec("map", ca.exp, "exponential"),
    "log": FunctionSpec("map", ca.log, "natural logarithm"),
    "sqrt": FunctionSpec("map", ca.sqrt, "square root"),
    "erf": FunctionSpec("map", ca.erf, "error function"),
    "abs": FunctionSpec("map", ca.fabs, "absolute value (continuous, not smooth at 0)"),
    "atan2": FunctionSpec("map2", ca.atan2, "atan2(y, x), two-argument arc tangent"),
    "min": FunctionSpec("map2", ca.fmin, "elementwise minimum of two or more arguments (continuous)"),
    "max": FunctionSpec("map2", ca.fmax, "elementwise maximum of two or more arguments (continuous)"),
    "norm_2": FunctionSpec("reduce", ca.norm_2, "Euclidean norm of a vector"),
    "norm_1": FunctionSpec("reduce", ca.norm_1, "sum of absolute values of a vector"),
    "norm_inf": FunctionSpec("reduce", ca.norm_inf, "largest absolute value of a vector"),
    "sumsqr": FunctionSpec("reduce", ca.sumsqr, "sum of squares of the entries"),
    "sum1": FunctionSpec("reduce", ca.sum1, "sum of the entries of a column vector"),
    "dot": FunctionSpec("dot", ca.dot, "dot(a, b), inner product of two vectors of one shape"),
    "transpose": FunctionSpec("transpose", ca.transpose, "transpose of a vector or matrix"),
    "zeros": FunctionSpec("fill", _fill(0.0), "zeros(n) or zeros(n, m), integer sizes"),
    "ones": FunctionSpec("fill", _fill(1.0), "ones(n) or ones(n, m), integer sizes"),
    "numel": FunctionSpec("numel", lambda v: v.numel(), "number of entries (an integer, usable in ranges)"),
}
