"""Indexing, slicing and the ``sum``/``prod``/``vec`` reductions of the evaluator (0-based, bounds checked).

``v[i]`` is entry ``i`` of a vector; on a matrix, ``M[i]`` is row ``i`` as a
column vector and ``M[a:b]`` the block of rows ``a..b-1``; ``M[i, j]`` is an
entry and ``M[i, a:b]``, ``M[a:b, j]`` blocks.  Slices follow Python
(``a:b`` stops before ``b``, ``a:b:s`` with a step ``s >= 1``) but are never
clamped: a bound outside the signal is an error, as is an empty slice.
Ranges ``lo..hi`` include both ends.
"""

from __future__ import annotations

import casadi as ca

from . import _ast as A
from ._errors import ModelFileDimensionError
from ._values import MAX_RANGE, dims, sx

__all__ = ["index", "integer", "reduce"]

_CMP = {"==": lambda a, b: a == b, "!=": lambda a, b: a != b, "<": lambda a, b: a < b,
        "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b}


def integer(ev, node, loc, what: str) -> int:
    """Evaluate ``node`` and require a structural integer."""
    v = ev._ev(node, loc)
    if not isinstance(v, int):
        raise ev._err(f"{what} must be an integer known when the model is built; got {dims(v)} expression", node.pos,
                      expected="integer literals, [sizes], index variables, and + - * // % of these",
                      fix="'/' and '^' give real numbers: use // for integer division")
    return v


def _label(node) -> str:
    return f"'{node.id}'" if isinstance(node, A.Name) else "the indexed value"


def _one(ev, sub, loc, n: int, label: str, axis: str):
    """A Python int or slice for ``n`` entries along one axis."""
    if isinstance(sub, A.Slice):
        start = 0 if sub.start is None else integer(ev, sub.start, loc, "a slice start")
        stop = n if sub.stop is None else integer(ev, sub.stop, loc, "a slice end")
        step = 1 if sub.step is None else integer(ev, sub.step, loc, "a slice step")
        if step < 1:
            raise ev._err(f"slice step {step} must be at least 1", sub.pos)
        if not 0 <= start < stop <= n:
            raise ev._err(f"slice {start}:{stop} does not select entries of {label}, which has {n} {axis} "
                          f"(0-based; a slice a:b needs 0 <= a < b <= {n})", sub.pos, ModelFileDimensionError)
        return slice(start, stop, step)
    i = integer(ev, sub, loc, "an index")
    if not 0 <= i < n:
        raise ev._err(f"index {i} is out of range for {label}, which has {n} {axis} (valid: 0..{n - 1}, 0-based)",
                      sub.pos, ModelFileDimensionError)
    return i


def index(ev, node: A.Index, loc):
    """``target[...]``."""
    target = ev._ev(node.target, loc)
    label = _label(node.target)
    if isinstance(target, int):
        raise ev._err(f"{label} is an integer and cannot be indexed", node.pos)
    r, c = target.shape
    if len(node.subs) == 1:
        sub = node.subs[0]
        if c == 1:
            return target[_one(ev, sub, loc, r, label, "entries")]
        if r == 1:
            return target[0, _one(ev, sub, loc, c, label, "entries")]
        k = _one(ev, sub, loc, r, label, "rows")
        return target[k, :].T if isinstance(k, int) else target[k, :]
    i = _one(ev, node.subs[0], loc, r, label, "rows")
    j = _one(ev, node.subs[1], loc, c, label, "columns")
    return target[i, j]


def _keep(ev, conds, loc) -> bool:
    for cond in conds:
        a = integer(ev, cond.left, loc, "each side of a filter comparison")
        b = integer(ev, cond.right, loc, "each side of a filter comparison")
        if not _CMP[cond.op](a, b):
            return False
    return True


def reduce(ev, node: A.Reduce, loc):
    """``sum(j = lo..hi [if ...], body)``, ``prod(...)``, ``vec(...)``."""
    var = node.var
    if var in loc or var in ev.signals or ev.decl.declared(var):
        raise ev._err(f"index variable '{var}' hides a name that is already declared or in use", node.var_pos,
                      fix="choose another index variable name")
    lo = integer(ev, node.lo, loc, "the start of a range")
    hi = integer(ev, node.hi, loc, "the end of a range")
    if hi - lo + 1 > MAX_RANGE:
        raise ev._err(f"range {lo}..{hi} has more than {MAX_RANGE} values", node.pos)
    terms = []
    for k in range(lo, hi + 1):
        inner = {**loc, var: k}
        if _keep(ev, node.conds, inner):
            terms.append(ev._ev(node.body, inner))
    if node.kind == "vec":
        if not terms:
            raise ev._err(f"vec over an empty range {lo}..{hi}", node.pos, fix="a vector needs at least one entry")
        items = [sx(t) for t in terms]
        for t in items:
            if t.size2() != 1:
                raise ev._err(f"each term of vec must be a scalar or a column vector; got {dims(t)}", node.body.pos,
                              ModelFileDimensionError)
        return ca.vertcat(*items)
    if not terms:
        return 0 if node.kind == "sum" else 1
    acc, op = terms[0], "+" if node.kind == "sum" else "*"
    for t in terms[1:]:
        acc = ev._binary(op, acc, t, node.pos)
    return acc
