"""One expression -> CasADi, outside a model file (for tests, notebooks and other tools)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping

import casadi as ca

from ._build import Declarations, Evaluator
from ._errors import ModelFileError, Where
from ._parse import parse_expression
from ._toml import is_name, name_rule
from ._values import sx

__all__ = ["build_expression"]


def build_expression(text: str, symbols: Mapping[str, ca.SX] | None = None, *, sizes: Mapping[str, int] | None = None,
                     where: Where | None = None) -> ca.SX:
    """Parse ``text`` and build it over the given symbols.

    Parameters
    ----------
    text : str
        An expression of the grammar in ``docs/model_files.md``.
    symbols : mapping of str to casadi.SX, optional
        The names the expression may use (and their values).
    sizes : mapping of str to int, optional
        Integer sizes usable in indices and ranges.
    where : Where, optional
        File and key, for messages.

    Returns
    -------
    casadi.SX

    Raises
    ------
    ModelFileError
        Syntax (:class:`ExpressionSyntaxError`), unknown names, dimensions, functions.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 3)
    >>> build_expression("sum(j = 0..n-1, x[j]^2)", {"x": x}, sizes={"n": 3})
    SX(((sq(x_0)+sq(x_1))+sq(x_2)))
    """
    names = dict(symbols or {})
    for k in list(names) + list(sizes or {}):
        if not is_name(k):
            raise ModelFileError(f"{k!r} cannot be a name in an expression", where, fix=name_rule())
    where = replace(where or Where(), text=text if isinstance(text, str) else None)
    decl = Declarations(dict(sizes or {}), {"pi": ca.SX(math.pi)})
    node = parse_expression(text, where)
    return sx(Evaluator(decl, names, where, ", ".join(names) or "no signals").evaluate(node))
