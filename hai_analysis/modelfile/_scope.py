"""Names of a model file: the signals each key receives, component aliases, and the duplicate-name check.

The signal names are the paper's and fixed (``X, S, P, T, R, Ya, Ys, Yc,
E_a, E_c, e_m, e_u, t, eta_p, eta_c``, and ``m`` for a custom protocol's
memory).  A signal's component names (``components = ["x", "v"]``) name its
entries wherever the signal is visible: ``x`` is ``X[0]``.  A component named
like its own signal (the single component ``S`` of ``S``) is no alias.
"""

from __future__ import annotations

import math
from typing import Mapping

import casadi as ca

from ._build import Declarations, Evaluator
from ._errors import ModelFileDimensionError, ModelFileError, Where
from ._functions import FUNCTIONS
from ._grammar import KEYWORDS
from ._spec import Expr
from ._values import dims, sx

__all__ = ["SIGNALS", "AVAILABLE", "Registry", "aliases", "evaluate", "column", "scalar"]

_EVERYWHERE = "triggers and outputs"
#: Where each signal may be used (for messages and the documentation).
AVAILABLE = {
    "t": f"blocks.dynamics.E_a, blocks.trust.E_c, custom protocols, {_EVERYWHERE}",
    "X": f"blocks.dynamics (f_a, h_a), missions' S0, {_EVERYWHERE}",
    "R": f"blocks.dynamics.f_a, blocks.commander (custom protocol), {_EVERYWHERE}",
    "E_a": f"blocks.dynamics.f_a, {_EVERYWHERE}",
    "S": f"blocks.status (h_s, custom protocol), {_EVERYWHERE}",
    "Ya": f"blocks.status (custom protocol), missions' S0, {_EVERYWHERE}",
    "Ys": f"blocks.performance.f_p, blocks.trust.h_c, {_EVERYWHERE}",
    "P": f"blocks.performance.f_p, blocks.trust.f_c, {_EVERYWHERE}",
    "T": f"blocks.trust (f_c, h_c), {_EVERYWHERE}",
    "E_c": f"blocks.trust.f_c, {_EVERYWHERE}",
    "Yc": f"blocks.commander (custom protocol), {_EVERYWHERE}",
    "e_m": "triggers (V of both samplers, W of the plant sampler) and outputs",
    "e_u": "triggers (V of both samplers, W of the commander sampler) and outputs",
    "eta_p": "triggers (V) and outputs",
    "eta_c": "triggers (V) and outputs",
    "m": "custom protocols with memory",
}
SIGNALS = tuple(AVAILABLE)


class Registry:
    """Every declared name with what declared it; a second declaration is an error naming both."""

    def __init__(self) -> None:
        self.seen: dict[str, str] = {}

    def add(self, name: str, what: str, where: Where) -> None:
        """Declare ``name`` (``what``: e.g. ``"parameter (parameters.k_p)"``)."""
        if name in SIGNALS:
            raise ModelFileError(f"duplicate name '{name}': it is a signal of the loop ({AVAILABLE[name]}) and "
                                 f"cannot also be a {what}", where, fix="rename it")
        if name in FUNCTIONS or name in KEYWORDS or name == "pi":
            raise ModelFileError(f"duplicate name '{name}': it is a built-in function, keyword or constant of "
                                 f"the expression language and cannot also be a {what}", where, fix="rename it")
        if name in self.seen:
            raise ModelFileError(f"duplicate name '{name}': declared as a {self.seen[name]} and as a {what}",
                                 where, fix="give each a different name")
        self.seen[name] = what


def aliases(signal: str, sym: ca.SX, components) -> dict[str, ca.SX]:
    """``{component name: sym[k]}`` (a component named like the signal itself is skipped)."""
    return {c: sym[k] for k, c in enumerate(components or ()) if c != signal}


def evaluate(decl: Declarations, expr: Expr, signals: Mapping, receives: str) -> ca.SX:
    """The SX value of ``expr`` with ``signals`` in scope."""
    return sx(Evaluator(decl, signals, expr.where, receives).evaluate(expr.node))


def _finite(v: ca.SX, expr: Expr) -> None:
    for k in range(v.numel()):
        e = v[k]
        if e.is_constant() and not math.isfinite(float(e)):
            raise ModelFileError(f"entry {k} evaluates to the constant {float(e)}", expr.where,
                                 fix="check divisions by zero and the domains of log, sqrt, ...")


def column(v: ca.SX, expr: Expr, n: int | None = None, against: str = "") -> ca.SX:
    """``v`` as a column vector (``n`` entries when given, else any), constant entries finite."""
    if v.size2() != 1:
        if v.size1() == 1:
            v = v.T
        else:
            raise ModelFileDimensionError(f"must be a vector; got {dims(v)}", expr.where,
                                          fix="index a matrix (M[i]) or use @ for a matrix product")
    if n is not None and v.numel() != n:
        raise ModelFileDimensionError(f"has {v.numel()} entries but {against} has {n}", expr.where,
                                      fix="make both sides the same size")
    _finite(v, expr)
    return v


def scalar(v: ca.SX, expr: Expr, what: str) -> ca.SX:
    """``v`` as a 1x1 SX."""
    if v.numel() != 1:
        raise ModelFileDimensionError(f"{what} must be a scalar; got {dims(v)}", expr.where,
                                      fix="reduce it, e.g. with sumsqr(...), norm_2(...) or an index")
    _finite(v, expr)
    return ca.SX(v)
